//! `vesseld`: the vessel deformation server.
//!
//! - `vesseld run --scene FILE [--steps N] [--until-static TOL] [--dt S]
//!   [--output F.vtu] [--json] [--trace T.csv]`: batch run, as fast as
//!   possible, the tool optionally driven by a recorded trace;
//! - `vesseld check --scene FILE`: validate a scene and its mesh and say
//!   what would be built;
//! - `vesseld stability [--steps N] [--out F.md]`: the stability grid;
//! - `vesseld sweep [--family F.toml] [--out DIR] [--quick]` (DIR default `sweep`): the
//!   speed–accuracy trade;
//! - `vesseld serve [--config FILE] [--scene FILE] [--listen ADDR]
//!   [--instance NAME] [--igtl ADDR] [--http ADDR] [--zenoh [CONFIG]]`: the
//!   real-time server (TCP, shared memory, OpenIGTLink, a browser viewer, a
//!   Zenoh bridge; see proto/PROTOCOL.md);
//! - `vesseld mesh wall --surface S --thickness T [--unit mm] [--layers N]
//!   [--order 1|2] [--target-edge L] [--membrane] --out wall.msh`: a wall
//!   from a segmented lumen surface;
//! - `vesseld` alone serves the embedded default scene on 127.0.0.1:7878.

mod bridge;
mod command;
mod config;
mod control;
mod convert;
mod csv_out;
mod display;
mod estimator;
mod http;
mod igtl;
mod iox_config;
mod json_command;
mod log_gate;
mod mesh_cmd;
mod multirate;
mod priority;
mod publish;
mod rate;
mod realtime;
mod recorder;
mod reduce_cmd;
mod refusal;
mod rounded;
mod secret;
mod serve;
mod shared;
mod shm;
mod stats;
mod svg;
mod sweep;
mod sweep_cmd;
mod tcp;

use crate::rounded::rounded;
use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use vesselsim::batch::{self, BatchReport, RunLimits};
use vesselsim::scene;
use vesselsim::sim::Simulation;

/// The default scene, embedded so a bare `vesseld` needs no files.
const DEFAULT_SCENE: &str = include_str!("../../../config/scenes/default.toml");

#[derive(Parser)]
#[command(
    name = "vesseld",
    version,
    about = "Real-time blood-vessel deformation server",
    long_about = "Real-time blood-vessel deformation server.\n\nWith no command, vesseld serves its embedded default scene (config/scenes/default.toml) as `vesseld serve` with no options does: TCP on 127.0.0.1:7878 and shared memory as instance `vesseld`, at 1 kHz, until Ctrl-C.",
    after_help = "Exit codes: 0 done (a check that cannot keep its rate warns and still exits 0); 1 a step the guard refused (run, check), a run that ended non-finite, or an implicit case of the stability grid that broke down, with the reason on stderr; 2 bad input or a failure to start (a scene, mesh, option or file that is wrong, named on stderr)."
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scene as fast as possible and report step rate and results.
    Run(RunArgs),
    /// Measure the speed–accuracy trade: model × mesh × solver × dt on
    /// four vessel problems (pressure, indent, drag, felt force); writes
    /// CSV, Markdown and SVG plots.
    Sweep {
        /// Output folder, made if missing (the project's published trade is
        /// regenerated with `--out docs`).
        #[arg(long, default_value = "sweep")]
        out: PathBuf,
        /// The small grid: five models, two meshes, three solvers (the
        /// reference runs still take minutes).
        #[arg(long)]
        quick: bool,
        /// The grid from a TOML file (problems, models, meshes, solvers,
        /// dts).
        #[arg(long, value_name = "F.toml")]
        family: Option<PathBuf>,
    },
    /// Replay a tool trace with the physics at several rates under a 1 kHz
    /// haptic loop rendering F₀ + K (x − x₀); writes the rendered force's
    /// error against 1 kHz physics (Markdown, CSV, SVG).
    Multirate(multirate::MultirateArgs),
    /// Build a `[reduced]` scene's model offline (the fine model's modes
    /// and static corrections), with a progress bar, into the cache that
    /// later builds of the scene read.
    Reduce {
        /// The scene with `[reduced]`.
        #[arg(long)]
        scene: PathBuf,
    },
    /// Run the stability grid (every model × element × integrator at the
    /// extremes of dt, E, ν and load) and write its Markdown table.
    Stability {
        /// Steps per case.
        #[arg(long, default_value_t = 200)]
        steps: u64,
        /// Where to write the report (stdout when absent).
        #[arg(long, value_name = "F.md")]
        out: Option<PathBuf>,
    },
    /// Validate a scene and its mesh, report what would be built, and time
    /// a few steps against the rate it is to be served at (warns when it
    /// cannot keep it; exits 1 when a step is refused).
    Check(CheckArgs),
    /// Serve a scene in real time to master consoles, haptic loops and renderers.
    Serve(ServeArgs),
    /// Make simulation meshes: `mesh wall` grows a vessel wall out of a
    /// segmented lumen surface.
    #[command(subcommand)]
    Mesh(mesh_cmd::MeshCommand),
}

