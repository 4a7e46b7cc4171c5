//! `vesseld serve` over real loopback TCP: a client connects, subscribes,
//! sends forces and sees ticks increase and displacements respond; clients
//! with a wrong version, an oversize frame, NaN in a pose or a command
//! their role may not send get a clear error (or are dropped) while the
//! server keeps serving everyone else; SIGTERM shuts down cleanly (exit 0,
//! clients told Bye).

use crate::common;

use common::{Client, Server};
use std::io::Write;
use vesselsim_proto::messages::*;
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

fn subscribe_all(c: &mut Client, decimation: u32) {
    c.send(&Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation,
            nodes: NodeSet::All,
        }),
        contact: false,
        state: true,
        stats: false,
    }));
}

#[test]
fn a_master_pushes_the_wall_and_a_renderer_sees_it_move() {
    let server = Server::start();
    let (mut renderer, welcome) = Client::hello(&server.addr, Role::Renderer);
    assert_eq!(welcome.version, PROTOCOL_VERSION);
    assert_eq!(welcome.nodes, 468);
    subscribe_all(&mut renderer, 10);
    let first = renderer.until(50, |o| match o {
        Output::Displacements(f) => Some(f),
        _ => None,
    });
    assert_eq!(first.displacements_m.len(), 468);
    assert_eq!(first.tick % 10, 0, "decimation 10");

    // The scene, for renderers.
    renderer.send(&Command::GetScene);
    let scene = renderer.until(200, |o| match o {
        Output::Scene(s) => Some(s),
        _ => None,
    });
    assert_eq!(scene.rest_positions_m.len(), 468);
    assert!(!scene.surface_triangles.is_empty());

    // A renderer may not push.
    renderer.send(&Command::ServoCf(ServoCf {
        seq: 1,
        force_n: [1.0, 0.0, 0.0],
        target: ForceTarget::Node(216),
    }));
    let refused = renderer.until(200, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert_eq!(refused.code, ErrorCode::NotAllowed);

    // A master pushes mid-wall node outward with 50 mN.
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    let node = scene
        .rest_positions_m
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let d = |p: &[f64; 3]| (p[0] - 0.0036).powi(2) + p[1].powi(2) + (p[2] - 0.015).powi(2);
            d(a.1).total_cmp(&d(b.1))
        })
        .unwrap()
        .0 as u32;
    let before = renderer.until(200, |o| match o {
        Output::Displacements(f) => Some(f.displacements_m[node as usize][0]),
        _ => None,
    });
    master.send(&Command::ServoCf(ServoCf {
        seq: 2,
        force_n: [0.05, 0.0, 0.0],
        target: ForceTarget::Node(node),
    }));
    // Within 300 ms of simulated time the node has moved outward by more
    // than the 2 kPa baseline could explain (≥ 5 µm beyond it).
    let mut last_tick = first.tick;
    let moved = renderer.until(2000, |o| match o {
        Output::Displacements(f) => {
            assert!(f.tick > last_tick, "ticks increase");
            last_tick = f.tick;
            let dx = f.displacements_m[node as usize][0];
            (dx > before + 5e-6).then_some(dx)
        }
        _ => None,
    });
    assert!(moved > before);

    // Clearing the force lets it come back.
    master.send(&Command::ClearForces);
    renderer.until(3000, |o| match o {
        Output::Displacements(f) => {
            (f.displacements_m[node as usize][0] < before + 1e-6).then_some(())
        }
        _ => None,
    });

    // SIGTERM: clients get Bye, the server exits 0.
    let status = server.terminate();
    assert!(status.success(), "{status:?}");
    let mut saw_bye = false;
    while let Some(o) = renderer.recv() {
        if o == Output::Bye {
            saw_bye = true;
        }
    }
    assert!(saw_bye, "renderer told Bye");
}

