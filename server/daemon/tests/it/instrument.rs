//! A guidewire in the running server over real loopback TCP: the master
//! pushes and turns it with `servo_jp` and `servo_jv`, the haptic stream
//! carries its joints and the drive's force and torque (`measured_js`,
//! `measured_jf`) at every tick, and a joint command beyond the scene's
//! bounds, to an instrument the scene lacks, or from a client that is not
//! the master is refused with its reason.

use crate::common;

use common::{Client, Server};
use vesselsim_proto::messages::*;

fn scene() -> String {
    concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../config/scenes/carotid_guidewire.toml"
    )
    .to_string()
}

fn joint(seq: u64, instrument: u32, insertion: f64, rotation: f64) -> ServoJoint {
    ServoJoint {
        seq,
        client_time_s: 0.0,
        instrument,
        insertion,
        rotation,
    }
}

fn refusal(master: &mut Client, seq: u64) -> ErrorReport {
    master.until(5000, |o| match o {
        Output::Error(e) if e.seq == Some(seq) => Some(e),
        _ => None,
    })
}

#[test]
fn the_master_pushes_and_turns_the_wire_and_the_haptic_stream_carries_its_joints_and_effort() {
    let scene = scene();
    let server = Server::start_with(&["--no-shm", "--scene", &scene]);
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::GetScene);
    let desc = master.until(100, |o| match o {
        Output::Scene(d) => Some(d),
        _ => None,
    });
    assert_eq!(desc.instruments.len(), 1);
    let wire = &desc.instruments[0];
    assert_eq!(
        (wire.name.as_str(), wire.kind.as_str()),
        ("wire", "guidewire")
    );
    assert!((wire.outer_diameter_m - 0.889e-3).abs() < 1e-12);
    let (mut haptic, _) = Client::hello(&server.addr, Role::Haptic);
    haptic.send(&common::contact_only());
    // 5 mm to 30 mm at the scene's 0.2 m/s is 125 ticks; a quarter turn
    // at 2π rad/s another 250.
    master.send(&Command::ServoJp(joint(1, 0, 0.03, 1.0)));
    let mut last_tick = None;
    let mut consecutive = 0;
    let reached = haptic.until(20_000, |o| match o {
        Output::MeasuredJs(j) => {
            // One sample a tick, in order.
            if let Some(t) = last_tick {
                assert!(j.tick > t, "tick {} after {t}", j.tick);
                if j.tick == t + 1 {
                    consecutive += 1;
                }
            }
            last_tick = Some(j.tick);
            let r = j.instruments[0];
            assert!(r.effort.iter().all(|e| e.is_finite()), "{r:?}");
            assert!(r.position[0] <= 0.03 + 1e-12);
            (r.position == [0.03, 1.0]).then_some(j)
        }
        _ => None,
    });
    assert!(consecutive > 100, "{consecutive} consecutive ticks");
    assert_eq!(reached.state, ServerState::Enabled);
    let r = reached.instruments[0];
    // In 25 mm from 5 mm: the tip about 30 mm from the entry, pointing in.
    assert!(r.tip_m.iter().all(|c| c.is_finite()));
    let dir = (r.tip_direction.iter().map(|c| c * c).sum::<f64>()).sqrt();
    assert!((dir - 1.0).abs() < 1e-9);
    // Rates: pull back at 10 mm/s.
    master.send(&Command::ServoJv(joint(2, 0, -0.01, 0.0)));
    let pulled = haptic.until(5000, |o| match o {
        Output::MeasuredJs(j) if j.instruments[0].position[0] < 0.029 => Some(j),
        _ => None,
    });
    assert!((pulled.instruments[0].velocity[0] + 0.01).abs() < 1e-6);
    // Refused, each with its reason: beyond the travel, beyond the turn
    // rate, an instrument the scene lacks, a non-finite joint.
    for (seq, cmd, expected) in [
        (
            10,
            Command::ServoJp(joint(10, 0, 2.0, 0.0)),
            "the joint's travel",
        ),
        (
            11,
            Command::ServoJv(joint(11, 0, 0.0, 100.0)),
            "rotation rate 100 rad/s",
        ),
        (
            12,
            Command::ServoJp(joint(12, 3, 0.01, 0.0)),
            "the scene has 1 instrument",
        ),
        (
            13,
            Command::ServoJp(joint(13, 0, f64::NAN, 0.0)),
            "non-finite",
        ),
    ] {
        master.send(&cmd);
        let e = refusal(&mut master, seq);
        assert_eq!(e.code, ErrorCode::InvalidCommand);
        assert!(e.message.contains(expected), "{}", e.message);
    }
    // Only the master drives.
    haptic.send(&Command::ServoJp(joint(20, 0, 0.02, 0.0)));
    let e = refusal(&mut haptic, 20);
    assert_eq!(e.code, ErrorCode::NotAllowed);
}