/// `vesseld serve`'s command line; each option, when given, overrides the
/// configuration file.
#[derive(clap::Args, Debug, Default)]
struct ServeArgs {
    /// Daemon configuration (see config/vesseld.toml).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Scene file; the embedded default scene when absent.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// TCP address to listen on [default: 127.0.0.1:7878, loopback only;
    /// give another address deliberately].
    #[arg(long, value_name = "ADDR")]
    listen: Option<std::net::SocketAddr>,
    /// Shared-memory services are `vesselsim/<INSTANCE>/…`; clients reach
    /// them as shm://INSTANCE [default: vesseld].
    #[arg(long)]
    instance: Option<String>,
    /// Serve TCP only (no shared-memory services).
    #[arg(long)]
    no_shm: bool,
    /// Require clients to present the token in this file (first line).
    #[arg(long, value_name = "F")]
    token_file: Option<PathBuf>,
    /// Record the session (every applied command and tick output) to F.
    #[arg(long, value_name = "F")]
    record: Option<PathBuf>,
    /// Milliseconds of wall-clock time between flushes and syncs of the
    /// recording to disk: what a crash can lose at most [default: 100].
    #[arg(long, value_name = "MS")]
    record_sync_ms: Option<f64>,
    /// Run on these CPUs only (comma-separated numbers), e.g. `--cpus 2,3`.
    #[arg(long, value_name = "LIST", value_delimiter = ',')]
    cpus: Option<Vec<usize>>,
    /// Give the simulation thread this CPU to itself; the daemon's other
    /// threads run on the rest.
    #[arg(long, value_name = "N")]
    loop_cpu: Option<usize>,
    /// Serve OpenIGTLink (3D Slicer) on ADDR too, e.g. 127.0.0.1:18944
    /// [default: off]: the surface as POLYDATA `Vessel`, the tool as
    /// TRANSFORM `SimTool` (mm); TRANSFORM `Tool` drives the tool.
    #[arg(long, value_name = "ADDR")]
    igtl: Option<std::net::SocketAddr>,
    /// Serve the live browser viewer on ADDR too, e.g. 127.0.0.1:8080
    /// [default: off]: open http://ADDR/ (with --token-file: /?token=…).
    #[arg(long, value_name = "ADDR")]
    http: Option<std::net::SocketAddr>,
    /// Bridge to a Zenoh network too [default: off], for clients on other
    /// hosts: with no CONFIG, a peer on tcp/127.0.0.1:7447 (`zenoh_listen`)
    /// without multicast scouting; with CONFIG, that Zenoh JSON5 file as it
    /// is (TLS, authentication, routers). Keys: vesselsim/<instance>/….
    #[arg(long, value_name = "CONFIG", num_args = 0..=1)]
    zenoh: Option<Option<PathBuf>>,
}

