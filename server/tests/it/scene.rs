//! Scene parsing and building: every mistake is an error that names the
//! file, the field and the value; only what the scene names is built;
//! selections select what they say.

use std::path::{Path, PathBuf};
use vesselsim::guard::Divergence;
use vesselsim::mesh::{generate, Mesh};
use vesselsim::physics::load::Load;
use vesselsim::scene::{self, SceneError};
use vesselsim_io::mesh::{write_vtu, CellsRef};

const BASE: &str = r#"
[mesh]
generate = { kind = "tube-tet", inner_radius = 0.003, wall = 0.0006, length = 0.01, around = 12, along = 4, through = 1 }
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "tensor-mass"
"#;

fn err(text: &str) -> String {
    match scene::build(
        "scene.toml",
        text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    ) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vesselsim-scene-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Builds `text` and runs it `steps` steps in the batch runner: the
/// report, the end positions and the rest positions.
fn run_steps(
    name: &str,
    text: &str,
    steps: u64,
) -> (
    vesselsim::batch::BatchReport,
    Vec<vesselsim::Vec3>,
    Vec<vesselsim::Vec3>,
) {
    let mut sim = scene::build(name, text, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
    let report = vesselsim::batch::run(
        name,
        &mut sim,
        vesselsim::batch::RunLimits {
            steps,
            until_static: None,
        },
        |_| {},
    );
    (report, sim.state.x.clone(), sim.mesh.nodes().to_vec())
}

/// The largest distance between corresponding nodes of two lists (m).
fn largest_gap(a: &[vesselsim::Vec3], b: &[vesselsim::Vec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (p - q).norm())
        .fold(0.0, f64::max)
}

#[test]
fn unknown_fields_are_rejected_by_name() {
    let e = err(&BASE.replace("density = 1060.0", "density = 1060.0\nyoungs_modulus = 3"));
    assert!(
        e.contains("scene.toml") && e.contains("youngs_modulus"),
        "{e}"
    );
    let e = err(&format!("{BASE}[solver]\ntolerence = 1e-6\n"));
    assert!(e.contains("tolerence"), "{e}");
    let e = err(&format!(
        "{BASE}[[fixed]]\nselect = {{ boxx = {{ min = [0,0,0], max = [1,1,1] }} }}\n"
    ));
    assert!(e.contains("boxx"), "{e}");
    let e = err(&BASE.replace("through = 1", "through = 1, thickness = 2"));
    assert!(e.contains("thickness"), "{e}");
}

#[test]
fn bad_values_name_field_and_value() {
    let e = err(&BASE.replace("poisson_ratio = 0.45", "poisson_ratio = 0.5"));
    assert!(e.contains("poisson_ratio") && e.contains("0.5"), "{e}");
    let e = err(&format!("{BASE}[solver]\ndt = -1.0\n"));
    assert!(e.contains("solver.dt") && e.contains("-1"), "{e}");
    let e = err(&BASE.replace("around = 12", "around = 2"));
    assert!(e.contains("around") && e.contains('2'), "{e}");
    let e = err(&BASE
        .replace("unit", "x")
        .replace("[material]", "unit = \"inch\"\n[material]"));
    assert!(e.contains("inch"), "{e}");
    let e = err(&format!("{BASE}[model2]\n"));
    assert!(e.contains("model2"), "{e}");
}

#[test]
fn empty_or_wrong_unit_selections_are_errors() {
    // A box written in mm on a mesh in m selects nothing: say so.
    let e = err(&format!(
        "{BASE}[[fixed]]\nselect = {{ box = {{ min = [-5, -5, 5], max = [5, 5, 9] }} }}\n"
    ));
    assert!(
        e.contains("fixed[0].select") && e.contains("selects no nodes"),
        "{e}"
    );
    let e = err(&format!(
        "{BASE}[[probe]]\nname = \"p\"\nselect = {{ nodes = [0, 100000] }}\n"
    ));
    assert!(e.contains("probe[0].select") && e.contains("100000"), "{e}");
}

#[test]
fn mesh_file_errors_name_the_file() {
    let e = err(&BASE.replace("generate = {", "file = \"no/such/mesh.vtu\"\n#"));
    assert!(e.contains("no/such/mesh.vtu"), "{e}");
    let e = err(&BASE.replace("generate = {", "file = \"x.vtu\"\ngenerate = {"));
    assert!(e.contains("both"), "{e}");
}

#[test]
fn relative_mesh_paths_resolve_against_the_scene_folder() {
    let dir = temp_dir("relative");
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    let spec = generate::TubeSpec {
        inner_radius: 3.0,
        wall: 0.6,
        length: 10.0,
        around: 12,
        along: 4,
        through: 1,
        bend_radius: None,
        order: 1,
    };
    let mesh = Mesh::Tet(generate::tube_tet(&spec));
    write_vtu(
        &dir.join("meshes/tube.vtu"),
        mesh.nodes(),
        CellsRef::of(&mesh),
        &[],
    )
    .unwrap();
    let text = BASE.replace(
        "generate = {",
        "file = \"meshes/tube.vtu\"\nunit = \"mm\"\n#",
    );
    let path = dir.join("scene.toml");
    std::fs::write(&path, text).unwrap();
    let sim = vesselsim_io::load_scene(&path).expect("scene with a relative mesh path");
    assert_eq!(sim.mesh.nodes().len(), 12 * 5 * 2);
    // mm → m on load.
    let rmax = sim
        .mesh
        .nodes()
        .iter()
        .map(|p| (p.x * p.x + p.y * p.y).sqrt())
        .fold(0.0, f64::max);
    assert!((rmax - 0.0036).abs() < 1e-12, "{rmax}");
    // A missing scene file names itself.
    let e = vesselsim_io::load_scene(&dir.join("missing.toml"))
        .err()
        .unwrap();
    assert!(matches!(e, SceneError::Io { .. }) && e.to_string().contains("missing.toml"));
}

#[test]
fn non_finite_mesh_coordinates_are_rejected_with_the_node() {
    let dir = temp_dir("nan");
    let text = "# vtk DataFile Version 3.0\nbad\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n0 0 0\n1 0 0\n0 1 0\n0 0 nan\nCELLS 1 5\n4 0 1 2 3\nCELL_TYPES 1\n10\n";
    std::fs::write(dir.join("bad.vtk"), text).unwrap();
    let scene_text = BASE.replace("generate = {", "file = \"bad.vtk\"\n#");
    std::fs::write(dir.join("s.toml"), scene_text).unwrap();
    let e = vesselsim_io::load_scene(&dir.join("s.toml"))
        .err()
        .expect("NaN must be rejected")
        .to_string();
    assert!(
        e.contains("bad.vtk") && e.contains("node 3") && e.contains("non-finite"),
        "{e}"
    );
}

#[test]
fn only_what_the_scene_names_is_built() {
    let sim = scene::build("s", BASE, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
    assert!(sim.system.loads.is_empty());
    assert!(sim.probes.is_empty());
    assert!(sim.system.fixed.constrained().is_empty());
    let with = format!(
        "{BASE}[[load]]\nkind = \"gravity\"\n[[fixed]]\nselect = {{ open_ends = true }}\naxes = [\"z\"]\n"
    );
    let sim = scene::build("s", &with, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
    assert_eq!(sim.system.loads.len(), 1);
    assert!(
        matches!(sim.system.loads[0], Load::Gravity { acceleration, .. } if acceleration.z == -9.81)
    );
    // open_ends on a tet tube: both end rims, inner and outer: 2 × 12 × 2.
    assert_eq!(sim.system.fixed.constrained().len(), 48);
    assert_eq!(sim.dofs(), 3 * sim.mesh.nodes().len() - 48);
}

#[test]
fn open_ends_of_a_bent_tube_and_a_triangle_tube() {
    let bent = BASE.replace("through = 1 }", "through = 2, bend_radius = 0.02 }")
        + "[[fixed]]\nselect = { open_ends = true }\n";
    let sim = scene::build("s", &bent, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
    assert_eq!(sim.system.fixed.constrained().len(), 2 * 12 * 3);
    let spec = generate::TubeSpec {
        inner_radius: 0.003,
        wall: 0.0006,
        length: 0.01,
        around: 12,
        along: 4,
        through: 1,
        bend_radius: None,
        order: 1,
    };
    let tri = Mesh::Tri(generate::tube_tri(&spec));
    let sel = vesselsim::scene::select::select(
        &vesselsim::scene::config::Select::OpenEnds(true),
        &tri,
        &[],
        1.0,
    )
    .unwrap();
    assert_eq!(sel.len(), 24);
    // A membrane needs its thickness: a clear error, not a panic.
    let e = err(&BASE.replace("tube-tet", "tube-tri"));
    assert!(
        e.contains("material.thickness") && e.contains("triangle"),
        "{e}"
    );
    let ok = BASE
        .replace("tube-tet", "tube-tri")
        .replace("density = 1060.0", "density = 1060.0\nthickness = 0.0006");
    let sim = scene::build("s", &ok, &vesselsim_io::SceneDir::new(Path::new(".")))
        .expect("membrane scene");
    assert_eq!(sim.mesh.nodes().len(), 12 * 5);
    // Options that do not fit the mesh are refused by name.
    let e = err(&BASE.replace(
        "kind = \"tensor-mass\"",
        "kind = \"tensor-mass\"\nbending = true",
    ));
    assert!(e.contains("model.bending"), "{e}");
    let e = err(&BASE.replace(
        "kind = \"tensor-mass\"",
        "kind = \"tensor-mass\"\nfrozen_matrix = true",
    ));
    assert!(e.contains("model.frozen_matrix"), "{e}");
}

#[test]
fn every_fill_ordering_gives_the_same_motion_and_a_bad_one_is_named() {
    // The 2k-node tube under pressure, direct Cholesky solve, 20 steps with
    // each ordering: the factor differs, the physics must not. The solve is
    // exact up to round-off in a system of condition ~1e4 (h²K against M),
    // so 1e-9 of the largest displacement is far above round-off and far
    // below any real difference.
    let run = |ordering: &str| {
        let text = format!(
            "[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 32, along = 22, through = 2 }}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"tensor-mass\"\n[solver]\nlinear = \"cholesky\"\nordering = \"{ordering}\"\nrayleigh_mass = 20.0\n[[fixed]]\nselect = {{ open_ends = true }}\n[[load]]\nkind = \"pressure\"\nvalue = 2.0e3\n"
        );
        run_steps("ordering.toml", &text, 20)
    };
    let (amd, xa, rest) = run("amd");
    let (nd, xn, _) = run("nested-dissection");
    let (auto, _, _) = run("auto");
    assert_eq!(amd.factor_ordering.as_deref(), Some("amd"));
    assert_eq!(nd.factor_ordering.as_deref(), Some("nested-dissection"));
    // Auto keeps the smaller factor of the two.
    assert_eq!(
        auto.factor_nnz_l,
        amd.factor_nnz_l.min(nd.factor_nnz_l),
        "auto kept {:?}",
        auto.factor_ordering
    );
    let umax = largest_gap(&xa, &rest);
    assert!(umax > 1e-6, "the tube moved: {umax}");
    let diff = largest_gap(&xa, &xn);
    assert!(
        diff <= 1e-9 * umax,
        "orderings disagree by {diff} m of {umax} m"
    );

    let e = err(&format!("{BASE}[solver]\nordering = \"metis\"\n"));
    assert!(
        e.contains("metis") && e.contains("nested-dissection"),
        "{e}"
    );
}

/// The shipped carotid surface (mm, 0.5 mm wall, E = 500 kPa), its open
/// ends clamped, under 1 kPa in the lumen: `extra` goes into `[solver]`.
fn carotid(model: &str, bending: bool, follow: bool, extra: &str) -> vesselsim::sim::Simulation {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/meshes/beamadapter_vessels");
    let text = format!(
        "[mesh]\nfile = \"carotids.stl\"\nunit = \"mm\"\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\nthickness = 0.0005\n[model]\nkind = \"{model}\"\nbending = {bending}\n[solver]\ndt = 1e-3\n{extra}\n[[fixed]]\nselect = {{ open_ends = true }}\n[[load]]\nkind = \"pressure\"\nvalue = 1.0e3\nfollow = {follow}\n"
    );
    scene::build("carotid.toml", &text, &vesselsim_io::SceneDir::new(&dir)).unwrap()
}

fn warned(sim: &vesselsim::sim::Simulation, about: &str) -> bool {
    sim.info
        .warnings
        .iter()
        .any(|w| w.contains(about) && w.contains("carotid.toml"))
}

#[test]
fn a_membrane_without_bending_is_warned_about_and_the_warning_is_true() {
    // A dead pressure, 100 steps of 1 ms with strong mass damping (near
    // static by then: with bending it settles in ~90 steps).
    let median_displacement = |bending: bool| {
        let mut sim = carotid("tensor-mass", bending, false, "rayleigh_mass = 200.0");
        let warned = warned(&sim, "model.bending = false");
        for _ in 0..100 {
            sim.step().expect("step refused");
        }
        let mut u: Vec<f64> = sim.displacements().iter().map(|v| v.norm()).collect();
        u.sort_by(|a, b| a.total_cmp(b));
        (warned, u[u.len() / 2])
    };
    let (warned_membrane, membrane) = median_displacement(false);
    let (warned_shell, shell) = median_displacement(true);
    eprintln!("median displacement: membrane {membrane:e} m, with bending {shell:e} m");
    assert!(warned_membrane && !warned_shell);
    // A carotid-sized tube (R ≈ 3.5 mm, 0.5 mm wall, E = 500 kPa) under
    // 1 kPa: ~0.05 mm of hoop stretch, plus the bending the open ends'
    // unbalanced load and the wall's own bending allow — under a
    // millimetre (0.59 mm median, measured). Without bending the same
    // load folds the surface freely: tens of millimetres.
    assert!(shell < 1.5e-3, "with bending: {shell:e} m");
    assert!(
        membrane > 20.0 * shell,
        "membrane {membrane:e} m vs shell {shell:e} m"
    );
}

#[test]
fn a_following_pressure_on_a_linear_shell_is_warned_about_and_the_warning_is_true() {
    // With hinge bending, 300 steps of 1 ms: the linear model has no
    // geometric stiffness from the wall's tension and its wrinkles grow
    // without bound under a pressure that follows the surface; StVK has it
    // and stays put.
    let run = |model: &str, follow: bool| {
        let mut sim = carotid(model, true, follow, "");
        let warned = warned(&sim, "following pressure (follow = true) on a linear");
        let mut refused = None;
        for _ in 0..300 {
            if let Err(d) = sim.step() {
                refused = Some(d);
                break;
            }
        }
        let max = sim
            .displacements()
            .iter()
            .map(|v| v.norm())
            .fold(0.0, f64::max);
        (warned, max, refused)
    };
    let (warned_linear, linear, refused_linear) = run("tensor-mass", true);
    let (warned_dead, dead, refused_dead) = run("tensor-mass", false);
    let (warned_stvk, stvk, refused_stvk) = run("tensor-mass-stvk", true);
    eprintln!("largest displacement: linear following {linear:e} m ({refused_linear:?}), linear dead {dead:e} m, StVK following {stvk:e} m");
    assert!(warned_linear && !warned_dead && !warned_stvk);
    assert!(refused_dead.is_none() && refused_stvk.is_none());
    // The guard stops the linear following load before anything overflows
    // (a node past the speed bound), and the state it leaves is the last
    // good one: finite.
    assert!(
        matches!(refused_linear, Some(Divergence::TooFast { .. })),
        "{refused_linear:?}"
    );
    assert!(linear.is_finite());
    // Bounded: a few millimetres on a 55 mm vessel (measured 2.1 mm static
    // for the dead load, 0.85 mm for StVK); unguarded, the linear
    // following load went past a metre (1e106 m measured).
    assert!(
        dead < 5e-3 && stvk < 5e-3,
        "dead {dead:e} m, StVK {stvk:e} m"
    );
}

#[test]
fn multigrid_moves_the_tube_as_the_factor_does_and_reports_its_levels() {
    // The 4.8k-node tube under pressure, 10 steps of CG to 1e-6 with each
    // preconditioner. Both stop at the same relative residual, so the
    // motions differ by what that residual leaves in each step's
    // solution: ~1e-6 of a step's change in the worst direction, summed
    // over 10 steps (measured: 4e-8 of the largest displacement). 1e-5
    // of it bounds that, and is far below a real difference (a wrong
    // coarse space or a smoother that moved a fixed node would show at
    // the 1e-2 level or above).
    let run = |preconditioner: &str| {
        let text = format!(
            "[mesh]\ngenerate = {{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 48, along = 32, through = 2 }}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"tensor-mass\"\n[solver]\npreconditioner = \"{preconditioner}\"\nrayleigh_mass = 20.0\n[[fixed]]\nselect = {{ open_ends = true }}\n[[load]]\nkind = \"pressure\"\nvalue = 2.0e3\n"
        );
        run_steps("multigrid.toml", &text, 10)
    };
    let (ch, xc, rest) = run("cholesky");
    let (mg, xm, _) = run("multigrid");
    assert_eq!(ch.preconditioner, "cholesky");
    assert_eq!(mg.preconditioner, "multigrid");
    let levels = mg.multigrid_levels.as_ref().expect("levels reported");
    assert_eq!(levels[0], [48, 32, 2], "{levels:?}");
    assert!(levels.len() >= 2, "{levels:?}");
    let complexity = mg.multigrid_operator_complexity.unwrap();
    assert!(complexity > 1.0 && complexity < 3.0, "{complexity}");
    assert!(ch.multigrid_levels.is_none());
    // Not a direct solve in disguise: it iterates, within a bound that
    // block-Jacobi (hundreds of iterations here) would break.
    assert!(
        mg.cg_iterations.mean > 1.0 && mg.cg_iterations.max <= 25,
        "{:?}",
        mg.cg_iterations
    );
    let umax = largest_gap(&xc, &rest);
    assert!(umax > 1e-6, "the tube moved: {umax}");
    let diff = largest_gap(&xc, &xm);
    eprintln!(
        "multigrid against Cholesky: {:.1e} of the largest displacement",
        diff / umax
    );
    assert!(
        diff <= 1e-5 * umax,
        "multigrid and Cholesky disagree by {diff} m of {umax} m"
    );
}

#[test]
fn multigrid_on_a_mesh_without_a_tube_grid_is_refused_by_name() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/meshes/svfsi_pipe_wall_tet");
    let text = "[mesh]\nfile = \"mesh-complete.mesh.vtu\"\nunit = \"cm\"\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"tensor-mass\"\n[solver]\npreconditioner = \"multigrid\"\n";
    let e = match scene::build("pipe.toml", text, &vesselsim_io::SceneDir::new(&dir)) {
        Ok(_) => panic!("a file mesh has no tube grid"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("pipe.toml") && e.contains("solver.preconditioner") && e.contains("tube-tet"),
        "{e}"
    );
    // A generated surface is not a wall grid either.
    let e = err(&format!(
        "{}[solver]\npreconditioner = \"multigrid\"\n",
        BASE.replace("tube-tet", "tube-tri")
            .replace("density = 1060.0", "density = 1060.0\nthickness = 0.0006")
    ));
    assert!(e.contains("solver.preconditioner"), "{e}");
    // The same tetrahedral tube generated is accepted.
    let ok = format!("{BASE}[solver]\npreconditioner = \"multigrid\"\n");
    assert!(scene::build(
        "scene.toml",
        &ok,
        &vesselsim_io::SceneDir::new(Path::new("."))
    )
    .is_ok());
}

#[test]
fn multigrid_on_a_bent_tube_in_millimetres_matches_the_factor() {
    // The grid is read in index space and its spacings off the nodes, so
    // a curved centreline and a scene in mm change nothing: the same
    // agreement as on the straight tube in m (see above for the bound).
    let run = |preconditioner: &str| {
        let text = format!(
            "[mesh]\nunit = \"mm\"\ngenerate = {{ kind = \"tube-tet\", inner_radius = 3.0, wall = 0.6, length = 30.0, around = 36, along = 30, through = 2, bend_radius = 40.0 }}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"tensor-mass\"\n[solver]\npreconditioner = \"{preconditioner}\"\nrayleigh_mass = 20.0\n[[fixed]]\nselect = {{ open_ends = true }}\n[[load]]\nkind = \"pressure\"\nvalue = 2.0e3\n"
        );
        let (report, x, rest) = run_steps("bent.toml", &text, 10);
        assert_eq!(report.preconditioner, preconditioner);
        (x, rest)
    };
    let (xc, rest) = run("cholesky");
    let (xm, _) = run("multigrid");
    let umax = largest_gap(&xc, &rest);
    assert!(umax > 1e-6, "the tube moved: {umax}");
    let diff = largest_gap(&xc, &xm);
    assert!(diff <= 1e-5 * umax, "{diff} m of {umax} m");
}

/// Issue 14: numbers that parse but cannot run are refused at build time,
/// naming the field, the value and the range (`vesselsim::limits`).
#[test]
fn numbers_outside_what_can_run_are_refused_with_field_value_and_range() {
    for (table, line, field) in [
        ("[solver]", "dt = 1e-300", "solver.dt"),
        ("[solver]", "dt = 1e6", "solver.dt"),
        (
            "[solver]",
            "max_iterations = 18446744073709551615",
            "solver.max_iterations",
        ),
        ("[solver]", "tolerance = 2.0", "solver.tolerance"),
        ("[solver]", "rayleigh_mass = 1e300", "solver.rayleigh_mass"),
    ] {
        let e = err(&format!("{BASE}{table}\n{line}\n"));
        let value = line.split(" = ").nth(1).unwrap();
        assert!(e.contains("scene.toml") && e.contains(field), "{line}: {e}");
        assert!(e.contains("expected"), "{line}: {e}");
        // The value as given (integers and floats print as written here
        // except for exponents, which Rust prints in full or as 1e300).
        let shown = value.parse::<f64>().map(|v| v.to_string()).unwrap();
        assert!(e.contains(value) || e.contains(&shown), "{line}: {e}");
    }
    let e = err(&BASE.replace("young_modulus = 5.0e5", "young_modulus = 1e300"));
    assert!(e.contains("young_modulus") && e.contains("1e12"), "{e}");
    let e = err(&format!(
        "{BASE}[[load]]\nkind = \"pressure\"\nvalue = 1e300\n"
    ));
    assert!(e.contains("load[0].value") && e.contains("Pa"), "{e}");
}

/// Simulation time is counted as steps × dt from the last change of step,
/// not summed: 200 steps of 1 ms are 0.2 s, as a report prints it (a sum
/// gives 0.20000000000000015), and a change of step carries on from there.
#[test]
fn simulation_time_is_counted_not_summed() {
    let text = "[mesh]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.02, around = 8, along = 3, through = 1 }\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"tensor-mass\"\n[solver]\ndt = 1e-3\n[[fixed]]\nselect = { open_ends = true }\n";
    let mut sim = scene::build(
        "clock.toml",
        text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    for _ in 0..200 {
        sim.step().unwrap();
    }
    assert_eq!(sim.time, 0.2);
    assert_eq!(format!("{}", sim.time), "0.2");
    sim.set_dt(5e-4).unwrap();
    for _ in 0..100 {
        sim.step().unwrap();
    }
    assert_eq!(sim.time, 0.25);
    sim.reset();
    sim.step().unwrap();
    assert_eq!(sim.time, 5e-4);
}
