//! A systolic lumen pressure on the shipped default geometry (issue 14):
//! 16 kPa (120 mmHg) in the 18×12×1 tube of `config/scenes/default.toml`.
//!
//! - The linear models, with the pressure as shipped (no `follow`: a dead
//!   load for linear kinds), settle to their own static answer (Newton on
//!   the same discrete system), and that answer is within the coarse
//!   mesh's error of Lamé's thick tube — an answer we did not compute.
//! - Asked for a following pressure, a linear model is warned about, and
//!   the batch runner (`vesseld run`) stops at the step the guard refuses,
//!   says why, and does not call the run finite. Before the guard judged
//!   every step this run reported 2.2e109 m as `"finite": true`.

use std::path::Path;
use vesselsim::batch::{run, RunLimits};
use vesselsim::physics::linalg::CgSettings;
use vesselsim::physics::statics::solve_static;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::Vec3;

const SYSTOLIC_PA: f64 = 16e3;

fn default_scene(model: &str, follow: Option<bool>) -> Simulation {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
    let text = std::fs::read_to_string(dir.join("default.toml")).unwrap();
    assert!(text.contains("value = 2.0e3") && text.contains("kind = \"tensor-mass\""));
    let mut text = text
        .replace("value = 2.0e3", &format!("value = {SYSTOLIC_PA:e}"))
        .replace("kind = \"tensor-mass\"", &format!("kind = \"{model}\""));
    if let Some(f) = follow {
        text = text.replace(
            "kind = \"pressure\"",
            &format!("kind = \"pressure\"\nfollow = {f}"),
        );
    }
    scene::build(
        "default-16kPa.toml",
        &text,
        &vesselsim_io::SceneDir::new(&dir),
    )
    .unwrap()
}

/// Mean radial displacement of the inner nodes at mid-length.
fn inner_radial_mid(sim: &Simulation, x: &[Vec3]) -> f64 {
    let rest = sim.mesh.nodes();
    let mid: Vec<usize> = (0..rest.len())
        .filter(|&i| {
            let p = rest[i];
            (p.x.hypot(p.y) - 0.003).abs() < 1e-9 && (p.z - 0.015).abs() < 1e-9
        })
        .collect();
    assert!(!mid.is_empty());
    mid.iter()
        .map(|&i| {
            let p = rest[i];
            let radial = Vec3::new(p.x, p.y, 0.0).normalize();
            (x[i] - p).dot(&radial)
        })
        .sum::<f64>()
        / mid.len() as f64
}

#[test]
fn linear_models_at_systolic_pressure_settle_to_their_linear_answer() {
    // Lamé, plane strain (the tube is clamped at both ends, ten radii
    // long): u_r(a) = A (1 + ν)/E ((1 − 2ν) a + b²/a), A = p a²/(b² − a²).
    let (a, b, e, nu) = (0.003, 0.0036, 5e5, 0.45);
    let big_a = SYSTOLIC_PA * a * a / (b * b - a * a);
    let lame = big_a * (1.0 + nu) / e * ((1.0 - 2.0 * nu) * a + b * b / a);
    for model in ["tensor-mass", "fem-linear"] {
        let mut sim = default_scene(model, None);
        assert!(
            !sim.info.warnings.iter().any(|w| w.contains("following")),
            "{model}: {:?}",
            sim.info.warnings
        );
        let report = run(
            "default-16kPa",
            &mut sim,
            RunLimits {
                steps: 5000,
                until_static: Some(1e-7),
            },
            |_| {},
        );
        assert!(report.finite && report.failure.is_none(), "{report:?}");
        assert_eq!(report.reached_static, Some(true), "{model}: did not settle");
        let mut x = sim.mesh.nodes().to_vec();
        solve_static(
            &sim.system,
            &mut x,
            1e-12,
            3,
            CgSettings {
                max_iterations: 20_000,
                tolerance: 1e-13,
            },
        );
        let scale = x
            .iter()
            .zip(sim.mesh.nodes())
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
        let diff = x
            .iter()
            .zip(&sim.state.x)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
        // Settled to 1e-7 m/s with Rayleigh α = 20/s: the remaining motion
        // is ~v/α = 5e-9 m, 1e-5 of the ~0.4 mm answer; 1e-3 leaves room.
        assert!(
            diff <= 1e-3 * scale,
            "{model}: dynamic {diff:e} m from its static answer ({scale:e} m)"
        );
        // One layer of linear tetrahedra through the wall is too stiff: the
        // answer lands under Lamé (measured 0.926 for both); below 0.8 or
        // above 1.0 the load, its side or the mesh conversion is wrong.
        let u = inner_radial_mid(&sim, &sim.state.x);
        let ratio = u / lame;
        eprintln!("{model}: inner wall moves {u:e} m, Lamé {lame:e} m, ratio {ratio:.3}");
        assert!((0.8..=1.0).contains(&ratio), "{model}: {ratio}");
    }
}

#[test]
fn a_following_pressure_on_a_linear_model_is_warned_and_its_blow_up_reported() {
    let mut sim = default_scene("tensor-mass", Some(true));
    assert!(
        sim.info
            .warnings
            .iter()
            .any(|w| w.contains("following pressure") && w.contains("default-16kPa.toml")),
        "{:?}",
        sim.info.warnings
    );
    let report = run(
        "default-16kPa-follow",
        &mut sim,
        RunLimits {
            steps: 500,
            until_static: None,
        },
        |_| {},
    );
    assert!(!report.finite, "{report:?}");
    let step = report.failed_at_step.expect("a refused step");
    assert!(step <= 500 && report.steps + 1 == step, "{report:?}");
    assert!(report.failure.is_some());
    // What the report states is the last good step's: every value finite,
    // and no millimetre-scale wall moved a kilometre.
    assert!(report.numbers_finite());
    assert!(report.max_displacement_m < 1.0, "{report:?}");
    // The non-linear models hold the same following load.
    for model in ["tensor-mass-stvk", "fem-corotational"] {
        let mut sim = default_scene(model, Some(true));
        let report = run(
            model,
            &mut sim,
            RunLimits {
                steps: 500,
                until_static: None,
            },
            |_| {},
        );
        assert!(report.finite, "{model}: {report:?}");
        assert!(report.max_displacement_m < 2e-3, "{model}: {report:?}");
    }
}
