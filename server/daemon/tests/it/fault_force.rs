//! No rejected or frozen force at the haptic device (issue 14), end to end:
//! the real `vesseld` on the shipped tool scene, a master over TCP that
//! presses the tool into the wall and then sends a force no wall survives,
//! and two real haptic loops (`vesselsim_clients::haptic_loop`, the code
//! behind `vessel-haptic`) watching over TCP and over shared memory, plus
//! a shared-memory reader that sees every sample the server publishes.
//!
//! Before the fix, `Simulation::step` had written the contact sample before
//! the guard rolled the step back, the stopped server re-sent the last
//! sample every tick with a fresh stamp, and the haptic loops rendered the
//! device maximum for seconds while the hand had already pulled back.

use crate::common;

use common::{unique_instance, Server};
use std::path::Path;
use std::sync::{Arc, Barrier};
use std::time::Duration;
use vesselsim_clients::connection::Connection;
use vesselsim_clients::haptic::DeviceConfig;
use vesselsim_clients::haptic_loop::{self, LoopOptions, Tick};
use vesselsim_proto::messages::*;

const RUN_S: f64 = 2.0;

use common::pose_along_x as pose;

/// Subscribes `conn` to contact samples or to state changes.
fn subscribe(conn: &mut Connection, contact: bool, state: bool) {
    conn.send(&Command::Subscribe(Subscribe {
        displacements: None,
        contact,
        state,
        stats: false,
    }))
    .unwrap();
}

/// `newtons` along +x at the surface node under the tool's path.
fn push_at_wall(conn: &mut Connection, seq: u64, newtons: f64) {
    conn.send(&Command::ServoCf(ServoCf {
        seq,
        force_n: [newtons, 0.0, 0.0],
        target: ForceTarget::NearestTo([0.0036, 0.0, 0.015]),
    }))
    .unwrap();
}

/// The first FAULT state report `conn` (subscribed to state) receives.
fn wait_for_fault(conn: &mut Connection) -> StateReport {
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        assert!(std::time::Instant::now() < deadline, "no FAULT reported");
        if let Some(Output::State(s)) = conn.recv_timeout(Duration::from_millis(100)).unwrap() {
            if s.state == ServerState::Fault {
                return s;
            }
        }
    }
}