#[test]
fn bad_clients_get_errors_and_everyone_else_keeps_being_served() {
    let server = Server::start();
    let (mut good, _) = Client::hello(&server.addr, Role::Renderer);
    subscribe_all(&mut good, 5);

    // Wrong version: refused with the versions named.
    let mut old = Client::connect(&server.addr);
    old.send(&Hello {
        magic: MAGIC,
        version: PROTOCOL_VERSION + 41,
        role: Role::Master,
        token: None,
        client_name: "old".into(),
    });
    match old.recv() {
        Some(Output::Refused(e)) => {
            assert_eq!(e.code, ErrorCode::BadVersion);
            assert!(
                e.message.contains(&(PROTOCOL_VERSION + 41).to_string()),
                "{}",
                e.message
            );
        }
        other => panic!("expected Refused, got {other:?}"),
    }
    assert!(old.recv().is_none(), "refused connection closes");

    // Garbage instead of a Hello.
    let mut junk = Client::connect(&server.addr);
    junk.stream
        .write_all(&[3, 0, 0, 0, 0xde, 0xad, 0xbe])
        .unwrap();
    assert!(matches!(junk.recv(), Some(Output::Refused(_))));

    // NaN in a pose and a non-unit quaternion: errors naming the problem.
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::ServoCp(ServoCp {
        seq: 9,
        client_time_s: 0.0,
        position_m: [f64::NAN, 0.0, 0.0],
        orientation: [1.0, 0.0, 0.0, 0.0],
    }));
    let e = master.until(100, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert_eq!((e.code, e.seq), (ErrorCode::InvalidCommand, Some(9)));
    assert!(e.message.contains("non-finite"));
    master.send(&Command::ServoCp(ServoCp {
        seq: 10,
        client_time_s: 0.0,
        position_m: [0.0; 3],
        orientation: [2.0, 0.0, 0.0, 0.0],
    }));
    let e = master.until(100, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert!(e.message.contains("unit quaternion"), "{}", e.message);
    // An out-of-range node.
    master.send(&Command::ServoCf(ServoCf {
        seq: 11,
        force_n: [0.0; 3],
        target: ForceTarget::Node(1_000_000),
    }));
    let e = master.until(100, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert!(e.message.contains("out of range"), "{}", e.message);
    // A frame announcing 1 GiB: error, then dropped.
    master
        .stream
        .write_all(&(1u32 << 30).to_le_bytes())
        .unwrap();
    let e = master.until(100, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert_eq!(e.code, ErrorCode::FrameTooLarge);
    // A client that vanishes mid-frame.
    let (mut vanishing, _) = Client::hello(&server.addr, Role::Observer);
    vanishing
        .stream
        .write_all(&[200, 0, 0, 0, 1, 2, 3])
        .unwrap();
    drop(vanishing);

    // Through all of it the good client kept getting frames.
    let mut ticks = Vec::new();
    good.until(5000, |o| match o {
        Output::Displacements(f) => {
            ticks.push(f.tick);
            (ticks.len() >= 20).then_some(())
        }
        _ => None,
    });
    assert!(ticks.windows(2).all(|w| w[1] > w[0]));
    let status = server.terminate();
    assert!(status.success());
}

#[test]
fn pause_resume_reset_state_and_statistics() {
    let server = Server::start();
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::Ping { seq: 77 });
    master.until(100, |o| (o == Output::Pong { seq: 77 }).then_some(()));
    master.send(&Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation: 1,
            nodes: NodeSet::List(vec![0, 5]),
        }),
        contact: true,
        state: true,
        stats: true,
    }));
    // State first arrives as Enabled; contact samples flow (no tool: none).
    master.until(2000, |o| match o {
        Output::State(s) => (s.state == ServerState::Enabled).then_some(()),
        _ => None,
    });
    let sample = master.until(2000, |o| match o {
        Output::MeasuredCf(c) => Some(c),
        _ => None,
    });
    assert!(!sample.in_contact);
    let frame = master.until(2000, |o| match o {
        Output::Displacements(f) => Some(f),
        _ => None,
    });
    assert_eq!(frame.nodes, vec![0, 5]);
    assert_eq!(frame.displacements_m.len(), 2);
    assert!(frame.step_end_unix_ns > 0);
    // Pause: the state says so and simulated time stands still.
    master.send(&Command::Pause);
    master.until(2000, |o| match o {
        Output::State(s) => (s.state == ServerState::Paused).then_some(()),
        _ => None,
    });
    let t1 = master.until(100, |o| match o {
        Output::Displacements(f) => Some(f.sim_time_s),
        _ => None,
    });
    let t2 = master.until(100, |o| match o {
        Output::Displacements(f) => Some(f.sim_time_s),
        _ => None,
    });
    assert_eq!(t1, t2, "paused: time stands still");
    master.send(&Command::Resume);
    master.send(&Command::Reset);
    master.until(2000, |o| match o {
        Output::State(s) => (s.state == ServerState::Enabled).then_some(()),
        _ => None,
    });
    // Statistics arrive once a second, with the loop's figures.
    let stats = master.until(20_000, |o| match o {
        Output::Stats(s) => Some(s),
        _ => None,
    });
    assert!(stats.step_us_p50 > 0.0 && stats.step_us_max >= stats.step_us_p99);
    assert_eq!(stats.clients, 1);
    assert!(server.terminate().success());
}

