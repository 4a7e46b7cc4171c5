//! The haptic device loop (vesselsim-clients) against the real server over
//! real shared memory: the device pushes into the wall and the loop
//! renders the wall's force, cut to the device maximum, between physics
//! samples; withdrawn, it renders exactly zero; and when the server dies
//! the force drops to zero within the stale limit instead of freezing on
//! the hand.

use crate::common;

use common::{unique_instance, Server};
use vesselsim_clients::connection::Connection;
use vesselsim_clients::haptic::DeviceConfig;
use vesselsim_clients::haptic_loop::{self, LoopOptions};
use vesselsim_proto::messages::Role;

fn config(max_force_n: f64) -> DeviceConfig {
    DeviceConfig {
        max_force_n,
        rate_hz: 4000.0,
        stale_after_ms: 50.0,
    }
}

fn opts(duration_s: f64) -> LoopOptions {
    LoopOptions {
        rate_hz: 4000.0,
        duration_s,
        physics_hz: 1000.0,
        instrument: None,
    }
}

/// In to 0.3 mm past the lumen wall over 0.3 s, held, out after 0.8 s.
fn device(t: f64) -> ([f64; 3], [f64; 4]) {
    let x = if t < 0.3 {
        0.0023 * t / 0.3
    } else if t < 0.8 {
        0.0023
    } else {
        (0.0023 * (1.0 - (t - 0.8) / 0.1)).max(0.0)
    };
    ([x, 0.0, 0.015], [1.0, 0.0, 0.0, 0.0])
}

#[test]
fn the_device_loop_renders_the_wall_clamped_and_releases_it() {
    // Over both transports, the same loop and the same expectations.
    for transport in ["shm", "tcp"] {
        let instance = unique_instance();
        let server = Server::start_with(&["--instance", &instance]);
        let url = match transport {
            "shm" => format!("shm://{instance}@{}", server.addr),
            _ => format!("tcp://{}", server.addr),
        };
        let mut conn = Connection::connect(&url, Role::Master, "test-haptic").unwrap();
        let mut ticks = Vec::new();
        let mut dev = device;
        // A 10 mN device: the wall pushes back harder, so the force is cut.
        let report = haptic_loop::run(&mut conn, &config(0.01), &opts(1.1), Some(&mut dev), |t| {
            ticks.push(*t)
        })
        .expect("the loop runs against the server");
        assert!(report.samples > 10, "{transport}: {report:?}");
        assert!(report.in_contact_fraction > 0.1, "{transport}: {report:?}");
        assert!(report.ticks_clamped > 0, "{transport}: {report:?}");
        // Clamped: never beyond the device maximum (round-off only).
        assert!(report.max_force_n <= 0.01 * (1.0 + 1e-12), "{report:?}");
        // Latency and staleness are measured (same host: under a second).
        assert!(
            report.latency_us.p50 > 0.0 && report.latency_us.max < 1e6,
            "{report:?}"
        );
        assert!(
            report.staleness_us.p50 >= report.latency_us.p50 * 0.5,
            "{report:?}"
        );
        // Held in the wall: pushed back along −x, at every tick whose
        // sample was fresh (a sample older than the device's 50 ms is
        // rendered as zero by design, as the dead-server test checks; on a
        // loaded machine the server can fall that far behind).
        let held: Vec<_> = ticks
            .iter()
            .filter(|k| (0.6..0.75).contains(&k.t) && k.staleness_us < 50e3)
            .collect();
        assert!(!held.is_empty());
        assert!(
            held.iter().all(|k| k.force[0] < 0.0),
            "{transport}: {:?}",
            held.iter().find(|k| k.force[0] >= 0.0)
        );
        // Withdrawn to the axis (from 0.9 s; a few physics steps of
        // margin): exactly zero.
        let after: Vec<_> = ticks.iter().filter(|k| k.t > 0.95).collect();
        assert!(!after.is_empty());
        assert!(
            after.iter().all(|k| k.force == [0.0; 3]),
            "{transport}: {:?}",
            after.last()
        );
        drop(conn);
        let status = server.terminate();
        assert!(status.success());
    }
}

#[test]
fn a_dead_server_drops_the_force_instead_of_freezing_it() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let pid = server.child.id();
    let mut conn = Connection::connect(
        &format!("shm://{instance}@{}", server.addr),
        Role::Master,
        "test",
    )
    .unwrap();
    // Held in the wall for the whole second; the server is killed when the
    // loop's own clock reads 0.6 s (from the loop, straight with kill(2):
    // no process to spawn inside a haptic tick).
    let mut held = |t: f64| device(t.min(0.5));
    let mut ticks = Vec::new();
    let mut killed = false;
    let run = haptic_loop::run(&mut conn, &config(3.0), &opts(1.0), Some(&mut held), |t| {
        if t.t >= 0.6 && !killed {
            // SAFETY: SIGKILL to our own child, whose pid we hold.
            assert_eq!(unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) }, 0);
            killed = true;
        }
        ticks.push(*t)
    });
    assert!(killed, "the loop never reached 0.6 s");
    drop(server);
    run.expect("the loop keeps running without the server");
    let before: Vec<_> = ticks
        .iter()
        .filter(|k| (0.4..0.55).contains(&k.t))
        .collect();
    assert!(
        before.iter().any(|k| k.force[0] < 0.0),
        "no force before the kill"
    );
    // Killed at 0.6 s; stale after 50 ms; from 0.75 s on, zero.
    let late: Vec<_> = ticks.iter().filter(|k| k.t > 0.75).collect();
    assert!(!late.is_empty());
    assert!(
        late.iter().all(|k| k.force == [0.0; 3]),
        "{:?}",
        late.first()
    );
}
