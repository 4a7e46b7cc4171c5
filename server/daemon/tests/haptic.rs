//! The haptic device loop (vesselsim-clients) against the real server over
//! real shared memory: the device pushes into the wall and the loop
//! renders the wall's force, cut to the device maximum, between physics
//! samples; withdrawn, it renders exactly zero; and when the server dies
//! the force drops to zero within the stale limit instead of freezing on
//! the hand.

mod common;

use common::{unique_instance, Server};
use std::sync::{Arc, Mutex};
use vesselsim_clients::haptic::{DeviceConfig, HapticConfig};
use vesselsim_clients::haptic_loop;

fn config(max_force_n: f64) -> HapticConfig {
    HapticConfig {
        device: DeviceConfig {
            max_force_n,
            rate_hz: 4000.0,
            stale_after_ms: 50.0,
        },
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
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let forces = Arc::new(Mutex::new(Vec::new()));
    let log = forces.clone();
    // A 10 mN device: the wall pushes back harder, so the force is cut.
    let report = haptic_loop::run(
        &instance,
        &config(0.01),
        1000.0,
        1.1,
        device,
        move |t, f| {
            log.lock().unwrap().push((t, f));
        },
    )
    .expect("the loop runs against the server");
    assert!(report.samples > 10, "{report:?}");
    assert!(report.ticks_in_contact > 0, "{report:?}");
    assert!(report.ticks_clamped > 0, "{report:?}");
    // Clamped: never beyond the device maximum (round-off only).
    assert!(report.max_force_n <= 0.01 * (1.0 + 1e-12), "{report:?}");
    let forces = forces.lock().unwrap();
    // Held in the wall: pushed back along −x.
    let held: Vec<_> = forces
        .iter()
        .filter(|(t, _)| (0.6..0.75).contains(t))
        .collect();
    assert!(!held.is_empty());
    assert!(held.iter().all(|(_, f)| f[0] < 0.0), "{:?}", held.first());
    // Withdrawn to the axis (from 0.9 s; a few physics steps of margin):
    // exactly zero.
    let after: Vec<_> = forces.iter().filter(|(t, _)| *t > 0.95).collect();
    assert!(!after.is_empty());
    assert!(
        after.iter().all(|(_, f)| *f == [0.0; 3]),
        "{:?}",
        after.last()
    );
    let status = server.terminate();
    assert!(status.success());
}

#[test]
fn a_dead_server_drops_the_force_instead_of_freezing_it() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let pid = server.child.id();
    let forces = Arc::new(Mutex::new(Vec::new()));
    let log = forces.clone();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_millis(600));
        common::unsafe_kill(pid, 9);
        std::time::Instant::now()
    });
    // Held in the wall for the whole second.
    let held = |t: f64| device(t.min(0.5));
    let run = haptic_loop::run(&instance, &config(3.0), 1000.0, 1.0, held, move |t, f| {
        log.lock().unwrap().push((t, f));
    });
    killer.join().unwrap();
    drop(server);
    run.expect("the loop keeps running without the server");
    let forces = forces.lock().unwrap();
    let before: Vec<_> = forces
        .iter()
        .filter(|(t, _)| (0.4..0.55).contains(t))
        .collect();
    assert!(
        before.iter().any(|(_, f)| f[0] < 0.0),
        "no force before the kill"
    );
    // Killed at 0.6 s; stale after 50 ms; from 0.75 s on, zero.
    let late: Vec<_> = forces.iter().filter(|(t, _)| *t > 0.75).collect();
    assert!(!late.is_empty());
    assert!(
        late.iter().all(|(_, f)| *f == [0.0; 3]),
        "{:?}",
        late.first()
    );
}
