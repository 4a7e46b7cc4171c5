//! `cargo bench -p vesselsim-server --bench contact`:
//!
//! - `contact_step/…`: one implicit step of the reference tetrahedral
//!   scene (468 nodes) with the 1 mm tool held 0.3 mm into the wall,
//!   sliding along it, and out of contact (the same scene, for the
//!   difference), CG with the Cholesky preconditioner and the direct solve;
//! - `guard/…`: what the step guard adds to every step (saving x and v,
//!   then the finiteness, speed, inversion, residual and contact checks)
//!   beside the step it guards, on the 468-node tool scene in contact and
//!   on the 30k-node tube;
//! - `release/…`: a press 7.7 mm out through the wall and the release
//!   back to the axis (140 steps), where the stretched wall springs back
//!   onto the tool and the end-of-step contact pass solves steps again;
//! - `contact_detect/…`: the collision work of one step alone (vertex
//!   update, tree refit, broad and narrow phase, contact spread) on membrane
//!   tubes of 2k to 100k surface triangles, the tool pressing the wall.
//!
//! Single thread; each sample continues from the previous state.

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use vesselsim::collision::{CollisionSurface, Pose, Tool, ToolContact, ToolShape};
use vesselsim::mesh::generate::{tube_tri, TubeSpec};
use vesselsim::mesh::Mesh;
use vesselsim::physics::contact::PenaltyLaw;
use vesselsim::scene;
use vesselsim::Vec3;

fn tool_scene(solver: &str) -> vesselsim::sim::Simulation {
    let scene = if solver == REDUCED {
        "tet_reduced_p2_468_tool.toml"
    } else {
        "tet_tensor_mass_468_tool.toml"
    };
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenes")
        .join(scene);
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace("linear = \"cg\"", solver);
    let mut sim = scene::build(
        "tool",
        &text,
        &vesselsim_io::SceneDir::new(file.parent().unwrap()),
    )
    .unwrap();
    sim.prepare();
    sim
}

/// The reduced model of the same scene (a 17.6k-node P2 fine model, built
/// offline on first use and then read from the cache).
const REDUCED: &str = "reduced";

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("contact_step");
    g.sample_size(20);
    for (solver, name) in [
        (
            "linear = \"cg\"\npreconditioner = \"cholesky\"",
            "cg+cholesky",
        ),
        ("linear = \"cholesky\"", "direct"),
        (REDUCED, "reduced-p2"),
    ] {
        // Out of contact (the tool on the axis).
        let mut sim = tool_scene(solver);
        sim.set_tool_pose([0.0, 0.0, 0.015], [1.0, 0.0, 0.0, 0.0]);
        for _ in 0..20 {
            sim.step().expect("step refused");
        }
        g.bench_function(format!("free/{name}/468"), |b| b.iter(|| sim.step()));
        // Held 0.3 mm into the wall.
        let mut sim = tool_scene(solver);
        for k in 0..=100 {
            sim.set_tool_pose(
                [0.0023 * k as f64 / 100.0, 0.0, 0.015],
                [1.0, 0.0, 0.0, 0.0],
            );
            sim.step().expect("step refused");
        }
        assert!(sim.tool_sample().in_contact);
        g.bench_function(format!("held/{name}/468"), |b| b.iter(|| sim.step()));
        // Sliding along the wall at 10 mm/s, back and forth.
        let mut k = 0u64;
        g.bench_function(format!("sliding/{name}/468"), |b| {
            b.iter(|| {
                k += 1;
                let phase = (k % 1000) as f64 / 1000.0;
                let z = 0.010 + 0.010 * (1.0 - (2.0 * phase - 1.0).abs());
                sim.set_tool_pose([0.0023, 0.0, z], [1.0, 0.0, 0.0, 0.0]);
                sim.step()
            })
        });
        assert!(sim.tool_sample().in_contact);
    }
    g.finish();
}

fn detect(c: &mut Criterion) {
    let mut g = c.benchmark_group("contact_detect");
    g.sample_size(20);
    // Membrane tubes of 3 mm radius, 30 mm long: around × along × 2
    // triangles at an aspect near one.
    for (around, along) in [(26, 40), (52, 80), (100, 150), (180, 280)] {
        let spec = TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.03,
            around,
            along,
            through: 1,
            bend_radius: None,
            order: 1,
        };
        let m = tube_tri(&spec);
        let tris = m.tris.len();
        let x = m.nodes.clone();
        let mesh = Mesh::Tri(m);
        let surface = CollisionSurface::of_mesh(&mesh, 0.0006);
        let tool = Tool {
            shape: ToolShape::Sphere,
            radius: 0.001,
            pose: Pose::identity_at(Vec3::zeros()),
            previous: Pose::identity_at(Vec3::zeros()),
            present: false,
        };
        let mut tc = ToolContact::new(
            tool,
            surface,
            PenaltyLaw {
                stiffness: 2000.0,
                damping: 0.0,
                friction: 0.0,
            },
            0.0,
        );
        // The membrane's lumen side is at 3.3 − 0.3 = 3.0 mm: 0.3 mm deep.
        tc.set_pose(Pose::identity_at(Vec3::new(0.0023, 0.0, 0.015)));
        tc.detect(&x, 1e-3);
        assert!(!tc.contacts.is_empty(), "{tris} triangles: no contact");
        g.bench_function(format!("{}k_triangles", tris / 1000), |b| {
            b.iter(|| tc.detect(&x, 1e-3))
        });
    }
    g.finish();
}

fn guard(c: &mut Criterion) {
    use vesselsim::guard::{Guard, GuardSettings};
    let mut g = c.benchmark_group("guard");
    g.sample_size(20);
    let mut held = tool_scene("linear = \"cg\"\npreconditioner = \"cholesky\"");
    for k in 0..=100 {
        held.set_tool_pose(
            [0.0023 * k as f64 / 100.0, 0.0, 0.015],
            [1.0, 0.0, 0.0, 0.0],
        );
        held.step().expect("step refused");
    }
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes/tet_tensor_mass_30k.toml");
    let mut big = vesselsim_io::load_scene(&file).unwrap();
    big.prepare();
    big.step().expect("step refused");
    for (name, sim) in [("held/468", &mut held), ("free/30k", &mut big)] {
        let report = sim.step().expect("step refused");
        let mut guard = Guard::new(&sim.state, GuardSettings::default());
        g.bench_function(format!("step/{name}"), |b| b.iter(|| sim.step()));
        g.bench_function(format!("save+check/{name}"), |b| {
            b.iter(|| {
                guard.save(&sim.state);
                guard.check(&sim.mesh, &sim.state, &report, sim.contact.as_ref())
            })
        });
    }
    g.finish();
}

fn release(c: &mut Criterion) {
    let mut g = c.benchmark_group("release");
    g.sample_size(10);
    let mut sim = tool_scene("linear = \"cg\"\npreconditioner = \"cholesky\"");
    g.bench_function("press_and_release_140_steps/468", |b| {
        b.iter(|| {
            sim.reset();
            sim.set_tool_pose([0.0, 0.0, 0.015], [1.0, 0.0, 0.0, 0.0]);
            sim.step().expect("step refused");
            for k in 0..140 {
                let x = if k < 60 { 0.0077 } else { 0.0 };
                sim.set_tool_pose([x, 0.0, 0.015], [1.0, 0.0, 0.0, 0.0]);
                sim.step().expect("step refused");
            }
        })
    });
    g.finish();
}

criterion_group!(benches, steps, guard, release, detect);
criterion_main!(benches);
