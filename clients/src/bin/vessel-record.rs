//! `vessel-record`: record a whole session between clients and `vesseld`
//! (a TCP proxy that writes every frame, timestamped), list a recording,
//! or replay it against a server.
//!
//! vessel-record record --listen 127.0.0.1:7879 --server tcp://127.0.0.1:7878 --out S.vrec [--duration S]
//! vessel-record show S.vrec [--json]
//! vessel-record replay S.vrec --server tcp://127.0.0.1:7878 [--json]
//! vessel-record replay S.vsession [--tolerance T] [--json]
//!
//! A file written by `vesseld serve --record` (a server session) is
//! replayed offline and deterministically: the recorded commands re-run
//! through the engine and every tick's outputs checked against the
//! recorded ones (exit 1 on the first difference beyond the tolerance,
//! or on a damaged file; a torn tail from a crash is reported, not an
//! error).

use clap::{Parser, Subcommand};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::ExitCode;
use vesselsim_clients::connection::Endpoint;
use vesselsim_clients::{record, session};

#[derive(Parser)]
#[command(
    name = "vessel-record",
    version,
    about = "Record and replay vesseld sessions",
    after_help = vesselsim_clients::cli::EXIT_STATUS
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
        /// The server the clients are proxied to.
        #[arg(long, default_value = "tcp://127.0.0.1:7878")]
        server: String,
        /// The recording file to write.
        #[arg(long)]
        out: PathBuf,
        /// Stop after this many seconds (default: until Ctrl-C).
        #[arg(long)]
        duration: Option<f64>,
    },
    /// Summarise a recording: a proxy recording (`record`) or a server
    /// session recording (`vesseld serve --record FILE`).
    Show {
        file: PathBuf,
        /// Print the summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Re-send a proxy recording's client frames at their times, or
    /// re-run a server session recording and check its outputs.
    Replay {
        file: PathBuf,
        /// The server a proxy recording's frames are re-sent to (a session
        /// recording is re-run in-process and needs none).
        #[arg(long, default_value = "tcp://127.0.0.1:7878")]
        server: String,
        /// Session replay: largest accepted difference (m, N); 0 = bit-identical.
        #[arg(long, default_value_t = 0.0)]
        tolerance: f64,
        /// Print the report as one JSON object.
        #[arg(long)]
        json: bool,
    },
}

fn main() -> ExitCode {
    vesselsim_clients::cli::finish(
        "vessel-record",
        run(Cli::parse()).map_err(vesselsim_clients::cli::Ending::from),
    )
}

fn tcp(url: &str) -> Result<SocketAddr, String> {
    match url.parse::<Endpoint>()? {
        Endpoint::Tcp(a) => Ok(a),
        Endpoint::Shm { .. } => Err(format!(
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
        Cmd::Show { file, json } if is_session(&file) => show_session(&file, json),
        Cmd::Show { file, json } => print(&record::summarize(&record::read(&file)?), json),
        Cmd::Replay {
            file,
            server,
            tolerance,
            json,
        } => {
            if is_session(&file) {
                return replay_session(&file, tolerance, json);
            }
            let entries = record::read(&file)?;
            print(&record::replay(&entries, tcp(&server)?)?, json)
        }
    }
}

/// Whether `file` is a server session recording (by its magic).
fn is_session(file: &std::path::Path) -> bool {
    use std::io::Read;
    let mut magic = [0u8; 8];
    std::fs::File::open(file)
        .and_then(|mut f| f.read_exact(&mut magic))
        .is_ok()
        && &magic == vesselsim_clients::proto::session::SESSION_MAGIC
}

/// `show` on a server session recording (`vesseld serve --record`).
fn show_session(file: &std::path::Path, json: bool) -> Result<(), String> {
    let s = session::summarize(file)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&s).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{}: session of {} (vesseld {}, {} Hz): {} ticks, sim time {:.3} to {:.3} s, {} commands, {} ticks in contact, {} faults, {} ticks lost; {}",
            s.file,
            s.scene,
            s.server_version,
            s.rate_hz,
            s.ticks,
            s.first_sim_time_s,
            s.last_sim_time_s,
            s.commands,
            s.ticks_in_contact,
            s.faults,
            s.lost,
            if s.clean_shutdown {
                "ended by a clean shutdown".to_string()
            } else {
                format!("no clean shutdown; tail {:?}", s.tail)
            }
        );
    }
    Ok(())
}

fn replay_session(file: &std::path::Path, tolerance: f64, json: bool) -> Result<(), String> {
    use vesselsim_clients::proto::session::SessionTail;
    if !(tolerance >= 0.0 && tolerance.is_finite()) {
        return Err(format!(
            "--tolerance {tolerance}: expected a finite value >= 0"
        ));
    }
    let r = session::replay(file, tolerance)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).map_err(|e| e.to_string())?
        );
    } else {
        println!(
            "{}: {} of {} recorded ticks replayed ({} commands); largest difference {:e} m, {:e} N",
            r.file,
            r.ticks_replayed,
            r.ticks_recorded,
            r.commands,
            r.max_displacement_diff_m,
            r.max_force_diff_n
        );
        println!(
            "recorded: {} ticks in contact, largest displacement {:.3e} m",
            r.ticks_in_contact, r.max_recorded_displacement_m
        );
        match &r.tail {
            SessionTail::Clean if r.clean_shutdown => println!("ends with the server's clean shutdown"),
            SessionTail::Clean => println!("ends at a record boundary, without the shutdown record"),
            SessionTail::Torn { offset, bytes } => println!(
                "torn tail: {bytes} bytes at offset {offset} after the last whole record (the server stopped before syncing them); ignored"
            ),
            SessionTail::Corrupt { .. } => {}
        }
        if let Some(t) = r.gap_at_tick {
            println!("the server lost ticks before tick {t}: replay checked up to there");
        }
    }
    if let SessionTail::Corrupt { offset, reason } = &r.tail {
        return Err(format!(
            "{}: damaged record at offset {offset}: {reason}; replayed up to there",
            file.display()
        ));
    }
    match &r.first_mismatch {
        Some(m) => Err(format!(
            "{}: tick {} differs from the recording: {}",
            file.display(),
            m.tick,
            m.what
        )),
        None => Ok(()),
    }
}
