//! The sweep's tests.

use super::{problem::*, report::*, run::*, scene::*};
use std::path::Path;
use vesselsim::scene;
use vesselsim::Real;

/// A point of the full sweep's kind (reduced models of a fine mesh
/// twice as fine).
fn spec(
    problem: Problem,
    model: &str,
    mesh: [usize; 3],
    solver: Solver,
    dt: Real,
) -> PointSpec<'_> {
    PointSpec {
        problem,
        model,
        mesh,
        solver,
        dt,
        reduced_refinement: 2,
    }
}

#[test]
fn the_report_is_dated_today_by_the_system_clock() {
    // Against `date -u +%F` (a real clock, not a constant); a run across
    // midnight UTC may see the two differ, so both are read twice.
    let date = || {
        let out = std::process::Command::new("date")
            .args(["-u", "+%F"])
            .output()
            .expect("date runs");
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    let (a, ours, b) = (date(), today(), date());
    assert!(ours == a || ours == b, "{ours} vs {a} / {b}");
}

#[test]
fn errors_fall_with_refinement_and_the_reports_name_every_point() {
    let family = Family {
        problems: PROBLEMS.to_vec(),
        models: vec!["fem-corotational"],
        meshes: vec![[8, 6, 1], [12, 8, 1]],
        solvers: vec![Solver::Direct],
        dts: vec![1e-3],
        // The references' kinds on quadratic elements of the finer
        // grid mesh's own cells (a mid-edge node between every two of
        // its corners: finer than both linear grid meshes), at twice
        // the fine time step: a fortieth of the shipped references'
        // cost, for the same comparison.
        reference: QUICK_REF_MESH,
        reduced_refinement: 2,
        fine_dt: 2.0 * FINE_DT,
    };
    let run = sweep(&family, |_, _| {}).unwrap();
    let points = &run.points;
    assert_eq!(points.len(), 8);
    for p in PROBLEMS {
        let e: Vec<Real> = points
            .iter()
            .filter(|q| q.problem == p)
            .map(|q| q.error)
            .collect();
        // The finer mesh is closer to the reference (Lamé, or the
        // finer-still corotational run): the measure can tell.
        assert!(e[1] < e[0], "{}: errors {e:?}", p.name());
        assert!(e.iter().all(|x| x.is_finite() && *x > 0.0));
    }
    // The reference's own time-step error, for each problem that has
    // a reference run: 1 ms against 0.25 ms is a real, finite
    // difference (implicit Euler damps what the finer step keeps).
    assert_eq!(run.time_steps.len(), 3);
    assert!(run
        .time_steps
        .iter()
        .all(|t| t.dt == 1e-3 && t.error.is_finite() && t.error > 0.0));
    let csv = csv(points);
    assert_eq!(csv.lines().count(), 9);
    // A full model has no error estimate: its column is empty, not 0.
    assert!(csv
        .lines()
        .next()
        .unwrap()
        .ends_with(",error_fine_dt,error_estimate"));
    assert!(csv.lines().skip(1).all(|l| l.ends_with(',')), "{csv}");
    assert!(points.iter().all(|p| p.error_estimate.is_none()));
    let md = markdown(&run, "test");
    assert_eq!(md.matches("The reference itself at dt = 1 ms").count(), 3);
    assert!(md.contains("## felt") && md.matches("| fem-corotational |").count() == 8);
    let plots = plots(points).unwrap();
    assert_eq!(plots.len(), 4);
    // Every plot has its front, the 1 kHz line, and the front's
    // points named (the finer mesh is on every front: it is the more
    // accurate of the two).
    for (name, s) in &plots {
        let shown = crate::svg::texts(s);
        assert!(s.starts_with("<svg"), "{name}");
        for t in ["Pareto front", "1 kHz", "fem-corotational 12×8×1 direct"] {
            assert!(
                shown.iter().any(|s| s.contains(t)),
                "{name}: {t} not in {shown:?}"
            );
        }
    }
}

#[test]
fn every_scene_the_sweep_builds_is_one_the_scene_parser_accepts() {
    // Built as data and serialised: a misspelt key or a misplaced table
    // is refused by the parser (its schema denies unknown fields).
    let solvers = [
        Solver::Cg(1e-8),
        Solver::CgCap(20),
        Solver::Direct,
        Solver::Multigrid(1e-8),
    ];
    for p in PROBLEMS {
        for model in MODELS {
            for solver in solvers {
                let text = scene_text(PointSpec {
                    problem: p,
                    model,
                    mesh: [12, 8, 1],
                    solver,
                    dt: 1e-3,
                    reduced_refinement: 2,
                });
                let parsed = scene::build::parse("sweep", &text);
                assert!(
                    parsed.is_ok(),
                    "{} {model} {solver:?}: {parsed:?}\n{text}",
                    p.name()
                );
            }
        }
    }
    // The response curves and the scaling runs take the plain kinds.
    for model in MODELS.map(|m| model_parts(m).0) {
        for text in [
            response_scene(model, 5e5, 0.01),
            scaling_scene(model, [18, 12, 1]),
        ] {
            let parsed = scene::build::parse("sweep", &text);
            assert!(parsed.is_ok(), "{model}: {parsed:?}\n{text}");
        }
    }
}

#[test]
fn family_files_are_read_and_bad_entries_named() {
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/sweep_family.toml");
    let f = Family::load(&shipped).unwrap();
    assert_eq!(f.models, vec!["tensor-mass", "fem-corotational"]);
    assert_eq!(
        f.solvers,
        vec![Solver::CgCap(5), Solver::Cg(1e-6), Solver::Direct]
    );
    // The other shipped families name only models the sweep runs.
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
    let tradeoff = Family::load(&config.join("sweep_tradeoff.toml")).unwrap();
    assert!(tradeoff.models.contains(&"reduced-stvk-p2"));
    let stvk = Family::load(&config.join("sweep_reduced_stvk.toml")).unwrap();
    assert_eq!(stvk.models, vec!["reduced-stvk-p2"]);
    assert_eq!(stvk.problems.len(), 3);
    let bad = std::env::temp_dir().join(format!("vesselsim-family-{}.toml", std::process::id()));
    for (text, needle) in [
        ("problems = [\"poke\"]\nmodels = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "problems: \"poke\""),
        ("problems = []\nmodels = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "problems: empty"),
        ("models = [\"jelly\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "\"jelly\""),
        ("models = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"cg:2\"]\ndts = [1e-3]\n", "\"cg:2\""),
        ("models = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"multigrid:0\"]\ndts = [1e-3]\n", "\"multigrid:0\""),
        ("models = [\"fem-linear\"]\nmeshes = [[3, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "meshes"),
        ("models = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1.0]\n", "dts: 1"),
    ] {
        std::fs::write(&bad, text).unwrap();
        let e = Family::load(&bad).unwrap_err().to_string();
        assert!(e.contains(needle) && e.contains("vesselsim-family"), "{e}");
    }
    // Multigrid as a grid entry: read, and the scene it writes builds
    // with multigrid in use.
    std::fs::write(
        &bad,
        "models = [\"tensor-mass\"]\nmeshes = [[36, 24, 2]]\nsolvers = [\"multigrid:1e-6\"]\ndts = [1e-3]\n",
    )
    .unwrap();
    let f = Family::load(&bad).unwrap();
    assert_eq!(f.solvers, vec![Solver::Multigrid(1e-6)]);
    // Quadratic and reduced models: the scenes they write say so.
    std::fs::write(
        &bad,
        "models = [\"fem-corotational-p2\", \"reduced-p2\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n",
    )
    .unwrap();
    let f = Family::load(&bad).unwrap();
    assert_eq!(f.models, vec!["fem-corotational-p2", "reduced-p2"]);
    assert_eq!(f.problems, PROBLEMS.to_vec());
    for p in PROBLEMS {
        let p2 = scene::build::parse(
            "p2",
            &scene_text(spec(
                p,
                "fem-corotational-p2",
                [12, 8, 1],
                Solver::Direct,
                1e-3,
            )),
        )
        .unwrap();
        assert_eq!(p2.model.kind.name(), "fem-corotational");
        assert!(p2.reduced.is_none() && !p2.model.frozen_matrix);
        let frozen = scene::build::parse(
            "frozen",
            &scene_text(spec(
                p,
                "fem-corotational-frozen-p2",
                [12, 8, 1],
                Solver::Direct,
                1e-3,
            )),
        )
        .unwrap();
        assert_eq!(frozen.model.kind.name(), "fem-corotational");
        assert!(frozen.model.frozen_matrix);
        assert!(format!("{:?}", frozen.mesh).contains("order: 2"));
        let r = scene::build::parse(
            "reduced",
            &scene_text(spec(p, "reduced-p2", [12, 8, 1], Solver::Direct, 1e-3)),
        )
        .unwrap();
        assert_eq!(r.model.kind.name(), "fem-linear");
        let fine = format!("{:?}", r.reduced.expect("a [reduced] section").fine);
        assert!(fine.contains("order: 2"), "{fine}");
        assert_eq!(r.tool.is_some(), p == Problem::Felt);
    }
    std::fs::remove_file(&bad).ok();
    let text = scene_text(spec(
        Problem::Indent,
        "tensor-mass",
        [36, 24, 2],
        Solver::Multigrid(1e-6),
        1e-3,
    ));
    let mut sim = scene::build(
        "family",
        &text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    sim.prepare();
    sim.step().unwrap();
    assert_eq!(sim.integrator.solver_stats().preconditioner, "multigrid");
}
