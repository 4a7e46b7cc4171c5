//! Trust and roles over real loopback TCP: a server started with
//! `--token-file` refuses a missing or wrong token with a clear error and
//! never writes the token to its log; exactly one master holds the tool
//! (a second is refused, or takes over under `master_policy =
//! "take-over"` and the first is told and becomes read-only); the client
//! limit refuses the client past it.

use crate::common;

use common::{Client, Server};
use std::io::{BufRead, BufReader};
use std::process::{Command as Process, Stdio};
use std::time::{Duration, Instant};
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

const TOKEN: &str = "a-long-enough-secret-0123456789";

fn temp(name: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("vesselsim-sec-{}-{name}", std::process::id()))
}

/// A Hello with `token`, and the server's first answer.
fn hello(addr: &str, role: Role, token: Option<&str>) -> (Client, Output) {
    let mut c = Client::connect(addr);
    c.send(&Hello {
        magic: MAGIC,
        version: PROTOCOL_VERSION,
        role,
        token: token.map(str::to_string),
        client_name: "security-test".into(),
    });
    let out = c.recv().expect("an answer");
    (c, out)
}

#[test]
fn a_token_is_required_compared_and_never_logged() {
    let token_file = temp("token");
    std::fs::write(&token_file, format!("{TOKEN}\n")).unwrap();
    let log = temp("log");
    let mut child = Process::new(env!("CARGO_BIN_EXE_vesseld"))
        .args([
            "serve",
            "--listen",
            "127.0.0.1:0",
            "--no-shm",
            "--token-file",
        ])
        .arg(&token_file)
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    let addr = line
        .split_whitespace()
        .find(|w| w.starts_with("127.0.0.1:"))
        .unwrap()
        .to_string();
    for (token, needle) in [
        (None, "requires a token; none was given"),
        (Some("a-long-enough-secret-0123456780"), "not the one"),
        (Some("short"), "not the one"),
    ] {
        let (_, answer) = hello(&addr, Role::Master, token);
        match answer {
            Output::Refused(e) => {
                assert_eq!(e.code, ErrorCode::Unauthorized);
                assert!(e.message.contains(needle), "{}", e.message);
            }
            other => panic!("{token:?}: expected Refused, got {other:?}"),
        }
    }
    let (_, answer) = hello(&addr, Role::Observer, Some(TOKEN));
    assert!(matches!(answer, Output::Welcome(_)), "{answer:?}");
    common::unsafe_kill(child.id(), 15);
    let _ = child.wait();
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("bad or missing token"), "{text}");
    assert!(
        !text.contains(TOKEN) && !text.contains("0123456780"),
        "the log holds a token"
    );
    std::fs::remove_file(&token_file).ok();
    std::fs::remove_file(&log).ok();
}

