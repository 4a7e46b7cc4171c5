//! Time integration: implicit Euler never gains energy without loads,
//! symplectic Euler at a small step conserves it, answers do not depend on
//! the unit the scene is written in, and a linear scene's step reuses its
//! matrix.

use std::path::Path;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

fn tube(model: &str, integrator: &str, extra: &str) -> String {
    format!(
        r#"
[mesh]
generate = {{ kind = "tube-tet", inner_radius = 0.003, wall = 0.0008, length = 0.012, around = 10, along = 6, through = 2 }}
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "{model}"
[solver]
integrator = "{integrator}"
tolerance = 1e-10
max_iterations = 2000
{extra}
[[fixed]]
select = {{ box = {{ min = [-1, -1, -0.0001], max = [1, 1, 0.0001] }} }}
"#
    )
}

/// Bends the free tube smoothly: u = 2e-4 (z / L)² e_x, a cantilever shape.
fn bend(sim: &mut Simulation) {
    let rest = sim.mesh.nodes().to_vec();
    for (x, p) in sim.state.x.iter_mut().zip(&rest) {
        if p.z > 1e-4 {
            *x = p + Vec3::new(2e-4 * (p.z / 0.012).powi(2), 0.0, 0.0);
        }
    }
}

fn total_energy(sim: &Simulation) -> Real {
    sim.kinetic_energy() + sim.elastic_energy()
}

#[test]
fn implicit_euler_never_gains_energy_without_loads() {
    for model in ["tensor-mass", "tensor-mass-stvk", "fem-linear"] {
        let mut sim = scene::build(
            "energy",
            &tube(model, "implicit-euler", "dt = 1e-3"),
            &vesselsim_io::SceneDir::new("."),
        )
        .unwrap();
        bend(&mut sim);
        let e0 = total_energy(&sim);
        let mut prev = e0;
        for step in 0..200 {
            sim.step().expect("step refused");
            let e = total_energy(&sim);
            // Backward Euler dissipates; CG at 1e-10 and round-off may add
            // at most ~1e-9 of the energy per step, or 1e-15 of the initial
            // energy once it has decayed to round-off.
            assert!(
                e <= prev * (1.0 + 1e-9) + 1e-15 * e0,
                "{model}: step {step}: energy rose {prev:e} → {e:e}"
            );
            prev = e;
        }
        assert!(
            prev < 0.9 * e0,
            "{model}: implicit Euler should damp: {e0:e} → {prev:e}"
        );
    }
}

#[test]
fn symplectic_euler_with_a_small_step_conserves_energy() {
    for model in ["tensor-mass", "tensor-mass-stvk"] {
        // Stability needs h < 2/ω_max (~8 µs here); 0.5 µs resolves the
        // bending mode (~1 ms period) finely, 4000 steps span two periods.
        let mut sim = scene::build(
            "energy",
            &tube(model, "explicit-euler", "dt = 5e-7"),
            &vesselsim_io::SceneDir::new("."),
        )
        .unwrap();
        bend(&mut sim);
        let e0 = total_energy(&sim);
        let mut worst: Real = 0.0;
        for _ in 0..4000 {
            sim.step().expect("step refused");
            worst = worst.max((total_energy(&sim) - e0).abs() / e0);
        }
        // Symplectic Euler keeps a modified energy within O(h ω) of the
        // true one; for the smooth initial shape that is well under 1 %.
        assert!(
            worst < 0.01,
            "{model}: energy drifted by {:.3} %",
            worst * 100.0
        );
        assert!(
            sim.kinetic_energy() > 0.01 * e0,
            "{model}: the tube must actually move"
        );
    }
}

#[test]
fn same_answer_in_metres_centimetres_and_millimetres() {
    let scene_in = |unit: &str, s: Real| {
        format!(
            r#"
[mesh]
generate = {{ kind = "tube-tet", inner_radius = {a}, wall = {w}, length = {l}, around = 12, along = 8, through = 2 }}
unit = "{unit}"
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "tensor-mass"
[solver]
tolerance = 1e-10
max_iterations = 5000
[[fixed]]
select = {{ open_ends = true }}
[[load]]
kind = "pressure"
value = 2.0e3
select = {{ cylinder = {{ point = [0, 0, 0], axis = [0, 0, 1], r_max = {r} }} }}
[[probe]]
name = "mid"
select = {{ box = {{ min = [{bmin}, -1e9, {zmin}], max = [{bmax}, 1e9, {zmax}] }} }}
"#,
            a = 0.003 * s,
            w = 0.0006 * s,
            l = 0.02 * s,
            r = 0.00301 * s,
            bmin = 0.0029 * s,
            bmax = 0.0031 * s,
            zmin = 0.0095 * s,
            zmax = 0.0105 * s,
        )
    };
    let run = |unit: &str, s: Real| {
        let mut sim = scene::build(
            unit,
            &scene_in(unit, s),
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .unwrap();
        let mut iters = Vec::new();
        for _ in 0..30 {
            iters.push(sim.step().expect("step refused").cg_iterations);
        }
        (sim.displacements(), sim.probe_value(&sim.probes[0]), iters)
    };
    let (u_m, p_m, it_m) = run("m", 1.0);
    for (unit, s) in [("cm", 100.0), ("mm", 1000.0)] {
        let (u, p, it) = run(unit, s);
        // A relative CG tolerance makes the iteration counts the same (an
        // absolute one would stop after 0 iterations in m and never in mm);
        // round-off of the unit conversion shifts counts a little (10 %
        // over the run allowed). Converged to 1e-10, displacements agree
        // to 1e-8 relative.
        let (total, total_m) = (
            it.iter().sum::<usize>() as Real,
            it_m.iter().sum::<usize>() as Real,
        );
        assert!(
            (total - total_m).abs() <= 0.1 * total_m,
            "{unit}: CG iterations {it:?} vs {it_m:?}"
        );
        let scale = u_m.iter().map(|v| v.norm()).fold(0.0, Real::max);
        let diff = u
            .iter()
            .zip(&u_m)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, Real::max);
        assert!(scale > 1e-7, "the load must deform the tube");
        assert!(
            diff < 1e-8 * scale,
            "{unit}: displacements differ by {:e} of {scale:e}",
            diff / scale
        );
        assert!((p - p_m).norm() < 1e-8 * p_m.norm());
    }
}

