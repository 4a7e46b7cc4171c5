//! `vessel-haptic`: a haptic loop against a running `vesseld`, over TCP or
//! shared memory. It polls the contact sample at `--rate` (default 1 kHz),
//! renders the multirate local model `F = F₀ + K (x − x₀)` between samples,
//! clamped to the device maximum, and reports sample latency, staleness and
//! loop jitter. With `--trace` the device follows a recorded motion and the
//! loop sends its pose as `servo_cp` (a haptic master); without, it renders
//! at the tool's own position (an observer of another master's tool).
//!
//! vessel-haptic --server URL [--rate HZ] [--duration S] [--config F]
//!               [--trace T.csv] [--instrument K] [--csv OUT.csv] [--json]

use clap::Parser;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use vesselsim_clients::cli::Ending;
use vesselsim_clients::connection::Connection;
use vesselsim_clients::haptic::{DeviceConfig, HapticConfig};
use vesselsim_clients::haptic_loop::{self, DeviceMotion, LoopOptions};
use vesselsim_clients::proto::messages::Role;

#[derive(Parser)]
#[command(
    name = "vessel-haptic",
    version,
    about = "Haptic loop for vesseld: multirate force rendering and timing statistics",
    after_help = vesselsim_clients::cli::EXIT_STATUS
)]
struct Cli {
    #[command(flatten)]
    server: vesselsim_clients::cli::ServerArgs,
    /// Device loop rate (Hz); default the config's, else 1000.
    #[arg(long)]
    rate: Option<f64>,
    /// How long to run (s); default the trace's length, else 10.
    #[arg(long)]
    duration: Option<f64>,
    /// Device configuration (max force, staleness limit), e.g. config/haptic.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Drive the tool along this trace (CSV t,x,y,z[,qw,qx,qy,qz]).
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Poses per second sent with --trace (the server's rate).
    #[arg(long, default_value_t = 1000.0)]
    physics_hz: f64,
    /// Write every rendered tick (t, force, clamped, sample tick, staleness).
    #[arg(long, value_name = "OUT.csv")]
    csv: Option<PathBuf>,
    /// Render this instrument's drive effort too (its index in the
    /// scene: measured_jf's axial force and torque), as a robot
    /// console's two-joint device does.
    #[arg(long, value_name = "INDEX")]
    instrument: Option<u32>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    vesselsim_clients::cli::finish("vessel-haptic", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<(), Ending> {
    let mut device = match &cli.config {
        Some(p) => HapticConfig::load(p)?.device,
        None => DeviceConfig {
            max_force_n: 3.0,
            rate_hz: 1000.0,
            stale_after_ms: 50.0,
        },
    };
    if let Some(r) = cli.rate {
        device.rate_hz = r;
    }
    HapticConfig {
        device: device.clone(),
    }
    .check()
    .map_err(|e| format!("--rate/--config: {e}"))?;
    let trace = match &cli.trace {
        Some(t) => Some(vesselsim_io::trace::read(t).map_err(|e| e.to_string())?),
        None => None,
    };
    let duration = cli
        .duration
        .unwrap_or_else(|| trace.as_ref().map_or(10.0, |t| t.span().1));
    if !(duration > 0.0 && duration.is_finite()) {
        return Err(format!("--duration {duration}: expected seconds > 0").into());
    }
    let role = cli.server.role_or(if trace.is_some() {
        Role::Master
    } else {
        Role::Haptic
    });
    let mut conn = Connection::connect_with_token(
        &cli.server.server,
        role,
        "vessel-haptic",
        cli.server.token.as_deref(),
    )
    .map_err(|e| e.to_string())?;
    let mut csv = match &cli.csv {
        Some(p) => {
            let mut f = std::io::BufWriter::new(
                std::fs::File::create(p)
                    .map_err(|e| format!("{}: cannot create: {e}", p.display()))?,
            );
            let joints = if cli.instrument.is_some() {
                ",axial_n,torque_nm"
            } else {
                ""
            };
            writeln!(f, "t,fx,fy,fz,clamped,sample_tick,staleness_us{joints}")
                .map_err(|e| e.to_string())?;
            Some(f)
        }
        None => None,
    };
    let mut hint = 0;
    let mut follow = |t: f64| {
        let tr = trace.as_ref().expect("only called with a trace");
        let (p, q) = tr.pose_at(t, &mut hint);
        let q = q.into_inner();
        ([p.x, p.y, p.z], [q.w, q.i, q.j, q.k])
    };
    let dev: Option<DeviceMotion<'_>> = if trace.is_some() {
        Some(&mut follow)
    } else {
        None
    };
    let mut last_progress = std::time::Instant::now();
    let mut write_err = None;
    let report = haptic_loop::run(
        &mut conn,
        &device,
        &LoopOptions {
            rate_hz: device.rate_hz,
            duration_s: duration,
            physics_hz: cli.physics_hz,
            instrument: cli.instrument,
        },
        dev,
        |tick| {
            if let Some(f) = csv.as_mut() {
                let joints = if cli.instrument.is_some() {
                    format!(",{:.9},{:.9}", tick.effort[0], tick.effort[1])
                } else {
                    String::new()
                };
                if let Err(e) = writeln!(
                    f,
                    "{:.6},{:.9},{:.9},{:.9},{},{},{:.1}{joints}",
                    tick.t,
                    tick.force[0],
                    tick.force[1],
                    tick.force[2],
                    tick.clamped as u8,
                    tick.sample_tick,
                    tick.staleness_us
                ) {
                    write_err.get_or_insert(e.to_string());
                }
            }
            if last_progress.elapsed().as_secs_f64() >= 1.0 {
                last_progress = std::time::Instant::now();
                eprintln!("… {:.0} s of {duration:.0} s", tick.t);
            }
        },
    )?;
    if let Some(e) = write_err {
        return Err(format!("--csv: {e}").into());
    }
    if let Some(mut f) = csv {
        f.flush().map_err(|e| format!("--csv: {e}"))?;
    }
    if cli.json {
        vesselsim_clients::cli::print_json(&report)?;
    } else {
        println!(
            "{} ticks at {:.0} Hz, {} samples; latency p50 {:.0} us p99 {:.0} us; staleness p50 {:.0} us p99 {:.0} us; jitter p99 {:.0} us; max force {:.4} N, in contact {:.1} %",
            report.ticks,
            report.achieved_rate_hz,
            report.samples,
            report.latency_us.p50,
            report.latency_us.p99,
            report.staleness_us.p50,
            report.staleness_us.p99,
            report.jitter_us.p99,
            report.max_force_n,
            100.0 * report.in_contact_fraction
        );
    }
    if report.refused > 0 {
        return Err(Ending::Refused(format!(
            "the server refused {} of {} poses sent (first: {})",
            report.refused,
            report.poses_sent,
            report.first_refusal.as_deref().unwrap_or("?")
        )));
    }
    if report.fault_samples > 0 {
        return Err(Ending::Fault(format!(
            "the server sent {} samples in FAULT (rendered as zero)",
            report.fault_samples
        )));
    }
    Ok(())
}
