//! Issue 34, item 1, end to end: a served reduced scene checks itself
//! against its fine model on a helper thread, and every transport carries
//! the same check: the step statistics over TCP and the
//! `error_estimate` service on shared memory (Python, Zenoh and the
//! browser page read these two: their own tests). A full model says it
//! has none.

use crate::common;

use common::{pose_along_x, unique_instance, Client, Server};
use iceoryx2::prelude::*;
use std::time::{Duration, Instant};
use vesselsim_proto::messages::{
    Command, ErrorEstimateReading, EstimateState, Output, Role, StepStats, Subscribe,
};
use vesselsim_proto::shm::{ServiceNames, ShmErrorEstimate};

const REDUCED: &str = "../../config/scenes/tet_reduced_p2_468_tool.toml";

fn stats_only() -> Command {
    Command::Subscribe(Subscribe {
        displacements: None,
        contact: false,
        state: false,
        stats: true,
    })
}

/// The next step statistics (each second).
fn next_stats(c: &mut Client) -> StepStats {
    c.until(20, |o| match o {
        Output::Stats(s) => Some(s),
        _ => None,
    })
}

type EstimateSubscriber =
    iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmErrorEstimate, ()>;

/// A subscriber to the instance's `error_estimate` service, which the
/// server makes for every scene.
fn estimate_subscriber(node: &Node<ipc::Service>, instance: &str) -> EstimateSubscriber {
    node.service_builder(
        &ServiceNames::new(instance)
            .error_estimate
            .as_str()
            .try_into()
            .unwrap(),
    )
    .publish_subscribe::<ShmErrorEstimate>()
    .open()
    .expect("the server made the error-estimate service")
    .subscriber_builder()
    .create()
    .unwrap()
}

/// The newest error estimate on the shared-memory service.
fn newest(
    sub: &iceoryx2::port::subscriber::Subscriber<ipc::Service, ShmErrorEstimate, ()>,
) -> Option<ErrorEstimateReading> {
    let mut last = None;
    while let Some(s) = sub.receive().unwrap() {
        last = Some(ErrorEstimateReading::from(s.payload()));
    }
    last
}

/// The tool pressed 0.5 mm into the lumen wall and held: the checks
/// become ready with a felt-force error (the shipped scene's is 3–5 % by
/// the engine's own test), the same on TCP and shared memory.
#[test]
fn a_reduced_scene_streams_its_error_estimate_on_tcp_and_shared_memory() {
    let instance = unique_instance();
    let server = Server::start_with(&["--scene", REDUCED, "--instance", &instance]);
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let shm = estimate_subscriber(&node, &instance);
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::Subscribe(Subscribe {
        displacements: None,
        contact: true,
        state: false,
        stats: true,
    }));
    // The fine model is built on the helper thread after the server is up
    // (seconds), then its first touch of the wall keeps compliance columns
    // (seconds more). The master holds the tool there, saying so every
    // 50 contact samples (a silent master loses it).
    let t0 = Instant::now();
    let (mut samples, mut seq) = (0u64, 0u64);
    let ready = loop {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no ready estimate in contact"
        );
        match master.recv().expect("the server stays up") {
            Output::MeasuredCf(_) => {
                samples += 1;
                if samples % 50 == 1 {
                    seq += 1;
                    master.send(&pose_along_x(seq, 0.0025));
                }
            }
            Output::Stats(s)
                if s.error_estimate.state == EstimateState::Ready
                    && s.error_estimate.force_n.is_some() =>
            {
                break s.error_estimate;
            }
            _ => {}
        }
    };
    let (force, relative, fine) = (
        ready.force_n.unwrap(),
        ready.force_relative.unwrap(),
        ready.fine_force_n.unwrap(),
    );
    // 0.5 mm into a wall that gives ~0.07 N/mm: tens of mN felt.
    assert!(fine > 5e-3 && fine < 0.1, "{ready:?}");
    assert!(relative > 0.0 && relative < 0.2, "{ready:?}");
    assert!((force.abs() / fine - relative).abs() < 0.05, "{ready:?}");
    assert!(ready.displacement_m > 0.0 && ready.displacement_relative <= 1.0);
    assert!(ready.took_s > 0.0 && ready.tick > 0);
    // Shared memory has had every check: its newest is this one or later.
    let t0 = Instant::now();
    let on_shm = loop {
        if let Some(e) = newest(&shm).filter(|e| e.tick >= ready.tick) {
            break e;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "no estimate on shared memory"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(on_shm.state, EstimateState::Ready);
    let shm_force = on_shm.force_n.expect("held in the wall");
    // Held still, later checks find the same error.
    assert!(
        (shm_force - force).abs() < 0.05 * force.abs(),
        "{on_shm:?} against {ready:?}"
    );
    drop(master);
    assert!(server.terminate().success());
}

/// The embedded default scene (tensor-mass on its own mesh) approximates
/// nothing finer: both transports say so, with no figures.
#[test]
fn a_full_model_says_it_has_no_error_estimate() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let shm = estimate_subscriber(&node, &instance);
    let (mut c, _) = Client::hello(&server.addr, Role::Observer);
    c.send(&stats_only());
    let stats = next_stats(&mut c);
    assert_eq!(stats.error_estimate, ErrorEstimateReading::default());
    assert_eq!(stats.error_estimate.state, EstimateState::None);
    // Told once at start (a history of one).
    let told = newest(&shm).expect("the state at start");
    assert_eq!(told.state, EstimateState::None);
    assert!(told.force_n.is_none());
    drop(c);
    assert!(server.terminate().success());
}
