//! `vessel-console`: the master console. Replays a device trace against a
//! running `vesseld`, over TCP or shared memory, sending `servo_cp` (and
//! `servo_cf` where the trace records a tip force), in real time or in
//! lockstep with the server's steps; reports what it sent and, in
//! lockstep, the contact force and displacement it saw.
//!
//! vessel-console --server URL (--trace FILE | --script poke|slide) [--lockstep] [--loop]
//!                [--duration S] [--json]
//! vessel-console --server URL --joint-trace FILE [--json]   (a robot's push-and-turn)

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use vesselsim_clients::cli::{Ending, EXIT_STATUS};
use vesselsim_clients::connection::Connection;
use vesselsim_clients::console::{self, Pacing, ReplayOptions};
use vesselsim_clients::proto::messages::Role;

#[derive(Parser)]
#[command(
    name = "vessel-console",
    version,
    about = "Master console for vesseld: replays a device trace",
    after_help = EXIT_STATUS
)]
struct Cli {
    #[command(flatten)]
    server: vesselsim_clients::cli::ServerArgs,
    /// The device trace (CSV t,x,y,z[,qw,qx,qy,qz][,fx,fy,fz][,grip]).
    #[arg(long, required_unless_present_any = ["script", "joint_trace"])]
    trace: Option<PathBuf>,
    /// A recorded push-and-turn at the instruments' joints (CSV t,
    /// NAME.insertion, NAME.rotation), sent as servo_jp in real time;
    /// each instrument matched by name to the served scene's (TCP).
    #[arg(long, value_name = "J.csv", conflicts_with_all = ["trace", "script", "lockstep", "repeat"])]
    joint_trace: Option<PathBuf>,
    /// A scripted motion instead of a trace: poke or slide.
    #[arg(long, conflicts_with = "trace")]
    script: Option<String>,
    /// Send each pose for the server's next step when its frame arrives
    /// (follows simulated time) instead of on the wall clock.
    #[arg(long)]
    lockstep: bool,
    /// Start over at the end (needs --duration).
    #[arg(long = "loop")]
    repeat: bool,
    /// Stop after this many seconds of trace time.
    #[arg(long)]
    duration: Option<f64>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    vesselsim_clients::cli::finish("vessel-console", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<(), Ending> {
    if cli.repeat && cli.duration.is_none() {
        return Err("--loop needs --duration S (otherwise it never ends)".into());
    }
    if let Some(d) = cli.duration {
        if !(d > 0.0 && d.is_finite()) {
            return Err(format!("--duration {d}: expected seconds > 0").into());
        }
    }
    if let Some(path) = &cli.joint_trace {
        return run_joints(&cli, path);
    }
    let trace = match (&cli.trace, &cli.script) {
        (Some(t), _) => vesselsim_io::trace::read(t).map_err(|e| e.to_string())?,
        (None, Some(name)) => console::scripted(name).ok_or_else(|| {
            format!(
                "--script {name}: unknown; expected one of {:?}",
                console::SCRIPTS
            )
        })?,
        (None, None) => return Err("give --trace FILE or --script NAME".into()),
    };
    let mut conn = connect(&cli)?;
    let dt = conn
        .welcome
        .as_ref()
        .map(|w| 1.0 / w.rate_hz)
        .unwrap_or(1e-3);
    let report = console::replay(
        &mut conn,
        &trace,
        &ReplayOptions {
            pacing: if cli.lockstep {
                Pacing::Lockstep
            } else {
                Pacing::RealTime
            },
            repeat: cli.repeat,
            duration_s: cli.duration,
            dt,
        },
        |t| eprintln!("… {t:.1} s"),
    )?;
    if cli.json {
        vesselsim_clients::cli::print_json(&report)?;
    } else {
        println!(
            "sent {} poses and {} forces over {:.3} s of trace in {:.3} s ({} loops); {} errors{}",
            report.poses_sent,
            report.forces_sent,
            report.trace_time_s,
            report.wall_s,
            report.loops,
            report.errors.len(),
            if report.contact_samples > 0 {
                format!(
                    "; {} steps in contact, force max {:.4} N mean {:.4} N",
                    report.steps_in_contact, report.max_force_n, report.mean_force_n
                )
            } else {
                String::new()
            }
        );
        for e in &report.errors {
            eprintln!("server: {e}");
        }
    }
    report.ending()
}

/// `--joint-trace`: the trace's instruments matched to the scene's by
/// name, replayed as servo_jp, the drive's readings summarised.
fn run_joints(cli: &Cli, path: &std::path::Path) -> Result<(), Ending> {
    use vesselsim_clients::joint_console;
    use vesselsim_clients::proto::messages::{Command, Output};
    let trace = vesselsim_io::joint_trace::read(path).map_err(|e| e.to_string())?;
    let mut conn = connect(cli)?;
    conn.send(&Command::GetScene)?;
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    let scene = loop {
        let left = deadline.saturating_duration_since(std::time::Instant::now());
        match conn.recv_timeout(left)? {
            Some(Output::Scene(s)) => break s,
            Some(_) => continue,
            None => return Err("the server sent no scene within 5 s".into()),
        }
    };
    let names: Vec<String> = scene.instruments.iter().map(|i| i.name.clone()).collect();
    let indices = joint_console::match_instruments(&trace, &names)
        .map_err(|m| format!("--joint-trace {}: {m}", path.display()))?;
    let report = joint_console::replay(
        &mut conn,
        &trace,
        &indices,
        std::time::Duration::from_secs(5),
        |t| eprintln!("… {t:.1} s"),
    )?;
    if cli.json {
        vesselsim_clients::cli::print_json(&report)?;
    } else {
        println!(
            "sent {} joint commands over {:.3} s of trace in {:.3} s; {} joint samples, drive force max {:?} N, torque max {:?} N·m; {} errors",
            report.commands_sent,
            report.trace_time_s,
            report.wall_s,
            report.joint_samples,
            report.max_axial_force_n,
            report.max_torque_n_m,
            report.errors.len()
        );
        for e in &report.errors {
            eprintln!("server: {e}");
        }
    }
    report.ending()
}

/// The console's connection: `--server`, `--token`, the master's role
/// unless `--role` says otherwise.
fn connect(cli: &Cli) -> Result<Connection, Ending> {
    Ok(Connection::connect_with_token(
        &cli.server.server,
        cli.server.role_or(Role::Master),
        "vessel-console",
        cli.server.token.as_deref(),
    )?)
}
