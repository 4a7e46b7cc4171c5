//! One lease rule for every transport (issue 31): a master not heard from
//! for `master_silence_s` loses the tool even while its connection stays
//! open, so a frozen console's last pose is not left pressing the wall.
//! Before, a TCP master's open connection was its lease: one that sent a
//! pose and froze held the tool, pressing, for as long as the socket
//! lived. The client library's heartbeat keeps a master that merely holds
//! still. (The browser's page, OpenIGTLink and Zenoh are checked in their
//! own files; shared memory's key counts as the TCP master's voice.)

use crate::common;

use common::{Client, Server};
use std::time::{Duration, Instant};
use vesselsim_clients::connection::Connection;
use vesselsim_proto::messages::*;

/// The lease in these tests: long enough that the checks made while it
/// holds (one refused connection) and a test thread's stalls on a loaded
/// machine (more than 2 s were seen beside a build) fit well within it,
/// short enough to keep each test to about ten seconds.
pub const SILENCE_S: f64 = 3.0;

/// A daemon configuration with `master_silence_s = SILENCE_S`.
pub fn lease_config(name: &str) -> std::path::PathBuf {
    let toml = std::env::temp_dir().join(format!(
        "vesselsim-lease-{name}-{}.toml",
        std::process::id()
    ));
    std::fs::write(&toml, format!("master_silence_s = {SILENCE_S}\n")).unwrap();
    toml
}

/// vesseld with `master_silence_s = SILENCE_S`, logging to `log`.
fn serve_with_lease(name: &str, extra: &[&str], log: &std::path::Path) -> Server {
    let toml = lease_config(name);
    let mut args = vec!["--config", toml.to_str().unwrap(), "--no-shm"];
    args.extend_from_slice(extra);
    Server::start_logged(&args, log)
}

use common::pose_along_x as pose;

/// Presses the wall from the axis to 2.3 mm along x in 40 poses from
/// `seq`; the time of the last.
fn press(master: &mut Client, seq: u64) -> Instant {
    for k in 0..=40 {
        master.send(&pose(seq + k, 0.0023 * k as f64 / 40.0));
        std::thread::sleep(Duration::from_millis(2));
    }
    Instant::now()
}

fn pressing(watcher: &mut Client, after: u64) -> ContactSample {
    watcher.until(5000, |o| match o {
        Output::MeasuredCf(c) if c.tick > after && c.in_contact && c.force_n[0] < -0.01 => Some(c),
        _ => None,
    })
}

/// Whether a second master is admitted now, and why not.
pub fn second_master(addr: &str) -> Result<Connection, String> {
    Connection::connect(&format!("tcp://{addr}"), Role::Master, "second").map_err(|e| e.to_string())
}

#[test]
fn a_silent_tcp_master_loses_the_tool_and_a_quiet_library_master_keeps_it() {
    let log = std::env::temp_dir().join(format!("vesselsim-lease-{}.log", std::process::id()));
    let server = serve_with_lease("tcp", &[], &log);
    let (mut watcher, _) = Client::hello(&server.addr, Role::Haptic);
    watcher.send(&common::contact_only());
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    let last = press(&mut master, 0);
    // Silent for less than the lease: still the master's.
    let early = second_master(&server.addr);
    assert!(
        last.elapsed().as_secs_f64() < SILENCE_S,
        "the machine took the whole lease to get here"
    );
    let pressed = pressing(&mut watcher, 0);
    assert!(
        early.as_ref().is_err_and(|e| e.contains("holds the tool")),
        "a second master admitted while the first held: {:?}",
        early.err()
    );
    // Then, with the connection still open, the tool is released.
    let released = watcher.until(20_000, |o| match o {
        Output::MeasuredCf(c) if c.tick > pressed.tick && !c.in_contact => Some(c),
        _ => None,
    });
    let silent_for = last.elapsed().as_secs_f64();
    assert_eq!(released.force_n, [0.0; 3]);
    // 5 % of slack: the watch runs every 20 ms and the watcher reads late.
    assert!(
        silent_for > 0.95 * SILENCE_S,
        "released after {silent_for:.2} s of silence; the lease is {SILENCE_S} s"
    );
    // Heard again with the tool free: its lease resumes, it presses.
    press(&mut master, 100);
    let again = pressing(&mut watcher, released.tick);
    assert!(again.force_n[0] < -0.01);

    // A master of the client library holding still (no command, only its
    // reads) for twice the lease keeps the tool by its heartbeat.
    drop(master);
    let url = format!("tcp://{}", server.addr);
    let t0 = Instant::now();
    let mut quiet = loop {
        match Connection::connect(&url, Role::Master, "quiet") {
            Ok(c) => break c,
            Err(_) if t0.elapsed() < Duration::from_secs(10) => {
                std::thread::sleep(Duration::from_millis(20))
            }
            Err(e) => panic!("the first master's place never came free: {e}"),
        }
    };
    for k in 0..=40 {
        quiet
            .send(&pose(200 + k, 0.0023 * k as f64 / 40.0))
            .unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let held = pressing(&mut watcher, again.tick);
    let still = Instant::now();
    while still.elapsed().as_secs_f64() < 2.0 * SILENCE_S {
        quiet.latest_contact().unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let late = pressing(&mut watcher, held.tick);
    assert!(late.force_n[0] < -0.01, "{late:?}");
    assert!(
        second_master(&server.addr).is_err_and(|e| e.contains("holds the tool")),
        "the quiet master lost the tool"
    );
    drop(quiet);
    drop(watcher);
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        text.contains("the master fell silent: tool released"),
        "{text}"
    );
    assert!(text.contains("its lease resumes"), "{text}");
    std::fs::remove_file(&log).ok();
}