fn main() -> ExitCode {
    match real_main() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("vesseld: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn real_main() -> Result<ExitCode> {
    let cli = Cli::parse();
    match cli.command {
        None => serve_cmd(ServeArgs::default()),
        Some(Command::Serve(args)) => serve_cmd(args),
        Some(Command::Sweep { out, quick, family }) => {
            sweep_cmd::run(&out, quick, family.as_deref())
        }
        Some(Command::Stability { steps, out }) => stability_cmd(steps, out),
        Some(Command::Check(args)) => check_cmd(args),
        Some(Command::Run(args)) => run_cmd(args),
        Some(Command::Multirate(args)) => multirate::run(&args),
        Some(Command::Reduce { scene }) => reduce_cmd::run(&scene),
        Some(Command::Mesh(cmd)) => mesh_cmd::run(&cmd),
    }
}

/// `vesseld stability`: the stability grid and the instruments' grid;
/// exit 1 when an implicit case broke down or an instrument case was not
/// stable.
fn stability_cmd(steps: u64, out: Option<PathBuf>) -> Result<ExitCode> {
    anyhow::ensure!(steps > 0, "--steps 0: expected at least one step per case");
    let pressure_s = vesselsim::stability::PRESSURE_DURATION_S;
    let cases = vesselsim::stability::grid(steps, pressure_s, |i, n| {
        if i % 20 == 0 {
            eprintln!("… case {i} of {n}");
        }
    });
    let mut md = vesselsim::stability::report(&cases, steps, &sweep::today());
    let instruments = vesselsim::instrument::extremes::instrument_grid(1.0);
    md.push_str(&vesselsim::instrument::extremes::instrument_report(
        &instruments,
        1.0,
    ));
    let refused: Vec<_> = instruments
        .iter()
        .filter(|c| c.outcome != vesselsim::instrument::extremes::InstrumentOutcome::Stable)
        .collect();
    for c in &refused {
        eprintln!("vesseld: instrument case not stable: {c:?}");
    }
    match out {
        Some(p) => std::fs::write(&p, md).with_context(|| format!("writing {}", p.display()))?,
        None => print!("{md}"),
    }
    let broken = vesselsim::stability::implicit_breakdowns(&cases);
    for c in &broken {
        eprintln!("vesseld: {c:?}");
    }
    eprintln!(
        "{} cases; implicit cases where the integrator broke down (non-finite or failed solve): {}; \
         instrument cases not stable: {} of {}",
        cases.len(),
        broken.len(),
        refused.len(),
        instruments.len()
    );
    Ok(if broken.is_empty() && refused.is_empty() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// `vesseld check`'s command line.
#[derive(clap::Args, Debug)]
struct CheckArgs {
    #[arg(long)]
    scene: PathBuf,
    /// The serving rate to judge the step time against (Hz).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// Steps timed (free of contact: a step in contact costs more).
    #[arg(long, default_value_t = 50)]
    steps: u64,
}

/// `vesseld check`: the scene builds, and whether it keeps `rate_hz`.
fn check_cmd(args: CheckArgs) -> Result<ExitCode> {
    let CheckArgs {
        scene: path,
        rate_hz,
        steps,
    } = args;
    let path = path.as_path();
    anyhow::ensure!(
        rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 100_000.0,
        "--rate-hz {rate_hz}: expected a rate in (0, 100000] Hz"
    );
    anyhow::ensure!(
        (1..=100_000).contains(&steps),
        "--steps {steps}: expected 1 to 100000"
    );
    let mut sim = vesselsim_io::load_scene(path)?;
    for w in &sim.info.warnings {
        eprintln!("warning: {w}");
    }
    println!(
            "{}: ok: {} nodes, {} {}, {} free dofs, model {}, {} with {}, dt {} s, {} fixed nodes, {} loads, {} probes",
            path.display(),
            sim.mesh.nodes().len(),
            sim.mesh.num_elements(),
            plural(sim.info.element_kind.name()),
            sim.dofs(),
            sim.info.model,
            sim.info.integrator,
            sim.info.linear_solver,
            rounded(sim.dt()),
            sim.system.fixed.constrained().len(),
            sim.info.loads,
            sim.probes.len()
        );
    check_rate(&mut sim, steps, rate_hz)
}

/// `vesseld run`'s command line.
#[derive(clap::Args, Debug)]
struct RunArgs {
    /// Scene file (TOML).
    #[arg(long)]
    scene: PathBuf,
    /// Number of steps (a cap when --until-static is given).
    #[arg(long)]
    steps: Option<u64>,
    /// Stop when the largest node speed falls below TOL (m/s).
    #[arg(long, value_name = "TOL")]
    until_static: Option<f64>,
    /// Override the scene's time step (s).
    #[arg(long, value_name = "S")]
    dt: Option<f64>,
    /// Write rest positions, elements and `displacement` to a .vtu file.
    #[arg(long, value_name = "F.vtu")]
    output: Option<PathBuf>,
    /// Print the report as one JSON object (otherwise a summary).
    #[arg(long)]
    json: bool,
    /// Drive the tool from a recorded trace (CSV `t,x,y,z,qw,qx,qy,qz`);
    /// runs to the trace's end unless --steps is given.
    #[arg(long, value_name = "T.csv")]
    trace: Option<PathBuf>,
    /// Drive the instruments' joints from a recorded push-and-turn (CSV
    /// `t`, `NAME.insertion`, `NAME.rotation` per instrument); runs to the
    /// trace's end unless --steps is given.
    #[arg(long, value_name = "J.csv")]
    joint_trace: Option<PathBuf>,
    /// A reduced scene: check it against its fine model every this many
    /// simulated seconds (`error_estimate` in the report; 0: no checks).
    #[arg(long, value_name = "S", default_value_t = DEFAULT_ESTIMATE_INTERVAL)]
    estimate_interval: f64,
}

/// Simulated seconds between a batch run's error checks: 20 a simulated
/// second, each a fine solve or two (~50 ms on the 17.6k-node tube).
const DEFAULT_ESTIMATE_INTERVAL: f64 = 0.05;

/// `vesseld run`: the batch runner; exit non-zero when a step was refused
/// or a value is not finite.
fn run_cmd(args: RunArgs) -> Result<ExitCode> {
    let RunArgs {
        scene: path,
        steps,
        until_static,
        dt,
        output,
        json,
        trace,
        joint_trace,
        estimate_interval,
    } = args;
    let path = path.as_path();
    let mut sim = vesselsim_io::load_scene(path)?;
    anyhow::ensure!(
        estimate_interval.is_finite() && estimate_interval >= 0.0,
        "--estimate-interval {estimate_interval}: expected simulated seconds ≥ 0 (0: no checks)"
    );
    let mut estimate = match estimate_interval > 0.0 {
        true => vesselsim_io::load_fine_shadow(path, &sim.mesh)?
            .map(|shadow| batch::BatchEstimate::new(shadow, &sim, estimate_interval)),
        false => None,
    };
    let trace = match &trace {
        None => None,
        Some(t) => {
            anyhow::ensure!(
                sim.contact.is_some(),
                "--trace {}: the scene {} has no [tool] to drive",
                t.display(),
                path.display()
            );
            Some(vesselsim_io::trace::read(t)?)
        }
    };
    let joint_trace = match &joint_trace {
        None => None,
        Some(file) => Some((file, vesselsim_io::joint_trace::read(file)?)),
    };
    let joints = match &joint_trace {
        None => None,
        Some((file, j)) => Some(batch::JointReplay::new(j, &sim).map_err(|m| {
            anyhow::anyhow!(
                "--joint-trace {}: {m} (scene {})",
                file.display(),
                path.display()
            )
        })?),
    };
    if let Some(dt) = dt {
        sim.set_dt(dt).map_err(|m| anyhow::anyhow!("--dt {m}"))?;
    }
    if let Some(tol) = until_static {
        anyhow::ensure!(
            tol.is_finite() && tol > 0.0,
            "--until-static {tol}: expected a speed in m/s > 0"
        );
    }
    let steps = steps.unwrap_or(match (&trace, &joint_trace) {
        (Some(t), _) => (t.span().1 / sim.dt()).ceil().max(1.0) as u64,
        (None, Some((_, j))) => (j.duration() / sim.dt()).ceil().max(1.0) as u64,
        (None, None) if until_static.is_some() => 1_000_000,
        (None, None) => 1000,
    });
    let name = path.display().to_string();
    let report = batch::run_replaying(
        &name,
        &mut sim,
        RunLimits {
            steps,
            until_static,
        },
        trace.as_ref(),
        joints.as_ref(),
        estimate.as_mut(),
        |n| {
            if !json {
                eprintln!("… {n} steps");
            }
        },
    );
    if let Some(out) = output {
        write_output(&out, &sim)?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_summary(&report);
    }
    match (report.failed_at_step, &report.failure) {
        (Some(s), Some(why)) => {
            eprintln!("vesseld: step {s} refused: {why}; the run stopped there")
        }
        _ if !report.finite => {
            eprintln!("vesseld: the report holds a non-finite value; see the JSON")
        }
        _ => {}
    }
    Ok(exit_for(&report))
}

fn serve_cmd(args: ServeArgs) -> Result<ExitCode> {
    let mut cfg = match &args.config {
        Some(path) => config::DaemonConfig::load(path)?,
        None => config::DaemonConfig::default(),
    };
    args.apply(&mut cfg);
    cfg.check()
        .map_err(|e| anyhow::anyhow!("configuration: {e}"))?;
    let helper_cpus = pin_threads(&cfg)?;
    let _log = start_logging(&cfg)?;
    if let (Some(l), Some(h)) = (cfg.loop_cpu, &helper_cpus) {
        if h.contains(&l) {
            tracing::warn!(
                loop_cpu = l,
                "loop_cpu is the daemon's only CPU: the other threads share it"
            );
        }
    }
    let source = scene_source(&cfg)?;
    let sim = scene::build(
        &source.origin,
        &source.text,
        &vesselsim_io::SceneDir::new(&source.dir),
    )?;
    for w in &sim.info.warnings {
        tracing::warn!("{w}");
    }
    serve::serve(cfg, sim, source)?;
    Ok(ExitCode::SUCCESS)
}

impl ServeArgs {
    /// The command line over the configuration file: each flag given
    /// replaces the file's value.
    fn apply(self, cfg: &mut config::DaemonConfig) {
        let ServeArgs {
            config: _,
            scene,
            listen,
            instance,
            no_shm,
            token_file,
            record,
            record_sync_ms,
            cpus,
            loop_cpu,
            igtl,
            http,
            zenoh,
        } = self;
        cfg.scene = scene.or(cfg.scene.take());
        cfg.listen = listen.unwrap_or(cfg.listen);
        if let Some(i) = instance {
            cfg.instance = i;
        }
        cfg.shm &= !no_shm;
        cfg.token_file = token_file.or(cfg.token_file.take());
        cfg.record = record.or(cfg.record.take());
        cfg.record_sync_ms = record_sync_ms.unwrap_or(cfg.record_sync_ms);
        cfg.cpu_affinity = cpus.or(cfg.cpu_affinity.take());
        cfg.loop_cpu = loop_cpu.or(cfg.loop_cpu);
        cfg.igtl = igtl.or(cfg.igtl);
        cfg.http = http.or(cfg.http);
        if let Some(file) = zenoh {
            cfg.zenoh = true;
            cfg.zenoh_config = file.or(cfg.zenoh_config.take());
        }
    }
}

/// Before any thread starts (they all inherit it): with a loop CPU, the
/// pinning to it is tried here first, so that a CPU the kernel refuses is
/// a configuration error and not a failure inside the running loop. The
/// helpers' set is read first (pinning to the loop's CPU narrows what
/// this thread is allowed) and returned.
fn pin_threads(cfg: &config::DaemonConfig) -> Result<Option<Vec<usize>>> {
    let helper_cpus = priority::helper_cpus(cfg.cpu_affinity.as_deref(), cfg.loop_cpu);
    if let Some(c) = cfg.loop_cpu {
        priority::pin_this_thread(&[c])
            .map_err(|e| anyhow::anyhow!("configuration: loop_cpu = {c}: {e}"))?;
    }
    if let Some(cpus) = &helper_cpus {
        priority::pin_this_thread(cpus)
            .map_err(|e| anyhow::anyhow!("configuration: cpu_affinity: {e}"))?;
    }
    Ok(helper_cpus)
}

/// The log, off the simulation thread through a non-blocking writer; the
/// guard flushes it when dropped.
fn start_logging(
    cfg: &config::DaemonConfig,
) -> Result<tracing_appender::non_blocking::WorkerGuard> {
    let (writer, guard) = tracing_appender::non_blocking(std::io::stderr());
    let filter = tracing_subscriber::EnvFilter::try_new(&cfg.log)
        .map_err(|e| anyhow::anyhow!("log = {:?}: {e}", cfg.log))?;
    // Colour only on a terminal: a log file or a journal gets plain text.
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let _ = tracing_subscriber::fmt()
        .with_writer(writer)
        .with_env_filter(filter)
        .with_ansi(ansi)
        .try_init();
    Ok(guard)
}

/// The scene to serve, its text kept (a session recording embeds it).
fn scene_source(cfg: &config::DaemonConfig) -> Result<serve::SceneSource> {
    Ok(match &cfg.scene {
        Some(path) => serve::SceneSource {
            origin: path.display().to_string(),
            text: std::fs::read_to_string(path)
                .with_context(|| format!("cannot read the scene {}", path.display()))?,
            dir: std::path::absolute(path.parent().unwrap_or(Path::new(".")))
                .unwrap_or_else(|_| PathBuf::from(".")),
        },
        None => serve::SceneSource {
            origin: "embedded default scene".into(),
            text: DEFAULT_SCENE.into(),
            dir: PathBuf::from("."),
        },
    })
}

/// Times `steps` steps of `sim` (after one untimed, which builds the
/// solver's factors) and says whether the median keeps `rate_hz`.
fn check_rate(sim: &mut Simulation, steps: u64, rate_hz: f64) -> Result<ExitCode> {
    sim.prepare();
    let mut times = vesselsim::batch::step_times();
    for k in 0..=steps {
        let t0 = std::time::Instant::now();
        if let Err(d) = sim.step() {
            eprintln!("vesseld check: step {} refused: {d}", k + 1);
            return Ok(ExitCode::from(1));
        }
        if k > 0 {
            times.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
        }
    }
    let median = vesselsim::batch::percentiles(&times).p50 * 1e-6;
    let period = 1.0 / rate_hz;
    println!(
        "timing: {steps} free steps, median {:.0} µs ({:.0} steps/s) against a {:.0} µs period at {rate_hz} Hz",
        median * 1e6,
        1.0 / median,
        period * 1e6
    );
    if median > period {
        eprintln!(
            "warning: the median step ({:.0} µs) is longer than the period at {rate_hz} Hz ({:.0} µs): served at that rate the scene skips ticks; use a coarser mesh, a larger dt or a lower rate_hz",
            median * 1e6,
            period * 1e6
        );
    } else if median > 0.7 * period {
        eprintln!(
            "warning: the median step ({:.0} µs) uses {:.0} % of the period at {rate_hz} Hz: contact steps and a loaded machine will skip ticks",
            median * 1e6,
            100.0 * median / period
        );
    }
    Ok(ExitCode::SUCCESS)
}

fn exit_for(report: &BatchReport) -> ExitCode {
    if report.finite {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// An element kind's plural, for a person (`tetrahedron` → `tetrahedra`).
fn plural(kind: &str) -> String {
    match kind.strip_suffix("on") {
        Some(stem) if kind.ends_with("hedron") => format!("{stem}a"),
        _ => format!("{kind}s"),
    }
}

fn print_summary(r: &BatchReport) {
    for w in &r.warnings {
        eprintln!("warning: {w}");
    }
    println!(
        "{}: {} on {} nodes / {} {} ({} dofs), {} steps of {} s in {} s: {} steps/s, step p50 {} µs p99 {} µs, CG {} it/step (max {}), max displacement {} m{}",
        r.scene, r.model, r.nodes, r.elements, plural(&r.element_kind), r.dofs, r.steps, rounded(r.dt), rounded(r.wall_s),
        rounded(r.steps_per_s), rounded(r.step_us.p50), rounded(r.step_us.p99), rounded(r.cg_iterations.mean), r.cg_iterations.max,
        rounded(r.max_displacement_m), if r.finite { "" } else if r.failure.is_some() { " — DIVERGED" } else { " — NON-FINITE" }
    );
    if let Some(c) = &r.contact {
        println!(
            "  contact: {} steps in contact, force max {} N mean {} N, depth max {} m",
            c.steps_in_contact,
            rounded(c.max_force_n),
            rounded(c.mean_force_n),
            rounded(c.max_depth_m)
        );
    }
    for i in r.instruments.iter().flatten() {
        println!(
            "  {} {}: {} nodes, insertion {} m, rotation {} rad, drive force {} N torque {} N·m (max {} N, {} N·m), tip force max {} N, {} nodes on the wall at most{}",
            i.kind,
            i.name,
            i.nodes,
            rounded(i.insertion_m),
            rounded(i.rotation_rad),
            rounded(i.axial_force_n),
            rounded(i.torque_n_m),
            rounded(i.max_axial_force_n),
            rounded(i.max_torque_n_m),
            rounded(i.max_tip_force_n),
            i.max_contacts,
            if i.steps_over_perforation_force > 0 {
                format!(
                    ", {} steps over the perforation force",
                    i.steps_over_perforation_force
                )
            } else {
                String::new()
            }
        );
    }
    for (name, d) in &r.probes {
        println!(
            "  probe {name}: [{}, {}, {}] m",
            rounded(d[0]),
            rounded(d[1]),
            rounded(d[2])
        );
    }
}

fn write_output(path: &Path, sim: &Simulation) -> Result<()> {
    let disp = sim.displacements();
    vesselsim_io::mesh::write_vtu(
        path,
        sim.mesh.nodes(),
        vesselsim_io::mesh::CellsRef::of(&sim.mesh),
        &[("displacement", &disp)],
    )
    .with_context(|| format!("writing {}", path.display()))
}
