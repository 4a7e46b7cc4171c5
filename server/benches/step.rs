//! `cargo bench -p vesselsim-server --bench step`: one implicit-Euler step
//! of each tetrahedral model on the shipped reference-size scene (468
//! nodes / 1296 tets) and the 2k refinement, CG at relative tolerance 1e-6
//! with each preconditioner, and the direct Cholesky solve; single thread.
//! Each sample starts from the state the previous step left, as in a real
//! run (warm start included).

use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;
use vesselsim::scene;

fn scene_with(path: &str, model: &str, solver: &str) -> vesselsim::sim::Simulation {
    scene_as(path, "tensor-mass", model, solver)
}

/// The scene at `path` with its model `from` replaced by `model`.
fn scene_as(path: &str, from: &str, model: &str, solver: &str) -> vesselsim::sim::Simulation {
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenes")
        .join(path);
    let text = std::fs::read_to_string(&file)
        .unwrap()
        .replace(
            &format!("kind = \"{from}\""),
            &format!("kind = \"{model}\""),
        )
        .replace("linear = \"cg\"", solver);
    let mut sim = scene::build(
        path,
        &text,
        &vesselsim_io::SceneDir::new(file.parent().unwrap()),
    )
    .unwrap();
    // Past the first transient, as a running simulation would be.
    for _ in 0..20 {
        sim.step().expect("step refused");
    }
    sim
}

fn steps(c: &mut Criterion) {
    let mut g = c.benchmark_group("implicit_step");
    g.sample_size(10);
    for (scene, label) in [
        ("tet_tensor_mass_468.toml", "468"),
        ("tet_tensor_mass_2k.toml", "2k"),
    ] {
        for (model, solver, name) in [
            (
                "tensor-mass",
                "linear = \"cg\"\npreconditioner = \"cholesky\"",
                "cg+cholesky",
            ),
            ("tensor-mass", "linear = \"cholesky\"", "direct"),
            (
                "tensor-mass",
                "linear = \"cg\"\npreconditioner = \"ic0\"",
                "cg+ic0",
            ),
            (
                "tensor-mass",
                "linear = \"cg\"\npreconditioner = \"block-jacobi\"",
                "cg+block-jacobi",
            ),
            (
                "fem-linear",
                "linear = \"cg\"\npreconditioner = \"cholesky\"",
                "cg+cholesky",
            ),
            (
                "tensor-mass-stvk",
                "linear = \"cg\"\npreconditioner = \"cholesky\"",
                "cg+frozen-cholesky",
            ),
            (
                "tensor-mass-stvk",
                "linear = \"cg\"\npreconditioner = \"block-jacobi\"",
                "cg+block-jacobi",
            ),
        ] {
            let mut sim = scene_with(scene, model, solver);
            g.bench_function(format!("{model}/{name}/{label}"), |b| b.iter(|| sim.step()));
        }
    }
    g.finish();
}

/// Geometric multigrid against the Cholesky preconditioner on the 8k
/// refinement (a hierarchy of several levels; below 1.5k nodes multigrid
/// is the coarsest factor alone), linear and non-linear models.
fn multigrid(c: &mut Criterion) {
    let mut g = c.benchmark_group("multigrid_step");
    g.sample_size(10);
    for model in ["tensor-mass", "tensor-mass-stvk"] {
        for pc in ["cholesky", "multigrid"] {
            let solver = format!("linear = \"cg\"\npreconditioner = \"{pc}\"");
            let mut sim = scene_with("tet_tensor_mass_8k.toml", model, &solver);
            g.bench_function(format!("{model}/cg+{pc}/8k"), |b| b.iter(|| sim.step()));
        }
    }
    g.finish();
}

fn force_walk(c: &mut Criterion) {
    // The tensor-mass force walk alone (SOFA: ~16 ns per edge).
    let sim = scene_with("tet_tensor_mass_468.toml", "tensor-mass", "linear = \"cg\"");
    let mut f = vec![vesselsim::Vec3::zeros(); sim.system.n()];
    c.bench_function("tensor_mass_force_walk/468", |b| {
        b.iter(|| {
            f.fill(vesselsim::Vec3::zeros());
            sim.system.fields[0].add_force(&sim.state.x, &mut f);
        })
    });
}