/// Reads `conn`'s queued contact samples (shared memory) into `samples`
/// until one satisfies `pick`, for at most 10 s: the event a test waits for
/// (the tool pressing the wall, the server in FAULT), not a guess of how
/// long it takes.
fn wait_for_sample(
    conn: &mut Connection,
    samples: &mut Vec<ContactSample>,
    what: &str,
    pick: impl Fn(&ContactSample) -> bool,
) {
    let deadline = std::time::Instant::now() + Duration::from_secs(10);
    loop {
        let seen = samples.len();
        conn.contact_samples(samples).unwrap();
        if samples[seen..].iter().any(&pick) {
            return;
        }
        assert!(std::time::Instant::now() < deadline, "never seen: {what}");
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A haptic loop observing over `url` for [`RUN_S`]: every rendered tick.
fn haptic_observer(url: String, start: Arc<Barrier>) -> std::thread::JoinHandle<Vec<Tick>> {
    std::thread::spawn(move || {
        let mut conn = Connection::connect(&url, Role::Haptic, "test-haptic").unwrap();
        let device = DeviceConfig {
            max_force_n: 3.0,
            rate_hz: 2000.0,
            stale_after_ms: 50.0,
        };
        let opts = LoopOptions {
            rate_hz: 2000.0,
            duration_s: RUN_S,
            physics_hz: 1000.0,
            instrument: None,
        };
        start.wait();
        let mut ticks = Vec::new();
        let report = haptic_loop::run(&mut conn, &device, &opts, None, |t| ticks.push(*t))
            .expect("the haptic loop runs");
        // It knows it saw the FAULT: vessel-haptic exits with status 5.
        assert!(report.fault_samples > 0, "{url}: {report:?}");
        ticks
    })
}

#[test]
fn a_rejected_step_never_reaches_the_haptic_device_over_either_transport() {
    let instance = unique_instance();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/scenes/tet_tensor_mass_468_tool.toml");
    let server = Server::start_with(&["--instance", &instance, "--scene", scene.to_str().unwrap()]);
    let start = Arc::new(Barrier::new(3));
    let tcp = haptic_observer(format!("tcp://{}", server.addr), start.clone());
    let shm = haptic_observer(format!("shm://{instance}"), start.clone());
    let mut every =
        Connection::connect(&format!("shm://{instance}"), Role::Observer, "all").unwrap();
    subscribe(&mut every, true, false);
    let mut master =
        Connection::connect(&format!("tcp://{}", server.addr), Role::Master, "master").unwrap();
    subscribe(&mut master, false, true);
    start.wait();
    // Into the wall: the 1 mm tip 0.3 mm past the 3 mm lumen wall (the
    // wall pushes back with ~0.03 N).
    master.send(&pose(1, 0.0)).unwrap();
    master.send(&pose(2, 0.0023)).unwrap();
    let t0 = std::time::Instant::now();
    let mut samples = Vec::new();
    wait_for_sample(
        &mut every,
        &mut samples,
        "the tool pressing the wall",
        |s| s.in_contact && s.force_n[0] < -0.01,
    );
    // A force no wall survives at the node under the tool (within
    // max_force_n = 100 N, on a node of a milligram): the step that takes
    // it is refused (a node far past the speed bound), and so is every
    // retry of the recovery, until the server stops in FAULT.
    push_at_wall(&mut master, 3, 99.0);
    wait_for_sample(&mut every, &mut samples, "a FAULT sample", |s| {
        s.state == ServerState::Fault
    });
    // The hand pulls back to the axis, as in the report: a frozen force
    // would follow it.
    master.send(&pose(4, 0.0)).unwrap();
    while t0.elapsed() < Duration::from_secs_f64(RUN_S) {
        every.contact_samples(&mut samples).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    let ticks = [("tcp", tcp.join().unwrap()), ("shm", shm.join().unwrap())];
    // The master was told: FAULT, with what was caught and what was done.
    let mut reasons = Vec::new();
    while let Ok(Some(o)) = master.recv_timeout(Duration::from_millis(10)) {
        if let Output::State(s) = o {
            if s.state == ServerState::Fault {
                reasons.push(s.reason);
            }
        }
    }
    assert!(
        reasons
            .iter()
            .any(|r| r.contains("m/s") && r.contains("rolled back")),
        "{reasons:?}"
    );
    drop((master, every));
    assert!(server.terminate().success());

    // What the server published, every sample: in contact before the
    // fault, then FAULT with zero force and nothing but zero after it.
    let fault_at = samples
        .iter()
        .find(|s| s.state == ServerState::Fault)
        .map(|s| s.tick)
        .expect("the server reported FAULT in its contact samples");
    assert!(
        samples
            .iter()
            .any(|s| s.tick < fault_at && s.in_contact && s.force_n[0] < -0.01),
        "the tool was pressing the wall before the fault"
    );
    for s in samples.iter().filter(|s| s.tick >= fault_at) {
        assert_eq!(s.state, ServerState::Fault, "{s:?}");
        assert!(
            !s.in_contact && s.force_n == [0.0; 3] && s.stiffness_n_per_m == [0.0; 9],
            "{s:?}"
        );
    }
    // Nothing the rejected steps computed left the server: no sample is
    // beyond the forces a wall pressed 0.3 mm can give (0.03 N measured).
    let largest = samples
        .iter()
        .map(|s| s.force_n.iter().map(|c| c * c).sum::<f64>().sqrt())
        .fold(0.0, f64::max);
    assert!(largest < 2.0, "a sample of {largest} N left the server");

    for (transport, ticks) in &ticks {
        // The device felt the wall before the fault …
        assert!(
            ticks
                .iter()
                .any(|k| k.sample_tick < fault_at && k.force[0] < -0.01),
            "{transport}: no force before the fault"
        );
        // … and from the first tick rendered from a FAULT sample on (the
        // haptic period after it arrived), exactly zero.
        let after: Vec<&Tick> = ticks.iter().filter(|k| k.sample_tick >= fault_at).collect();
        assert!(
            after.len() > 100,
            "{transport}: {} ticks after the fault",
            after.len()
        );
        assert!(
            after.iter().all(|k| k.force == [0.0; 3]),
            "{transport}: {:?}",
            after.iter().find(|k| k.force != [0.0; 3])
        );
        // Never the device maximum: the rejected force never appeared.
        assert!(
            ticks.iter().all(|k| !k.clamped),
            "{transport}: a force was cut to the device maximum"
        );
    }
}

/// servo_cf of 1e300 N is finite: it used to pass the command check, and
/// CG "converged" on the overflowing step in zero iterations, freezing the
/// wall while the server said Enabled (the guard now refuses such a step
/// too). It is now refused before it reaches the simulation, naming the
/// value and the bound, and the wall keeps stepping.
#[test]
fn a_force_past_max_force_n_is_refused_and_the_wall_keeps_stepping() {
    let server = Server::start_with(&["--no-shm"]);
    let mut master =
        Connection::connect(&format!("tcp://{}", server.addr), Role::Master, "master").unwrap();
    subscribe(&mut master, false, true);
    push_at_wall(&mut master, 1, 1e300);
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    let refusal = loop {
        assert!(std::time::Instant::now() < deadline, "no refusal");
        match master.recv_timeout(Duration::from_millis(100)).unwrap() {
            Some(Output::Error(e)) => break e,
            Some(Output::State(s)) => assert_ne!(s.state, ServerState::Fault, "{s:?}"),
            _ => {}
        }
    };
    assert_eq!(refusal.code, ErrorCode::InvalidCommand, "{refusal:?}");
    assert_eq!(refusal.seq, Some(1));
    assert!(
        refusal.message.contains("1e300 N") && refusal.message.contains("max_force_n = 100 N"),
        "{refusal:?}"
    );
    // Still stepping: a ping answers and no FAULT comes.
    let t0 = std::time::Instant::now();
    while t0.elapsed() < Duration::from_millis(300) {
        if let Some(Output::State(s)) = master.recv_timeout(Duration::from_millis(50)).unwrap() {
            assert_ne!(s.state, ServerState::Fault, "{s:?}");
        }
    }
    drop(master);
    assert!(server.terminate().success());
}

/// The server's log says what happened: every FAULT at WARN with its
/// reason. Before, a diverged served scene logged only `overruns=108` at
/// shutdown.
#[test]
fn a_fault_is_logged_at_warn_with_its_reason() {
    let log = std::env::temp_dir().join(format!("vesselsim-fault-log-{}", std::process::id()));
    let server = Server::start_logged(&["--no-shm"], &log);
    let mut master =
        Connection::connect(&format!("tcp://{}", server.addr), Role::Master, "m").unwrap();
    subscribe(&mut master, false, true);
    push_at_wall(&mut master, 1, 99.0);
    wait_for_fault(&mut master);
    drop(master);
    assert!(server.terminate().success());
    let text = std::fs::read_to_string(&log).unwrap();
    let warned: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("WARN") && l.contains("FAULT:"))
        .collect();
    assert!(!warned.is_empty(), "{text}");
    assert!(
        warned
            .iter()
            .any(|l| l.contains("m/s") && l.contains("rolled back")),
        "{warned:?}"
    );
    std::fs::remove_file(&log).ok();
}

/// Before, a client over shared memory subscribed to the server's state
/// never heard of a FAULT (state reports were TCP only), so
/// `vessel-console --server shm://…` exited 0 through one. Now a master
/// over shared memory hears the state reports, with the reason, over its
/// lease; an observer without one gets the state from the contact
/// samples. Both are told once the master's force throws the step out.
#[test]
fn a_fault_reaches_state_subscribers_over_shared_memory() {
    let instance = unique_instance();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/scenes/tet_tensor_mass_468_tool.toml");
    let server = Server::start_with(&["--instance", &instance, "--scene", scene.to_str().unwrap()]);
    let mut observer =
        Connection::connect(&format!("shm://{instance}"), Role::Observer, "observer").unwrap();
    subscribe(&mut observer, false, true);
    let mut master = Connection::connect(
        &format!("shm://{instance}@{}", server.addr),
        Role::Master,
        "master",
    )
    .unwrap();
    subscribe(&mut master, false, true);
    // The observer hears the state the server runs in first: Enabled.
    match observer.recv_timeout(Duration::from_secs(5)).unwrap() {
        Some(Output::State(s)) => assert_eq!(s.state, ServerState::Enabled, "{s:?}"),
        other => panic!("expected the running state, got {other:?}"),
    }
    let mut haptic =
        Connection::connect(&format!("shm://{instance}"), Role::Haptic, "haptic").unwrap();
    master.send(&pose(1, 0.0)).unwrap();
    master.send(&pose(2, 0.0023)).unwrap();
    let mut samples = Vec::new();
    wait_for_sample(
        &mut haptic,
        &mut samples,
        "the tool pressing the wall",
        |s| s.in_contact && s.force_n[0] < -0.01,
    );
    // Over shared memory a force is placed at a surface point.
    master
        .send(&Command::ServoCf(ServoCf {
            seq: 3,
            force_n: [99.0, 0.0, 0.0],
            target: ForceTarget::SurfacePoint([0.0036, 0.0, 0.015]),
        }))
        .unwrap();
    let told = wait_for_fault(&mut master);
    assert!(
        told.reason.contains("m/s") && told.reason.contains("rolled back"),
        "{told:?}"
    );
    let seen = wait_for_fault(&mut observer);
    assert!(seen.reason.contains("FAULT"), "{seen:?}");
    drop((master, observer));
    assert!(server.terminate().success());
}