#[test]
fn dynamic_run_settles_to_the_static_solution() {
    use vesselsim::physics::linalg::CgSettings;
    use vesselsim::physics::statics::solve_static;
    let text = tube("tensor-mass", "implicit-euler", "dt = 1e-3\nrayleigh_mass = 200.0")
        + "[[load]]\nkind = \"force\"\nvalue = [1e-3, 0, 0]\nselect = { box = { min = [-1, -1, 0.0119], max = [1, 1, 1] } }\n";
    let mut sim = scene::build(
        "settle",
        &text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    let mut x = sim.state.x.clone();
    solve_static(
        &sim.system,
        &mut x,
        1e-10,
        2,
        CgSettings {
            max_iterations: 5000,
            tolerance: 1e-12,
        },
    );
    for _ in 0..3000 {
        sim.step().expect("step refused");
        if sim.max_speed() < 1e-9 {
            break;
        }
    }
    assert!(
        sim.max_speed() < 1e-9,
        "did not settle: {} m/s",
        sim.max_speed()
    );
    let scale = x
        .iter()
        .zip(sim.mesh.nodes())
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, Real::max);
    let diff = x
        .iter()
        .zip(&sim.state.x)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, Real::max);
    // Settled within 1e-9 m/s at dt = 1 ms: the remaining motion per step
    // is 1e-12 m; the CG tolerance 1e-10 bounds the rest: 1e-6 relative.
    assert!(
        diff < 1e-6 * scale,
        "settled state off the static one by {:e} of {scale:e}",
        diff / scale
    );
}

#[test]
fn ic0_and_block_jacobi_agree_and_ic0_needs_fewer_iterations() {
    // On the shipped reference-size tube (thin wall: a stiff, badly
    // conditioned system at 1 ms), solved to 1e-10.
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes/tet_tensor_mass_468.toml");
    let base = std::fs::read_to_string(&file)
        .unwrap()
        .replace("tolerance = 1e-6", "tolerance = 1e-10")
        .replace("max_iterations = 1000", "max_iterations = 5000");
    let run = |pc: &str| {
        let text = base.replace("[solver]", &format!("[solver]\npreconditioner = \"{pc}\""));
        let mut sim =
            scene::build(pc, &text, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
        // Past the start-up transient: the steady regime a running
        // simulation spends its life in.
        for _ in 0..150 {
            sim.step().expect("step refused");
        }
        let iters: usize = (0..20)
            .map(|_| sim.step().expect("step refused").cg_iterations)
            .sum();
        (sim.displacements(), iters)
    };
    let (u_j, it_j) = run("block-jacobi");
    let (u_i, it_i) = run("ic0");
    let scale = u_j.iter().map(|v| v.norm()).fold(0.0, Real::max);
    let diff = u_j
        .iter()
        .zip(&u_i)
        .map(|(a, b)| (a - b).norm())
        .fold(0.0, Real::max);
    // Both solve to 1e-10 relative: the answers agree to 1e-7 of the motion
    // (170 steps of error accumulation allowed).
    assert!(diff < 1e-7 * scale, "{:e}", diff / scale);
    assert!(
        it_i * 3 < it_j * 2,
        "IC(0) {it_i} vs block-Jacobi {it_j} iterations"
    );
}

#[test]
fn direct_cholesky_step_matches_cg_to_tight_tolerance() {
    // The same steps solved by sparse Cholesky and by block-Jacobi CG at
    // relative tolerance 1e-12: the two differ only by CG's residual and
    // round-off, 1e-9 of the motion after 5 steps.
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes/tet_tensor_mass_468.toml");
    let base = std::fs::read_to_string(&file)
        .unwrap()
        .replace("tolerance = 1e-6", "tolerance = 1e-12")
        .replace("max_iterations = 1000", "max_iterations = 20000");
    for model in ["tensor-mass", "tensor-mass-stvk"] {
        let text = base.replace("kind = \"tensor-mass\"", &format!("kind = \"{model}\""));
        let run = |solver: &str| {
            let t = text.replace("linear = \"cg\"", solver);
            let mut sim =
                scene::build(solver, &t, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
            for _ in 0..5 {
                sim.step().expect("step refused");
            }
            (sim.displacements(), sim.integrator.solver_stats())
        };
        let (u_cg, s_cg) = run("linear = \"cg\"\npreconditioner = \"block-jacobi\"");
        let (u_ch, s_ch) = run("linear = \"cholesky\"");
        assert_eq!(s_cg.preconditioner, "block-jacobi");
        assert_eq!(s_ch.preconditioner, "none (direct)");
        assert!(s_ch.factor_nnz_l.unwrap() >= s_ch.matrix_nnz_lower.unwrap());
        let scale = u_cg.iter().map(|v| v.norm()).fold(0.0, Real::max);
        let diff = u_cg
            .iter()
            .zip(&u_ch)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, Real::max);
        assert!(scale > 1e-6);
        assert!(
            diff < 1e-9 * scale,
            "{model}: direct vs CG differ by {:e}",
            diff / scale
        );
    }
}
