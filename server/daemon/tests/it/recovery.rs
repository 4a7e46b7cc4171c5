//! Divergence in the running server: a scene that blows up (explicit Euler
//! at ten times its stable step) is caught in the step it happens, rolled
//! back, reported as FAULT with the reason, and recovered by halving the
//! step — the process keeps running and the clients stay connected.
//!
//! The scene diverges on its own within a few ticks of starting, before a
//! client on a loaded machine may have subscribed; the test therefore
//! pauses and resets it once the observer listens, and follows the
//! divergence from rest again (stepping is deterministic, so it recurs).

use crate::common;

use common::{Client, Server};
use vesselsim_proto::messages::*;

#[test]
fn a_diverging_step_is_rolled_back_reported_and_recovered_from() {
    let dir = std::env::temp_dir().join(format!("vesselsim-recovery-{}", std::process::id()));
    let scene = common::unstable_scene(&dir);
    let server = Server::start_with(&["--no-shm", "--scene", scene.to_str().unwrap()]);
    let (mut observer, _) = Client::hello(&server.addr, Role::Observer);
    observer.send(&Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation: 10,
            nodes: NodeSet::All,
        }),
        contact: false,
        state: true,
        stats: false,
    }));
    // A frame means the subscription is live; from then on the observer
    // sees every state change.
    observer.until(20_000, |o| {
        matches!(o, Output::Displacements(_)).then_some(())
    });
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::Pause);
    master.send(&Command::Reset);
    // Paused at rest, whether it was stepping, recovering or stopped: what
    // the observer sees after this it sees from rest.
    let paused = observer.until(20_000, |o| match o {
        Output::State(s) if s.state == ServerState::Paused => Some(s),
        _ => None,
    });
    master.send(&Command::Resume);
    // FAULT with the reason, in the tick it happened.
    let fault = observer.until(20_000, |o| match o {
        Output::State(s) if s.state == ServerState::Fault => Some(s),
        _ => None,
    });
    assert!(fault.tick > paused.tick, "{fault:?} after {paused:?}");
    assert!(fault.reason.contains("rolled back"), "{fault:?}");
    assert!(fault.reason.contains("sub-steps"), "{fault:?}");
    // Then stepping again (Enabled), the state finite, the client still
    // connected and frames still coming.
    let back = observer.until(20_000, |o| match o {
        Output::State(s) if s.state == ServerState::Enabled && s.tick > fault.tick => Some(s),
        _ => None,
    });
    let frame = observer.until(20_000, |o| match o {
        Output::Displacements(f) if f.tick > back.tick => Some(f),
        _ => None,
    });
    assert!(frame
        .displacements_m
        .iter()
        .all(|u| u.iter().all(|c| c.is_finite() && c.abs() < 0.01)));
    let status = server.terminate();
    assert!(status.success(), "{status:?}");
    std::fs::remove_dir_all(&dir).ok();
}
