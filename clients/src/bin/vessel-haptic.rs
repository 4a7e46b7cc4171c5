//! `vessel-haptic`: a haptic device loop against a running `vesseld` over
//! shared memory. The device's motion comes from a recorded trace (CSV
//! `t,x,y,z,qw,qx,qy,qz`); each device tick renders the contact force from
//! the latest physics sample with the local model `F = F₀ + K (x − x₀)`,
//! clamped to the device maximum of `--config` (config/haptic.toml), and
//! the poses go to the server as `servo_cp` at the physics rate.
//!
//! vessel-haptic --instance NAME --trace T.csv [--config F] [--json]

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use vesselsim::trace::ToolTrace;
use vesselsim_clients::haptic::HapticConfig;

#[derive(Parser)]
#[command(
    name = "vessel-haptic",
    version,
    about = "Haptic device loop for vesseld"
)]
struct Cli {
    /// The server's shared-memory instance (vesseld serve --instance).
    #[arg(long, default_value = "default")]
    instance: String,
    /// The device configuration.
    #[arg(long, default_value = "config/haptic.toml")]
    config: PathBuf,
    /// The device motion.
    #[arg(long)]
    trace: PathBuf,
    /// Poses sent per second (the server's physics rate).
    #[arg(long, default_value_t = 1000.0)]
    physics_hz: f64,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("vessel-haptic: error: {e}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: &Cli) -> Result<(), String> {
    let cfg = HapticConfig::load(&cli.config)?;
    let trace = ToolTrace::read(&cli.trace).map_err(|e| e.to_string())?;
    if !(cli.physics_hz > 0.0 && cli.physics_hz.is_finite()) {
        return Err(format!(
            "--physics-hz {}: expected a rate > 0",
            cli.physics_hz
        ));
    }
    let (t0, t1) = trace.span();
    let mut hint = 0;
    let report = vesselsim_clients::haptic_loop::run(
        &cli.instance,
        &cfg,
        cli.physics_hz,
        t1 - t0,
        |t| {
            let (p, q) = trace.pose_at(t0 + t, &mut hint);
            let q = q.into_inner();
            ([p.x, p.y, p.z], [q.w, q.i, q.j, q.k])
        },
        |_, _| {},
    )?;
    if cli.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{} ticks in {:.3} s ({:.0} Hz), {} physics samples, {} ticks in contact ({} clamped), max force {:.4} N, max step {:.5} N",
            report.ticks,
            report.duration_s,
            report.rate_hz,
            report.samples,
            report.ticks_in_contact,
            report.ticks_clamped,
            report.max_force_n,
            report.max_force_step_n
        );
    }
    Ok(())
}
