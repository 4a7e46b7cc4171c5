//! Loss-free session recording: `vesseld serve --record FILE` with a real
//! master over loopback TCP, the server killed with SIGKILL, and the file
//! read back — whole up to the last sync, a torn tail reported and never
//! decoded — then replayed deterministically (`vessel-record replay`'s
//! library call), tick by tick, against the recorded outputs.

use crate::common;

use common::Server;
use std::path::{Path, PathBuf};
use std::time::Duration;
use vesselsim_clients::connection::Connection;
use vesselsim_clients::console::{replay, scripted, Pacing, ReplayOptions};
use vesselsim_clients::session;
use vesselsim_proto::messages::Role;
use vesselsim_proto::session::{
    SessionCommand, SessionReader, SessionRecord, SessionTail, SessionWriter,
};

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("vesselsim-{}-{name}", std::process::id()))
}

/// Serves the default scene with recording on, pokes the wall with a
/// master for `seconds`, and returns the server and the poses sent.
fn record_a_poke(file: &Path, seconds: f64) -> (Server, u64) {
    let server = Server::start_with(&[
        "--no-shm",
        "--record",
        file.to_str().unwrap(),
        "--record-sync-ms",
        "20",
    ]);
    let mut conn = Connection::connect(&format!("tcp://{}", server.addr), Role::Master, "poke")
        .expect("master connects");
    let sent = replay(
        &mut conn,
        &scripted("poke").unwrap(),
        &ReplayOptions {
            pacing: Pacing::RealTime,
            repeat: false,
            duration_s: Some(seconds),
            dt: 1e-3,
        },
        |_| {},
    )
    .expect("the poke replays");
    drop(conn);
    (server, sent.poses_sent)
}

/// The poses among the recorded ticks' commands.
fn recorded_poses(ticks: &[vesselsim_proto::session::SessionTick]) -> u64 {
    ticks
        .iter()
        .flat_map(|t| &t.commands)
        .filter(|c| matches!(c, SessionCommand::Pose { .. }))
        .count() as u64
}

fn ticks(file: &Path) -> (Vec<vesselsim_proto::session::SessionTick>, SessionTail) {
    let mut r = SessionReader::open(file).expect("the recording opens");
    let mut ticks = Vec::new();
    for rec in r.by_ref() {
        if let SessionRecord::Tick(t) = rec {
            ticks.push(t);
        }
    }
    (ticks, r.tail().cloned().unwrap())
}

#[test]
fn a_killed_server_leaves_a_recording_that_replays_bit_for_bit() {
    let file = temp("killed.vsession");
    let (mut server, poses) = record_a_poke(&file, 1.3);
    // Once the last command is on disk (a sync every 20 ms), no chance to
    // flush anything more.
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    while recorded_poses(&ticks(&file).0) < poses {
        assert!(
            std::time::Instant::now() < deadline,
            "the last pose was not synced to the recording within 10 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    server.child.kill().unwrap(); // SIGKILL
    server.child.wait().unwrap();

    let (ticks, tail) = ticks(&file);
    assert!(
        !matches!(tail, SessionTail::Corrupt { .. }),
        "a crash leaves a whole or torn tail, not damage: {tail:?}"
    );
    // Every tick from the first, none lost, none twice. (How many ticks
    // 1.3 s holds depends on the machine's load: 1300 at full rate, 238
    // seen under the full suite on two cores; 50 is a recording.)
    assert!(ticks.len() > 50, "only {} ticks recorded", ticks.len());
    for (k, t) in ticks.iter().enumerate() {
        assert_eq!(t.tick, k as u64 + 1, "ticks out of order or missing");
        assert_eq!(t.lost_before, 0, "tick {} lost records before it", t.tick);
    }
    // Every pose the master sent was applied and recorded, and read back
    // after the kill.
    assert_eq!(recorded_poses(&ticks), poses);

    let r = session::replay(&file, 0.0).unwrap();
    assert_eq!(r.ticks_replayed, ticks.len() as u64);
    // `vessel-record show` reads the same file (it once said "no VREC
    // header" here): every tick and pose, and no clean shutdown.
    let shown = session::summarize(&file).unwrap();
    assert_eq!(shown.ticks, ticks.len() as u64);
    assert!(shown.commands >= poses, "{shown:?}");
    assert!(!shown.clean_shutdown);
    assert!(shown.ticks_in_contact > 20, "{shown:?}");
    // The poke reached the wall: tens of ticks in contact (50 measured on
    // a loaded machine, where the loop skips ticks and the tool travels
    // at most half its radius a tick; 20 is past any brush of the wall).
    assert!(r.ticks_in_contact > 20, "the poke reached the wall: {r:?}");
    assert!(r.max_recorded_displacement_m > 1e-5, "{r:?}");
    // Same binary build, same machine: bit-identical.
    assert!(r.identical(), "{:?}", r.first_mismatch);
    assert_eq!(r.max_displacement_diff_m, 0.0);

    // Cut inside the last record, as a crash mid-write would: that tail is
    // reported as torn, with its size, and everything before still replays.
    let bytes = std::fs::read(&file).unwrap();
    let cut = temp("cut.vsession");
    std::fs::write(&cut, &bytes[..bytes.len() - 1000]).unwrap();
    let r = session::replay(&cut, 0.0).unwrap();
    match r.tail {
        SessionTail::Torn { bytes, .. } => assert!(bytes > 0),
        other => panic!("expected a torn tail, got {other:?}"),
    }
    assert!(r.identical());
    assert!(r.ticks_replayed + 1 >= ticks.len() as u64 - 1);
    let _ = std::fs::remove_file(&file);
    let _ = std::fs::remove_file(&cut);
}

#[test]
fn replay_finds_a_recorded_output_that_does_not_follow_from_the_inputs() {
    let file = temp("tamper.vsession");
    let (server, _) = record_a_poke(&file, 0.4);
    let status = server.terminate();
    assert!(status.success());
    let (ticks, tail) = ticks(&file);
    // A clean shutdown ends at a record boundary with the end record.
    assert_eq!(tail, SessionTail::Clean);
    let r = session::replay(&file, 0.0).unwrap();
    assert!(r.clean_shutdown && r.identical(), "{r:?}");

    // Rewrite the file with one displacement off by 1 µm at a tick in the
    // middle of the recording (checksums recomputed, so only the replay can
    // tell). The middle of what was recorded, not a fixed tick: a loaded
    // machine steps fewer ticks in the poke's 0.4 s.
    assert!(ticks.len() > 10, "only {} ticks recorded", ticks.len());
    let target = ticks[ticks.len() / 2].tick;
    let mut reader = SessionReader::open(&file).unwrap();
    let header = reader.header.clone();
    let tampered = temp("tampered.vsession");
    let mut w = SessionWriter::create(&tampered, &header).unwrap();
    for rec in reader.by_ref() {
        let rec = match rec {
            SessionRecord::Tick(mut t) if t.tick == target => {
                t.displacements[7][2] += 1e-6;
                SessionRecord::Tick(t)
            }
            other => other,
        };
        w.append(&rec).unwrap();
    }
    w.sync().unwrap();
    let r = session::replay(&tampered, 0.0).unwrap();
    let m = r.first_mismatch.expect("the change is found");
    assert_eq!(m.tick, target, "{m:?}");
    assert!(m.what.contains("displacements"), "{m:?}");
    // Within a tolerance above the change it passes: the tolerance is real.
    let r = session::replay(&tampered, 2e-6).unwrap();
    assert!(r.identical(), "{:?}", r.first_mismatch);
    let _ = std::fs::remove_file(&file);
    let _ = std::fs::remove_file(&tampered);
}
