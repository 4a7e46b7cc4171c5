//! The rod model's large-deflection cantilever against PyElastica, an
//! independent Cosserat-rod code (PyPI), on the same rod and load:
//! `tests/golden/cantilever_pyelastica.json`, written by
//! `tests/python/pyelastica_cantilever.py` at 25–200 elements (its explicit
//! integrator's step falls with the element, so the fine runs take a
//! minute; the coarsest is recomputed here in a few seconds to show the
//! file is PyElastica's answer).

use std::process::Command;

use nalgebra::Vector6;
use serde_json::Value;
use vesselsim::instrument::{
    DeadLoad, InstrumentSpec, PreShape, Rod, RodEuler, RodIntegration, RodMaterial, Section,
};
use vesselsim::{Real, Vec3};

fn golden() -> Value {
    let root = vesselsim_tests::workspace_root();
    let text = std::fs::read_to_string(root.join("tests/golden/cantilever_pyelastica.json"))
        .expect("tests/golden/cantilever_pyelastica.json");
    serde_json::from_str(&text).expect("the golden file is JSON")
}

fn number(v: &Value, key: &str) -> Real {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("the golden file has no number {key}"))
}

/// `(x, y)` of a run's tip over L, y along the load.
fn tip(run: &Value, length: Real) -> (Real, Real) {
    let t = &run["tip_m"];
    (
        t[0].as_f64().unwrap() / length,
        -t[1].as_f64().unwrap() / length,
    )
}

/// Our rod on the golden file's problem, at rest: the tip over L.
fn our_tip(g: &Value, elements: usize) -> (Real, Real) {
    let length = number(g, "length_m");
    let spec = InstrumentSpec {
        length,
        section: Section {
            outer_diameter: 2.0 * number(g, "radius_m"),
            inner_diameter: 0.0,
        },
        body: RodMaterial::from_poisson(
            number(g, "young_pa"),
            number(g, "poisson"),
            number(g, "density_kg_per_m3"),
        ),
        tip: None,
        shape: PreShape::Straight,
        friction: 0.0,
    };
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::x(), length / elements as Real);
    rod.clamp(0);
    let mut loads = vec![Vector6::zeros(); rod.nodes()];
    loads[rod.nodes() - 1][1] = -number(g, "tip_load_n");
    let mut load = DeadLoad::new(loads);
    // The first mode is at 5.6 rad/s: damped at about twice that, it rests
    // within a few simulated seconds.
    let mut params = RodIntegration::new(5e-3);
    params.mass_damping = 12.0;
    let mut euler = RodEuler::new();
    for step in 0..20_000 {
        let r = euler
            .step(&mut rod, &params, &mut load)
            .expect("the step stands");
        assert!(r.converged, "step {step}: {r:?}");
        let fastest = rod
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(0.0, Real::max);
        if step > 10 && fastest < 1e-9 {
            let t = rod.positions()[rod.nodes() - 1];
            return (t.x / length, -t.y / length);
        }
    }
    panic!("our cantilever did not come to rest");
}

#[test]
fn the_golden_file_is_what_pyelastica_computes() {
    // Same wheels, same steps: agreement to 1e-9 of L (round-off of 10⁵
    // explicit steps differing in fused multiply-adds, not in the method).
    let g = golden();
    let root = vesselsim_tests::workspace_root();
    let out = Command::new("python3")
        .arg(root.join("tests/python/pyelastica_cantilever.py"))
        .args(["--elements", "25"])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "pyelastica_cantilever.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let now: Value = serde_json::from_slice(&out.stdout).expect("the script prints JSON");
    let length = number(&g, "length_m");
    let (stored, recomputed) = (tip(&g["runs"][0], length), tip(&now["runs"][0], length));
    assert_eq!(g["runs"][0]["elements"], now["runs"][0]["elements"]);
    assert!(
        (stored.0 - recomputed.0).abs() < 1e-9 && (stored.1 - recomputed.1).abs() < 1e-9,
        "stored {stored:?}, PyElastica now {recomputed:?}"
    );
}

#[test]
fn our_cantilever_meets_pyelasticas() {
    // PyElastica converges at first order (its tip moves 0.0113, 0.0056,
    // 0.0028 L from 25 to 50 to 100 to 200 elements), ours at second. At 50
    // elements ours is within 1 % of L of PyElastica's finest (the issue's
    // bound; measured 0.3 %) and within 0.1 % of L of PyElastica's own
    // Richardson extrapolation from 100 and 200 elements (measured 1e-5 L).
    let g = golden();
    let length = number(&g, "length_m");
    let runs = g["runs"].as_array().expect("runs");
    let by = |n: u64| {
        let run = runs
            .iter()
            .find(|r| r["elements"] == n)
            .expect("a run at that count");
        tip(run, length)
    };
    let (fine, finer) = (by(100), by(200));
    let extrapolated = (2.0 * finer.0 - fine.0, 2.0 * finer.1 - fine.1);
    let ours = our_tip(&g, 50);
    let off = |a: (Real, Real), b: (Real, Real)| ((a.0 - b.0).powi(2) + (a.1 - b.1).powi(2)).sqrt();
    eprintln!(
        "ours {ours:?}: {} L from PyElastica's 200 elements, {} L from its extrapolation",
        off(ours, finer),
        off(ours, extrapolated)
    );
    assert!(
        off(ours, finer) < 0.01,
        "ours {ours:?}, PyElastica at 200 elements {finer:?}"
    );
    assert!(
        off(ours, extrapolated) < 0.001,
        "ours {ours:?}, PyElastica extrapolated {extrapolated:?}"
    );
}