#[test]
fn one_master_at_a_time_is_refused_by_default() {
    let server = Server::start_with(&["--no-shm"]);
    let (mut first, _) = Client::hello(&server.addr, Role::Master);
    let (_, answer) = hello(&server.addr, Role::Master, None);
    match answer {
        Output::Refused(e) => {
            assert_eq!(e.code, ErrorCode::MasterTaken);
            assert!(e.message.contains("only one master"), "{}", e.message);
        }
        other => panic!("expected Refused, got {other:?}"),
    }
    // The first still controls the tool.
    first.send(&Command::Pause);
    first.send(&Command::Ping { seq: 1 });
    let pong = first.until(100, |o| match o {
        Output::Pong { seq } => Some(seq),
        Output::Error(e) => panic!("{e:?}"),
        _ => None,
    });
    assert_eq!(pong, 1);
    // Once it leaves, a new master is accepted.
    drop(first);
    let t0 = Instant::now();
    loop {
        let (_, answer) = hello(&server.addr, Role::Master, None);
        if matches!(answer, Output::Welcome(_)) {
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(3), "{answer:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn take_over_tells_the_first_master_and_makes_it_read_only_and_limits_hold() {
    let cfg = temp("takeover.toml");
    std::fs::write(
        &cfg,
        "master_policy = \"take-over\"\nmax_clients = 3\nshm = false\n",
    )
    .unwrap();
    let server = Server::start_with(&["--no-shm", "--config", cfg.to_str().unwrap()]);
    let (mut first, _) = Client::hello(&server.addr, Role::Master);
    let (mut second, w) = Client::hello(&server.addr, Role::Master);
    let told = first.until(200, |o| match o {
        Output::Error(e) if e.code == ErrorCode::MasterTaken => Some(e),
        _ => None,
    });
    assert!(
        told.message.contains(&format!("client {}", w.client_id)),
        "{told:?}"
    );
    // The first is read-only now; the second controls.
    first.send(&Command::ServoCf(ServoCf {
        seq: 7,
        force_n: [0.01, 0.0, 0.0],
        target: ForceTarget::Node(200),
    }));
    let e = first.until(200, |o| match o {
        Output::Error(e) if e.seq == Some(7) => Some(e),
        _ => None,
    });
    assert_eq!(e.code, ErrorCode::MasterTaken);
    second.send(&Command::ClearForces);
    second.send(&Command::Ping { seq: 2 });
    let ok = second.until(200, |o| match o {
        Output::Pong { seq } => Some(seq),
        Output::Error(e) => panic!("{e:?}"),
        _ => None,
    });
    assert_eq!(ok, 2);
    // max_clients = 3: a third is accepted, a fourth refused (Busy).
    let (_third, _) = Client::hello(&server.addr, Role::Observer);
    let (_, answer) = hello(&server.addr, Role::Observer, None);
    match answer {
        Output::Refused(e) => {
            assert_eq!(e.code, ErrorCode::Busy);
            assert!(e.message.contains("max_clients = 3"), "{}", e.message);
        }
        other => panic!("expected Refused, got {other:?}"),
    }
    std::fs::remove_file(&cfg).ok();
}

#[test]
fn a_flooding_client_is_rate_limited_and_poses_outside_the_workspace_refused() {
    let cfg = temp("limits.toml");
    std::fs::write(
        &cfg,
        "max_commands_per_s = 200.0\nshm = false\nworkspace = { min = [-0.01, -0.01, -0.01], max = [0.01, 0.01, 0.04] }\n",
    )
    .unwrap();
    let server = Server::start_with(&["--no-shm", "--config", cfg.to_str().unwrap()]);
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    // Outside the workspace (0.5 m away): refused, naming the bounds.
    master.send(&Command::ServoCp(ServoCp {
        seq: 1,
        client_time_s: 0.0,
        position_m: [0.5, 0.0, 0.015],
        orientation: [1.0, 0.0, 0.0, 0.0],
    }));
    let e = master.until(100, |o| match o {
        Output::Error(e) if e.seq == Some(1) => Some(e),
        _ => None,
    });
    assert_eq!(e.code, ErrorCode::InvalidCommand);
    assert!(e.message.contains("outside the workspace"), "{}", e.message);
    // 1000 pings at once against 200 per second: most dropped, the client
    // told (Busy, with the count), and it still gets answers.
    for k in 0..1000 {
        master.send(&Command::Ping { seq: 100 + k });
    }
    let mut pongs = 0;
    let mut told = None;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_millis(1500) {
        master
            .stream
            .set_read_timeout(Some(Duration::from_millis(300)))
            .unwrap();
        match master.recv() {
            Some(Output::Pong { .. }) => pongs += 1,
            Some(Output::Error(e)) if e.code == ErrorCode::Busy => told = Some(e),
            Some(_) => {}
            None => break,
        }
        if told.is_some() && pongs > 0 && t0.elapsed() > Duration::from_millis(500) {
            break;
        }
    }
    let told = told.expect("the client is told it was rate limited");
    assert!(
        told.message.contains("max_commands_per_s = 200"),
        "{}",
        told.message
    );
    assert!(
        pongs > 0 && pongs < 1000,
        "{pongs} pongs for 1000 pings at 200/s"
    );
    std::fs::remove_file(&cfg).ok();
}

#[test]
fn subscription_decimation_outside_its_bounds_is_refused() {
    let server = Server::start_with(&["--no-shm"]);
    let (mut r, _) = Client::hello(&server.addr, Role::Renderer);
    for bad in [0u32, 100_001] {
        r.send(&Command::Subscribe(Subscribe {
            displacements: Some(DisplacementStream {
                decimation: bad,
                nodes: NodeSet::All,
            }),
            contact: false,
            state: false,
            stats: false,
        }));
        let e = r.until(200, |o| match o {
            Output::Error(e) => Some(e),
            _ => None,
        });
        assert_eq!(e.code, ErrorCode::InvalidCommand);
        assert!(
            e.message.contains(&format!("decimation {bad}")) && e.message.contains("1 to 100000"),
            "{}",
            e.message
        );
    }
}

/// Issue 31: 500 bad-token connections wrote 500 WARN lines in 0.3 s (the
/// refusal cap was per caller, and every connection is a new caller). Now
/// one address gets a one-second burst of five lines and five a second,
/// and the next line written says how many were held back.
#[test]
fn a_flood_of_bad_tokens_writes_a_few_lines_and_counts_the_rest() {
    let token_file = temp("flood-token");
    std::fs::write(&token_file, format!("{TOKEN}\n")).unwrap();
    let log = temp("flood-log");
    let server = Server::start_logged(
        &["--no-shm", "--token-file", token_file.to_str().unwrap()],
        &log,
    );
    let flood = 200;
    let started = Instant::now();
    for _ in 0..flood {
        let (_, answer) = hello(
            &server.addr,
            Role::Observer,
            Some("not-the-token-000000000"),
        );
        assert!(matches!(answer, Output::Refused(ref e) if e.code == ErrorCode::Unauthorized));
    }
    let elapsed = started.elapsed().as_secs_f64();
    // A second later the bucket is full again: this line is written and
    // carries the count of the flood's unwritten ones.
    std::thread::sleep(Duration::from_millis(1100));
    let (_, answer) = hello(&server.addr, Role::Observer, None);
    assert!(matches!(answer, Output::Refused(_)));
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("bad or missing token"))
        .collect();
    // The gate's burst (5) and refill (5/s) over the flood's time, and the
    // last line: what may have been written at most.
    let allowed = (5.0 + 5.0 * elapsed).ceil() as usize + 1;
    assert!(
        lines.len() <= allowed && lines.len() < flood / 4,
        "{} lines for {flood} refusals in {elapsed:.2} s (at most {allowed}):\n{text}",
        lines.len()
    );
    // Every refusal is either a line or counted in the next line's
    // held_back: none vanishes.
    let held_back = |l: &str| -> usize {
        l.split("held_back=")
            .nth(1)
            .and_then(|r| r.split(|c: char| !c.is_ascii_digit()).next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("no held_back count in {l:?}"))
    };
    let counted: usize = lines.iter().map(|l| held_back(l)).sum();
    assert_eq!(counted + lines.len(), flood + 1, "{text}");
    assert!(
        held_back(lines.last().unwrap()) > 0,
        "the last line does not say what was held back"
    );
    std::fs::remove_file(&token_file).ok();
    std::fs::remove_file(&log).ok();
}
