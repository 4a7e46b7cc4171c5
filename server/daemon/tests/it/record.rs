//! The session recorder between a real console and the real server over
//! loopback TCP: every frame both ways is recorded with its time, and the
//! recording replays against a fresh server with the same commands and no
//! errors.

use crate::common;

use common::Server;
use std::path::Path;
use vesselsim_clients::connection::Connection;
use vesselsim_clients::console::{replay, Pacing, ReplayOptions};
use vesselsim_clients::record::{self, Recorder};
use vesselsim_proto::messages::Role;

#[test]
fn a_recorded_session_lists_every_frame_and_replays() {
    let server = Server::start_with(&["--no-shm"]);
    let out = std::env::temp_dir().join(format!("vesselsim-rec-{}.vrec", std::process::id()));
    let rec = Recorder::start(
        "127.0.0.1:0".parse().unwrap(),
        server.addr.parse().unwrap(),
        &out,
    )
    .unwrap();
    let trace = vesselsim_io::trace::read(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/traces/catheter_probe_468.csv"),
    )
    .unwrap();
    let mut conn =
        Connection::connect(&format!("tcp://{}", rec.addr), Role::Master, "recorded").unwrap();
    let sent = replay(
        &mut conn,
        &trace,
        &ReplayOptions {
            pacing: Pacing::RealTime,
            repeat: false,
            duration_s: Some(0.3),
            dt: 1e-3,
        },
        |_| {},
    )
    .unwrap();
    drop(conn);
    // Until every pose sent has passed the proxy into the file (it relays
    // on its own threads), at most 10 s.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    loop {
        rec.flush().unwrap();
        let relayed = record::read(&out)
            .map(|e| record::summarize(&e).to_server.get("ServoCp").copied())
            .unwrap_or(None);
        if relayed == Some(sent.poses_sent) {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "{relayed:?} of {} poses recorded after 10 s",
            sent.poses_sent
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    rec.stop().unwrap();
    let entries = record::read(&out).unwrap();
    let s = record::summarize(&entries);
    assert_eq!(s.connections, 1);
    assert_eq!(s.to_server.get("Hello"), Some(&1), "{s:?}");
    assert_eq!(
        s.to_server.get("ServoCp").copied(),
        Some(sent.poses_sent),
        "{s:?}"
    );
    assert_eq!(s.to_client.get("Welcome"), Some(&1), "{s:?}");
    // Timestamps never go backwards within a direction of a connection.
    let ts: Vec<u64> = entries
        .iter()
        .filter(|e| e.direction == record::Direction::ToServer)
        .map(|e| e.t_ns)
        .collect();
    assert!(ts.windows(2).all(|w| w[0] <= w[1]));
    // Replayed against a fresh server: the same commands, accepted.
    let fresh = Server::start_with(&["--no-shm"]);
    let again = record::replay(&entries, fresh.addr.parse().unwrap()).unwrap();
    assert_eq!(again.to_server.get("ServoCp"), s.to_server.get("ServoCp"));
    assert_eq!(again.to_client.get("Welcome"), Some(&1), "{again:?}");
    assert!(!again.to_client.contains_key("Error"), "{again:?}");
    // A file that is not a recording is refused by name.
    std::fs::write(&out, b"nonsense").unwrap();
    let e = record::read(&out).unwrap_err();
    assert!(e.contains("not a vessel-record file"), "{e}");
    std::fs::remove_file(&out).ok();
}
