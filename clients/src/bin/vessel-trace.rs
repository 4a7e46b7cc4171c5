//! `vessel-trace`: device traces.
//!
//! - `vessel-trace check FILE`: read a trace as `vesseld` and the console
//!   would, and say what it holds and what was tolerated;
//! - `vessel-trace convert-davinci --input F.TXT --output T.csv
//!   [--duration S]`: convert the real da Vinci recording (see
//!   `vesselsim_clients::davinci` for the mapping).

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "vessel-trace",
    version,
    about = "Check and convert device traces",
    after_help = vesselsim_clients::cli::EXIT_STATUS
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Read a trace and report what it holds.
    Check { file: PathBuf },
    /// Convert the MRDLab da Vinci recording to a tool trace.
    ConvertDavinci {
        #[arg(long)]
        input: PathBuf,
        #[arg(long)]
        output: PathBuf,
        /// Keep at most this many seconds.
        #[arg(long)]
        duration: Option<f64>,
    },
}

fn main() -> ExitCode {
    vesselsim_clients::cli::finish(
        "vessel-trace",
        run(Cli::parse()).map_err(vesselsim_clients::cli::Ending::from),
    )
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Cmd::Check { file } => {
            let t = vesselsim_io::trace::read(&file).map_err(|e| e.to_string())?;
            let r = &t.report;
            println!(
                "{}: ok: {} samples over {:.3} s (from t = {} s in the file's clock); {} rows read, {} repeated times dropped, {} backward times dropped, {} dropouts skipped{}",
                file.display(),
                t.samples.len(),
                t.span().1,
                r.t0,
                r.rows,
                r.dropped_repeats,
                r.dropped_backwards,
                r.skipped_dropouts,
                if r.ignored_columns.is_empty() {
                    String::new()
                } else {
                    format!("; ignored columns {:?}", r.ignored_columns)
                }
            );
            Ok(())
        }
        Cmd::ConvertDavinci {
            input,
            output,
            duration,
        } => {
            if let Some(d) = duration {
                if !(d > 0.0 && d.is_finite()) {
                    return Err(format!("--duration {d}: expected seconds > 0"));
                }
            }
            let text = std::fs::read_to_string(&input)
                .map_err(|e| format!("{}: cannot read: {e}", input.display()))?;
            let name = input
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                .unwrap_or_default();
            let csv = vesselsim_clients::davinci::convert(&text, &name, duration)?;
            std::fs::write(&output, csv)
                .map_err(|e| format!("{}: cannot write: {e}", output.display()))?;
            eprintln!("vessel-trace: wrote {}", output.display());
            Ok(())
        }
    }
}