/// Every rung of the ladder at reference size, with the default solver
/// (CG at 1e-6, Cholesky preconditioner) and the direct solve.
fn ladder(c: &mut Criterion) {
    let mut g = c.benchmark_group("ladder_step");
    g.sample_size(10);
    for scene in [
        "tri_tensor_mass_252.toml",
        "tri_tensor_mass_bending_252.toml",
        "tri_fem_linear_252.toml",
        "tri_stvk_252.toml",
        "tri_fem_corotational_252.toml",
        "tri_mass_spring_252.toml",
        "tet_mass_spring_468.toml",
        "tet_fem_corotational_468.toml",
    ] {
        for (solver, name) in [
            ("linear = \"cg\"", "cg"),
            ("linear = \"cholesky\"", "direct"),
        ] {
            let file = Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../config/scenes")
                .join(scene);
            let text = std::fs::read_to_string(&file)
                .unwrap()
                .replace("linear = \"cg\"", solver);
            let mut sim = vesselsim::scene::build(
                scene,
                &text,
                &vesselsim_io::SceneDir::new(file.parent().unwrap()),
            )
            .unwrap();
            for _ in 0..20 {
                sim.step().expect("step refused");
            }
            let label = scene.trim_end_matches(".toml");
            g.bench_function(format!("{label}/{name}"), |b| b.iter(|| sim.step()));
        }
    }
    // Corotational with the frozen rest matrix (factored once).
    let file = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/scenes/tet_fem_corotational_468.toml");
    for (solver, name) in [
        ("linear = \"cg\"", "cg"),
        ("linear = \"cholesky\"", "direct"),
    ] {
        let text = std::fs::read_to_string(&file)
            .unwrap()
            .replace(
                "kind = \"fem-corotational\"",
                "kind = \"fem-corotational\"\nfrozen_matrix = true",
            )
            .replace("linear = \"cg\"", solver);
        let mut sim = vesselsim::scene::build(
            "frozen",
            &text,
            &vesselsim_io::SceneDir::new(file.parent().unwrap()),
        )
        .unwrap();
        for _ in 0..20 {
            sim.step().expect("step refused");
        }
        g.bench_function(format!("tet_fem_corotational_frozen_468/{name}"), |b| {
            b.iter(|| sim.step())
        });
    }
    g.finish();
}

/// Quadratic (10-node) against linear tetrahedra on the same reference
/// grid (468 corner nodes, 1296 elements), linear, corotational and St
/// Venant–Kirchhoff FEM (the corotational scenes with `fem-stvk`), CG
/// with the Cholesky preconditioner and the direct solve.
fn quadratic(c: &mut Criterion) {
    let mut g = c.benchmark_group("quadratic_step");
    g.sample_size(10);
    for (scene, model, label) in [
        ("tet_fem_linear_468.toml", "fem-linear", "fem-linear/P1"),
        ("tet_fem_linear_p2_468.toml", "fem-linear", "fem-linear/P2"),
        (
            "tet_fem_corotational_468.toml",
            "fem-corotational",
            "fem-corotational/P1",
        ),
        (
            "tet_fem_corotational_p2_468.toml",
            "fem-corotational",
            "fem-corotational/P2",
        ),
        ("tet_fem_corotational_468.toml", "fem-stvk", "fem-stvk/P1"),
        (
            "tet_fem_corotational_p2_468.toml",
            "fem-stvk",
            "fem-stvk/P2",
        ),
    ] {
        for (solver, name) in [
            (
                "linear = \"cg\"\npreconditioner = \"cholesky\"",
                "cg+cholesky",
            ),
            ("linear = \"cholesky\"", "direct"),
        ] {
            let mut sim = scene_as(scene, "fem-corotational", model, solver);
            g.bench_function(format!("{label}/{name}/468"), |b| b.iter(|| sim.step()));
        }
    }
    g.finish();
}

criterion_group!(benches, steps, multigrid, force_walk, ladder, quadratic);
criterion_main!(benches);
