//! Issue 34, item 1: a reduced model's error estimate — its fine model
//! brought to equilibrium under one step's inputs — against the truth it
//! estimates: the fine model run in full, dynamically, through the same
//! press. Both are of the shipped scene `tet_reduced_p2_468_tool.toml`
//! (a 48-mode reduction of a 17.6k-node P2 tube, shown and touched on
//! the 468-node tube).

use std::path::Path;
use vesselsim::batch::{run_replaying, BatchEstimate, RunLimits};
use vesselsim::collision::BarycentricMapping;
use vesselsim::estimate::{EstimateInput, NO_ESTIMATE};
use vesselsim::mesh::Mesh;
use vesselsim::scene::{self, config::LinearSolverKind};
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const SCENE: &str = "../config/scenes/tet_reduced_p2_468_tool.toml";

fn reduced() -> (Simulation, scene::SceneConfig) {
    let path = Path::new(SCENE);
    let text = std::fs::read_to_string(path).unwrap();
    let cfg = scene::build::parse(SCENE, &text).unwrap();
    let sim = scene::build::build_config(SCENE, &cfg, &vesselsim_io::SceneDir::of(path)).unwrap();
    (sim, cfg)
}

/// The scene's fine model in full: the same scene, tool and friction on
/// the fine mesh, solved directly.
fn fine_in_full(cfg: &scene::SceneConfig) -> Simulation {
    let mut cfg = cfg.clone();
    let r = cfg.reduced.take().unwrap();
    cfg.mesh = r.fine;
    cfg.visual = None;
    cfg.probe.clear();
    cfg.solver.linear = LinearSolverKind::Cholesky;
    let mut sim =
        scene::build::build_config("fine", &cfg, &vesselsim_io::SceneDir::of(Path::new(SCENE)))
            .unwrap();
    sim.prepare();
    sim
}

/// The press: from touching the lumen wall (a 1 mm tip 2 mm off the
/// axis) to 0.6 mm into it over 40 ms, then held; between the coarse
/// mesh's nodes (y = 0.8 mm), where the reduced model is least exact.
fn tool_at(t: Real) -> [Real; 3] {
    let s = (t / 0.04).clamp(0.0, 1.0);
    [0.002 + 0.0006 * s * s * (3.0 - 2.0 * s), 0.0008, 0.015]
}

/// The largest distance between the reduced model's shown nodes and the
/// full model's answer there.
fn shown_error(red: &Simulation, full: &Simulation) -> Real {
    let Mesh::Tet(fine) = &full.mesh else {
        unreachable!()
    };
    let map = BarycentricMapping::onto_tets(red.mesh.nodes(), fine);
    (0..red.mesh.nodes().len())
        .map(|i| {
            let u: Vec3 = map
                .entries(i)
                .map(|(n, w)| (full.state.x[n as usize] - full.mesh.nodes()[n as usize]) * w)
                .sum();
            (red.state.x[i] - red.mesh.nodes()[i] - u).norm()
        })
        .fold(0.0, Real::max)
}

/// Held in the wall, the estimate says how far off the reduced model's
/// felt force and shape are, as the full fine model finds them.
/// Measured: force error +0.68 mN estimated against +0.72 mN true (3.0 %
/// and 3.3 % of 22 mN); shape 0.164 mm both. Tolerances: the fine
/// model's static force within 1 % of the full run's (both are the same
/// linear model at rest: what is left is the full run's ringing); the
/// force error within 25 % of the true one, which also holds the
/// friction the check leaves out (0.2 Coulomb: the press is normal, so
/// its part is small); the shape's within 5 %.
#[test]
fn the_error_estimate_finds_the_error_the_fine_model_in_full_finds() {
    let (mut red, cfg) = reduced();
    let mut shadow = vesselsim_io::load_fine_shadow(Path::new(SCENE), &red.mesh)
        .unwrap()
        .expect("a reduced scene has a fine model to check it");
    let mut full = fine_in_full(&cfg);
    let mut input = EstimateInput::for_sim(&red);
    let q = [1.0, 0.0, 0.0, 0.0];
    for k in 1..=60u64 {
        let t = k as Real * 1e-3;
        red.set_tool_pose(tool_at(t), q);
        full.set_tool_pose(tool_at(t), q);
        red.step().unwrap();
        full.step().unwrap();
        if k == 40 {
            // Checked on the way, as a server does: the last check starts
            // from the previous one's equilibrium.
            input.fill(&red, k);
            shadow.estimate(&input).unwrap();
        }
    }
    let e = shadow.estimate(&input).unwrap();
    let (fr, ff) = (red.tool_sample(), full.tool_sample());
    assert!(fr.in_contact && ff.in_contact);
    let n = ff.normal;
    let (felt, truth) = (fr.force.dot(&n), ff.force.dot(&n));
    let true_error = felt - truth;
    let fine = e.fine_force.expect("in contact");
    assert!(
        (fine - truth).abs() < 0.01 * truth,
        "the check's fine force {fine} N against the full run's {truth} N"
    );
    // Something to find: the reduced model is off by more than 1 %.
    assert!(
        true_error.abs() > 0.01 * truth,
        "reduced {felt} N, full {truth} N"
    );
    let estimated = e.force.expect("in contact");
    assert!(
        (estimated - true_error).abs() < 0.25 * true_error.abs(),
        "estimated {estimated:+e} N against the true {true_error:+e} N"
    );
    let shape = shown_error(&red, &full);
    assert!(
        (e.displacement - shape).abs() < 0.05 * shape,
        "estimated {:e} m against the true {shape:e} m",
        e.displacement
    );
    assert!(e.displacement_relative > 0.0 && e.displacement_relative <= 1.0);
}

/// `vesseld run` reports: a reduced scene checked every interval of
/// simulated time (the same checks on every machine), a full one saying
/// it has no estimate, and neither's checks counted in the step times.
#[test]
fn a_run_reports_its_checks_or_that_it_has_none() {
    let (mut red, _) = reduced();
    let shadow = vesselsim_io::load_fine_shadow(Path::new(SCENE), &red.mesh)
        .unwrap()
        .unwrap();
    let mut checks = BatchEstimate::new(shadow, &red, 0.02);
    let limits = RunLimits {
        steps: 100,
        until_static: None,
    };
    let r = run_replaying(
        SCENE,
        &mut red,
        limits,
        None,
        None,
        Some(&mut checks),
        |_| {},
    );
    let e = &r.error_estimate;
    assert_eq!((e.method, e.checks, e.failures), ("fine-static", 5, 0));
    let last = e.last.expect("five checks");
    assert_eq!((last.tick, last.sim_time), (100, 0.1));
    // No tool in the scene yet: nothing felt, so no force figures.
    assert_eq!((last.force, e.worst_force_n), (None, None));
    assert!(r.finite && e.check_s > 0.0, "{e:?}");

    let full_scene = Path::new("../config/scenes/tet_fem_linear_468.toml");
    let mut full = vesselsim_io::load_scene(full_scene).unwrap();
    let r = run_replaying("full", &mut full, limits, None, None, None, |_| {});
    assert_eq!(
        (r.error_estimate.method, r.error_estimate.note),
        ("none", NO_ESTIMATE)
    );
    assert!(vesselsim_io::load_fine_shadow(full_scene, &full.mesh)
        .unwrap()
        .is_none());
}
