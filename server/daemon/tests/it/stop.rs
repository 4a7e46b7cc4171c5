//! Stopping the server: SIGINT or SIGTERM the moment the `listening` line
//! appears ends it cleanly (exit 0), as a supervisor or a script expects.
//! The server is started with SIGINT ignored, as a shell's background job
//! is: a signal that comes before the server installs its own handler is
//! then lost and the server keeps running, so the test can tell whether
//! the handler is installed before the line is printed.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Starts vesseld under `sh` with SIGINT ignored, sends `signal` as soon
/// as the listening line is read, and returns how the server ended.
fn stop_at_listening_line(signal: i32) -> Option<std::process::ExitStatus> {
    let script = format!(
        "trap '' INT; exec '{}' serve --listen 127.0.0.1:0 --no-shm",
        env!("CARGO_BIN_EXE_vesseld")
    );
    let mut child = Command::new("sh")
        .args(["-c", &script])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("sh starts vesseld");
    let mut out = BufReader::new(child.stdout.take().unwrap());
    let mut line = String::new();
    out.read_line(&mut line).unwrap();
    assert!(line.contains("listening on"), "first line: {line:?}");
    // Straight from this thread (no `kill` process to spawn): the signal
    // lands within microseconds of the line, while the server goes on.
    // SAFETY: a signal to our own child, whose pid we hold (sh exec'd it).
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, signal) }, 0);
    // Drain stdout so a shutdown line cannot block on a full pipe.
    std::thread::spawn(move || {
        let mut rest = String::new();
        while out.read_line(&mut rest).map(|n| n > 0).unwrap_or(false) {}
    });
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        if let Some(status) = child.try_wait().unwrap() {
            return Some(status);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let _ = child.kill();
    let _ = child.wait();
    None
}

#[test]
fn a_sigint_sent_the_moment_the_listening_line_appears_stops_the_server() {
    // Several starts: the window before a late handler is short, and each
    // start is a new chance to fall in it.
    for attempt in 0..5 {
        let status = stop_at_listening_line(libc::SIGINT);
        assert!(
            status.is_some_and(|s| s.success()),
            "start {attempt}: vesseld did not stop cleanly on SIGINT sent at its listening line ({status:?})"
        );
    }
}

#[test]
fn a_sigterm_sent_the_moment_the_listening_line_appears_stops_the_server() {
    let status = stop_at_listening_line(libc::SIGTERM);
    assert!(
        status.is_some_and(|s| s.success()),
        "vesseld did not stop cleanly on SIGTERM at its listening line ({status:?})"
    );
}
