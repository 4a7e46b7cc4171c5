//! Tool contact through the running server, over real loopback TCP and
//! real iceoryx2 services: a master drives the tool into the wall with
//! `servo_cp` and a haptic client sees the contact force, the felt
//! stiffness, and exactly zero once the tool is withdrawn; `servo_cf` at a
//! surface point moves the wall there; renderers can stream the visual
//! model's vertices instead of the nodes.

use crate::common;

use common::{unique_instance, Client, Server};
use iceoryx2::prelude::*;
use std::path::Path;
use std::time::{Duration, Instant};
use vesselsim_proto::messages::*;
use vesselsim_proto::shm::{kind, ShmCommand, ShmContact};

fn pose(seq: u64, x: f64, z: f64) -> Command {
    Command::ServoCp(ServoCp {
        seq,
        client_time_s: 0.0,
        position_m: [x, 0.0, z],
        orientation: [1.0, 0.0, 0.0, 0.0],
    })
}

#[test]
fn the_haptic_loop_feels_the_wall_the_master_pushes_and_nothing_after() {
    // The embedded default scene has a 1 mm sphere tool.
    let server = Server::start_with(&["--no-shm"]);
    let (mut haptic, _) = Client::hello(&server.addr, Role::Haptic);
    haptic.send(&common::contact_only());
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    // Absent until posed: no contact.
    let s0 = haptic.until(200, |o| match o {
        Output::MeasuredCf(s) => Some(s),
        _ => None,
    });
    assert!(!s0.in_contact);
    // Out to the wall along +x at mid-length, 0.3 mm past the lumen.
    for k in 0..=50u64 {
        master.send(&pose(k, 0.0023 * k as f64 / 50.0, 0.015));
        std::thread::sleep(Duration::from_millis(2));
    }
    let pressed = haptic.until(3000, |o| match o {
        Output::MeasuredCf(s) if s.in_contact && s.tick > s0.tick + 150 => Some(s),
        _ => None,
    });
    // Out of the wall (−x) and a stiffness that resists pushing in.
    assert!(pressed.force_n[0] < 0.0, "{pressed:?}");
    assert!(pressed.force_n[0].abs() > 0.9 * norm(&pressed.force_n));
    assert!(pressed.normal[0] < -0.9);
    assert!(pressed.stiffness_n_per_m[0] < 0.0, "{pressed:?}");
    assert!(pressed.depth_m > 0.0);
    // Withdraw: the very next samples say no contact, with zero force.
    master.send(&pose(100, 0.0, 0.015));
    let released = haptic.until(3000, |o| match o {
        Output::MeasuredCf(s) if !s.in_contact && s.tick > pressed.tick => Some(s),
        _ => None,
    });
    assert_eq!(released.force_n, [0.0; 3]);
    assert_eq!(released.stiffness_n_per_m, [0.0; 9]);
    // A pose with NaN is refused and the tool stays where it was.
    master.send(&pose(101, f64::NAN, 0.015));
    let e = master.until(500, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert_eq!(e.code, ErrorCode::InvalidCommand);
    let status = server.terminate();
    assert!(status.success());
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|c| c * c).sum::<f64>().sqrt()
}

