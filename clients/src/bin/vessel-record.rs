//! `vessel-record`: record a whole session between clients and `vesseld`
//! (a TCP proxy that writes every frame, timestamped), list a recording,
//! or replay it against a server.
//!
//! vessel-record record --listen 127.0.0.1:7879 --server tcp://127.0.0.1:7878 --out S.vrec [--duration S]
//! vessel-record show S.vrec [--json]
//! vessel-record replay S.vrec --server tcp://127.0.0.1:7878 [--json]

use clap::{Parser, Subcommand};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use vesselsim_clients::connection::Endpoint;
use vesselsim_clients::record;

#[derive(Parser)]
#[command(
    name = "vessel-record",
    version,
    about = "Record and replay vesseld sessions"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Proxy clients to the server and record every frame.
    Record {
        /// Where clients connect instead of the server.
        #[arg(long, default_value = "127.0.0.1:7879")]
        listen: SocketAddr,
        #[arg(long, default_value = "tcp://127.0.0.1:7878")]
        server: String,
        #[arg(long)]
        out: PathBuf,
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Summarise a recording.
    Show {
        file: PathBuf,
        #[arg(long)]
        json: bool,
    },
    /// Re-send a recording's client frames at their times.
    Replay {
        file: PathBuf,
        #[arg(long, default_value = "tcp://127.0.0.1:7878")]
        server: String,
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    vesselsim_clients::cli::finish("vessel-record", run(Cli::parse()))
}

fn tcp(url: &str) -> Result<SocketAddr, String> {
    match url.parse::<Endpoint>()? {
        Endpoint::Tcp(a) => Ok(a),
        Endpoint::Shm(_) => Err(format!(
            "{url}: sessions are recorded over TCP; expected tcp://"
        )),
    }
}

fn print(s: &record::Summary, json: bool) -> Result<(), String> {
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(s).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{} connections, {} frames over {:.3} s; to the server {:?}; to clients {:?}",
            s.connections, s.frames, s.duration_s, s.to_server, s.to_client
        );
    }
    Ok(())
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Cmd::Record {
            listen,
            server,
            out,
            duration,
        } => {
            let upstream = tcp(&server)?;
            let rec = record::Recorder::start(listen, upstream, &out)?;
            eprintln!(
                "vessel-record: clients connect to {}; recording to {}",
                rec.addr,
                out.display()
            );
            let t0 = std::time::Instant::now();
            loop {
                std::thread::sleep(std::time::Duration::from_millis(200));
                rec.flush()?;
                if duration.is_some_and(|d| t0.elapsed().as_secs_f64() >= d) {
                    break;
                }
            }
            rec.stop()
        }
        Cmd::Show { file, json } => print(&record::summarize(&record::read(&file)?), json),
        Cmd::Replay { file, server, json } => {
            let entries = record::read(&file)?;
            print(&record::replay(&entries, tcp(&server)?)?, json)
        }
    }
}