#[test]
fn a_stalled_subscriber_loses_its_own_frames_and_is_told() {
    // Served from the shipped config file (the command line's --listen and
    // --instance override its address and prefix).
    let config = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/vesseld.toml");
    let instance = common::unique_instance();
    let server = Server::start_with(&[
        "--config",
        config.to_str().unwrap(),
        "--instance",
        &instance,
    ]);
    let (mut stalled, _) = Client::hello(&server.addr, Role::Renderer);
    subscribe_all(&mut stalled, 1);
    let (mut live, _) = Client::hello(&server.addr, Role::Renderer);
    subscribe_all(&mut live, 1);
    // The live client reads 1500 frames (1.5 s at 1 kHz; longer on a
    // loaded machine, which steps fewer ticks a second) while the stalled
    // one reads none. Counted in frames, not seconds, so that the
    // test does not depend on the machine keeping the rate; bounded well
    // under the idle timeout that would close the stalled client.
    let t0 = std::time::Instant::now();
    let mut last = 0;
    let mut count = 0;
    while count < 1500 && t0.elapsed() < std::time::Duration::from_secs(20) {
        if let Some(Output::Displacements(f)) = live.recv() {
            assert!(f.tick > last);
            last = f.tick;
            count += 1;
        }
    }
    assert!(
        count == 1500,
        "the live client kept its frames ({count} in {:?})",
        t0.elapsed()
    );
    // Now the stalled client reads: somewhere in its stream it is told how
    // many frames it lost (its queue holds 64; the kernel buffers some).
    let mut told = 0;
    for _ in 0..5000 {
        match stalled.recv() {
            Some(Output::Displacements(f)) if f.dropped_before > 0 => {
                told = f.dropped_before;
                break;
            }
            Some(_) => {}
            None => break,
        }
    }
    assert!(
        told > 100,
        "the stalled client was told it lost frames: {told}"
    );
    assert!(server.terminate().success());
}

#[test]
fn renderers_sharing_a_stream_get_the_same_frame_and_others_their_own() {
    // Frames are encoded once per distinct stream per tick; each client
    // must still get exactly the nodes it asked for.
    let server = Server::start();
    let (mut a, _) = Client::hello(&server.addr, Role::Renderer);
    let (mut b, _) = Client::hello(&server.addr, Role::Renderer);
    let (mut c, _) = Client::hello(&server.addr, Role::Renderer);
    let list = |nodes: NodeSet| {
        Command::Subscribe(Subscribe {
            displacements: Some(DisplacementStream {
                decimation: 50,
                nodes,
            }),
            contact: false,
            state: false,
            stats: false,
        })
    };
    a.send(&list(NodeSet::All));
    b.send(&list(NodeSet::All));
    // Nodes off the clamped ends (the first and last 36 nodes are the end
    // rings), out of order: their values must be the moving ones.
    c.send(&list(NodeSet::List(vec![250, 130, 200])));
    let frame_at = |cl: &mut Client, tick: u64| {
        cl.until(500, |o| match o {
            Output::Displacements(f) if f.tick >= tick => Some(f),
            _ => None,
        })
    };
    let fa = frame_at(&mut a, 200);
    let fb = frame_at(&mut b, fa.tick);
    let fc = frame_at(&mut c, fa.tick);
    assert_eq!(fb.tick, fa.tick, "both All renderers get every 50th tick");
    assert_eq!(fa, fb, "the same stream, the same frame");
    assert_eq!(fa.nodes, (0..468).collect::<Vec<u32>>());
    assert_eq!(fc.nodes, vec![250, 130, 200]);
    // The list client's values are the All frame's at the same tick (a
    // queues every 50th tick, so it has the one c got first).
    let same_tick = if fc.tick == fa.tick {
        fa
    } else {
        frame_at(&mut a, fc.tick)
    };
    assert_eq!(same_tick.tick, fc.tick);
    for (k, &i) in fc.nodes.iter().enumerate() {
        assert_eq!(fc.displacements_m[k], same_tick.displacements_m[i as usize]);
    }
    assert!(
        fc.displacements_m
            .iter()
            .all(|d| d.iter().any(|&c| c != 0.0)),
        "the chosen nodes move: {:?}",
        fc.displacements_m
    );
}