#[test]
fn servo_cf_at_a_surface_point_moves_the_wall_there_and_visual_vertices_follow() {
    let scene = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config/scenes/tet_tensor_mass_468_tool.toml");
    let server = Server::start_with(&["--no-shm", "--scene", scene.to_str().unwrap()]);
    let (mut renderer, welcome) = Client::hello(&server.addr, Role::Renderer);
    assert!(welcome.visual_vertices > 1000, "{welcome:?}");
    renderer.send(&Command::GetScene);
    let desc = renderer.until(500, |o| match o {
        Output::Scene(s) => Some(s),
        _ => None,
    });
    let visual = desc.visual.expect("the scene has a visual model");
    assert_eq!(
        visual.rest_positions_m.len() as u32,
        welcome.visual_vertices
    );
    assert_eq!(desc.tool.expect("and a tool").shape, "sphere");
    renderer.send(&Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation: 5,
            nodes: NodeSet::Visual,
        }),
        contact: false,
        state: false,
        stats: false,
    }));
    // The visual vertex nearest the inner wall at +x, mid-length.
    let target = [0.003, 0.0, 0.015];
    let v = visual
        .rest_positions_m
        .iter()
        .enumerate()
        .min_by(|a, b| dist(a.1, &target).total_cmp(&dist(b.1, &target)))
        .unwrap()
        .0;
    let frame = |r: &mut Client| {
        r.until(2000, |o| match o {
            Output::Displacements(f) => Some(f),
            _ => None,
        })
    };
    let before = frame(&mut renderer);
    assert_eq!(before.displacements_m.len() as u32, welcome.visual_vertices);
    // 20 mN outward at the wall's surface point there (an instrument stab
    // from inside the lumen).
    let (mut master, _) = Client::hello(&server.addr, Role::Master);
    master.send(&Command::ServoCf(ServoCf {
        seq: 1,
        force_n: [0.02, 0.0, 0.0],
        target: ForceTarget::SurfacePoint(target),
    }));
    let t0 = Instant::now();
    loop {
        let f = frame(&mut renderer);
        let dx = f.displacements_m[v][0] - before.displacements_m[v][0];
        if dx > 2e-5 {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(5),
            "the wall never moved: {dx}"
        );
    }
    // A non-finite surface point is refused, naming the command.
    master.send(&Command::ServoCf(ServoCf {
        seq: 2,
        force_n: [0.02, 0.0, 0.0],
        target: ForceTarget::SurfacePoint([f64::INFINITY, 0.0, 0.0]),
    }));
    let e = master.until(500, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert!(e.message.contains("servo_cf 2"), "{e:?}");
    let status = server.terminate();
    assert!(status.success());
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn a_scene_without_a_visual_model_refuses_a_visual_stream() {
    let server = Server::start_with(&["--no-shm"]);
    let (mut renderer, welcome) = Client::hello(&server.addr, Role::Renderer);
    assert_eq!(welcome.visual_vertices, 0);
    renderer.send(&Command::Subscribe(Subscribe {
        displacements: Some(DisplacementStream {
            decimation: 1,
            nodes: NodeSet::Visual,
        }),
        contact: false,
        state: false,
        stats: false,
    }));
    let e = renderer.until(500, |o| match o {
        Output::Error(e) => Some(e),
        _ => None,
    });
    assert!(e.message.contains("no [visual]"), "{e:?}");
}

#[test]
fn shared_memory_contact_samples_carry_the_force_of_a_shared_memory_master() {
    let instance = unique_instance();
    let server = Server::start_with(&["--instance", &instance]);
    // The master role is taken over TCP; its commands then travel over
    // shared memory with the key it was given.
    let (_lease, welcome) = Client::hello(&server.addr, Role::Master);
    let key = welcome.shm_key;
    assert_ne!(key, 0, "a master was given no shared-memory key");
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let publisher = common::shm_command_publisher(&node, &instance, key);
    let contacts = common::shm_contact_subscriber(&node, &instance);
    let mut last = ShmContact::default();
    let mut latest = || {
        while let Some(s) = contacts.receive().unwrap() {
            last = *s.payload();
        }
        last
    };
    for k in 0..=50 {
        publisher
            .send_copy(ShmCommand {
                key,
                kind: kind::SERVO_CP,
                position_m: [0.0023 * k as f64 / 50.0, 0.0, 0.015],
                ..ShmCommand::default()
            })
            .unwrap();
        std::thread::sleep(Duration::from_millis(2));
    }
    let t0 = Instant::now();
    let pressed = loop {
        let c = latest();
        if c.in_contact == 1 && c.force_n[0] < 0.0 {
            break c;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "no contact: {c:?}");
        std::thread::sleep(Duration::from_millis(1));
    };
    assert!(pressed.stiffness_n_per_m[0] < 0.0);
    // A surface-point force over shared memory is applied too (the count
    // of applied commands is in every frame header; here the force must
    // simply not disturb the contact sample's validity).
    publisher
        .send_copy(ShmCommand {
            key,
            kind: kind::SERVO_CF_AT,
            position_m: [0.0, 0.003, 0.01],
            force_n: [0.0, 0.01, 0.0],
            ..ShmCommand::default()
        })
        .unwrap();
    publisher
        .send_copy(ShmCommand {
            key,
            kind: kind::SERVO_CP,
            position_m: [0.0, 0.0, 0.015],
            ..ShmCommand::default()
        })
        .unwrap();
    let t0 = Instant::now();
    loop {
        let c = latest();
        if c.in_contact == 0 && c.tick > pressed.tick {
            assert_eq!(c.force_n, [0.0; 3]);
            break;
        }
        assert!(t0.elapsed() < Duration::from_secs(5), "still in contact");
        std::thread::sleep(Duration::from_millis(1));
    }
    drop(publisher);
    let status = server.terminate();
    assert!(status.success());
}
