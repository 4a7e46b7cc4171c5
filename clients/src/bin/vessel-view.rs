//! `vessel-view`: a renderer client. Subscribes to the displacement stream
//! of a running `vesseld` (TCP: it needs the scene description) and writes
//! it as a `.vtu` series with a `.pvd` index (open `series.pvd` in
//! ParaView, then Warp By Vector on `displacement`); `--png` also renders
//! the last frame.
//!
//! vessel-view --server tcp://127.0.0.1:7878 --out DIR [--visual]
//!             [--every N] [--duration S] [--frames N] [--png F.png]

use clap::Parser;
use std::path::PathBuf;
use std::process::ExitCode;
use vesselsim_clients::cli::Ending;
use vesselsim_clients::connection::Connection;
use vesselsim_clients::proto::messages::Role;
use vesselsim_clients::view::{record, ViewOptions};

#[derive(Parser)]
#[command(
    name = "vessel-view",
    version,
    about = "Renderer client for vesseld: .vtu series and PNG snapshots",
    after_help = vesselsim_clients::cli::EXIT_STATUS,
    // The shared help offers shm://, which a renderer cannot use: the
    // scene description it needs travels over TCP.
    mut_arg("server", |a| a.help("The server, tcp://HOST:PORT (a renderer needs the scene description, which travels over TCP)"))
)]
struct Cli {
    #[command(flatten)]
    server: vesselsim_clients::cli::ServerArgs,
    /// Output folder (frame_*.vtu and series.pvd).
    #[arg(long)]
    out: PathBuf,
    /// Stream the scene's visual model instead of the mechanical surface.
    #[arg(long)]
    visual: bool,
    /// Keep every N-th step (1 kHz physics: 50 gives 20 frames a second).
    #[arg(long, default_value_t = 50)]
    every: u32,
    /// Seconds of wall-clock time to record (the recording also stops at
    /// --frames).
    #[arg(long, default_value_t = 5.0)]
    duration: f64,
    /// At most this many frames.
    #[arg(long, default_value_t = 100_000)]
    frames: usize,
    /// Render the last frame to this PNG.
    #[arg(long)]
    png: Option<PathBuf>,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

fn main() -> ExitCode {
    vesselsim_clients::cli::finish("vessel-view", run(Cli::parse()))
}

fn run(cli: Cli) -> Result<(), Ending> {
    if !cli.server.server.starts_with("tcp://") {
        return Err(Ending::Failed(format!(
            "--server {}: vessel-view needs tcp:// (the scene description travels over TCP)",
            cli.server.server
        )));
    }
    if !(cli.duration > 0.0 && cli.duration.is_finite()) || cli.every == 0 {
        return Err("--duration must be > 0 s and --every ≥ 1".into());
    }
    let mut conn = Connection::connect_with_token(
        &cli.server.server,
        cli.server.role_or(Role::Renderer),
        "vessel-view",
        cli.server.token.as_deref(),
    )?;
    let mut last = std::time::Instant::now();
    let report = record(
        &mut conn,
        &ViewOptions {
            out_dir: cli.out.clone(),
            visual: cli.visual,
            decimation: cli.every,
            duration_s: cli.duration,
            max_frames: cli.frames,
            png: cli.png.clone(),
        },
        |n| {
            if last.elapsed().as_secs_f64() >= 1.0 {
                last = std::time::Instant::now();
                eprintln!("… {n} frames");
            }
        },
    )?;
    for f in &report.faults {
        eprintln!(
            "warning: the server reported FAULT at {f}; later frames show the last good state"
        );
    }
    if cli.json {
        vesselsim_clients::cli::print_json(&report)?;
    } else {
        println!(
            "wrote {} frames ({} vertices, {} triangles) indexed by {}; max displacement {:.4e} m{}",
            report.frames,
            report.vertices,
            report.triangles,
            report.pvd.display(),
            report.max_displacement_m,
            cli.png.map(|p| format!("; snapshot {}", p.display())).unwrap_or_default()
        );
    }
    match report.faults.first() {
        Some(f) => Err(Ending::Fault(format!(
            "the server reported FAULT at {f} ({} in all)",
            report.faults.len()
        ))),
        None => Ok(()),
    }
}
