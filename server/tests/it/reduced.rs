//! Issue 16, part 2: the reduced model of a fine mesh, stepped on a coarse
//! one. Checked against the fine model it reduces (run in full, its
//! displacement read at the same points) and against Lamé's thick tube
//! (analytic, independent of all our code).

use vesselsim::collision::BarycentricMapping;
use vesselsim::mesh::Mesh;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const INDENT_COMMON: &str = "[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.3\ndensity = 1060.0\n\n[model]\nkind = \"fem-linear\"\n\n[solver]\nlinear = \"cholesky\"\ndt = 1e-3\nrayleigh_mass = 20.0\n\n[[fixed]]\nselect = { open_ends = true }\n\n[[load]]\nkind = \"force\"\nvalue = [-0.05, 0.0, 0.0]\nselect = { sphere = { center = [0.0036, 0.0, 0.015], radius = 0.0012 } }\n";

/// The indentation problem's load, as `INDENT_COMMON` writes it.
const INDENT_LOAD: &str = "[[load]]\nkind = \"force\"\nvalue = [-0.05, 0.0, 0.0]\nselect = { sphere = { center = [0.0036, 0.0, 0.015], radius = 0.0012 } }\n";

/// A 1 mm catheter tip, 2 N/mm penalty, as the shipped tool scene's.
const TOOL: &str = "\n[tool]\nshape = \"sphere\"\nradius = 0.001\nstiffness = 2000.0\n";

/// A scene text without the indentation load (the tool loads it).
fn without_load(text: String) -> String {
    assert!(
        text.contains(INDENT_LOAD),
        "the load to remove is not there"
    );
    text.replace(INDENT_LOAD, "")
}

fn tube(around: usize, along: usize, through: usize, order: u8) -> String {
    format!("{{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = {around}, along = {along}, through = {through}, order = {order} }}")
}

fn indent_reduced(modes: usize, fine: &str) -> String {
    format!(
        "[mesh]\ngenerate = {}\n\n{INDENT_COMMON}\n[reduced]\nmodes = {modes}\n[reduced.fine]\ngenerate = {fine}\n",
        tube(18, 12, 1, 1)
    )
}

fn indent_full(mesh: &str) -> String {
    format!("[mesh]\ngenerate = {mesh}\n\n{INDENT_COMMON}")
}

fn build(name: &str, text: &str) -> Simulation {
    let mut sim = scene::build(
        name,
        text,
        &vesselsim_io::SceneDir::new(std::path::Path::new(".")),
    )
    .unwrap_or_else(|e| panic!("{name}: {e}"));
    sim.prepare();
    sim
}

/// The mean displacement of `points` (rest positions) under `sim`'s field.
fn mean_at(sim: &Simulation, map: &BarycentricMapping) -> Vec3 {
    let mut sum = Vec3::zeros();
    for i in 0..map.len() {
        let mut u = Vec3::zeros();
        for (n, w) in map.entries(i) {
            let n = n as usize;
            u += (sim.state.x[n] - sim.mesh.nodes()[n]) * w;
        }
        sum += u;
    }
    sum / map.len() as Real
}

fn probe_points(sim: &Simulation) -> Vec<Vec3> {
    sim.mesh
        .nodes()
        .iter()
        .filter(|q| (*q - Vec3::new(0.0036, 0.0, 0.015)).norm() < 0.0012)
        .copied()
        .collect()
}

/// RMS over 50 ms of the distance between the two histories, relative to
/// the fine model's largest.
fn history_error(a: &[Vec3], b: &[Vec3]) -> Real {
    let scale = b.iter().map(|u| u.norm()).fold(0.0, Real::max);
    let sum: Real = a.iter().zip(b).map(|(x, y)| (x - y).norm_squared()).sum();
    (sum / a.len() as Real).sqrt() / scale
}

#[test]
fn the_reduced_model_follows_the_fine_model_it_reduces() {
    let fine_mesh = tube(36, 24, 2, 1);
    let mut fine = build("fine", &indent_full(&fine_mesh));
    let mut reduced = build("reduced", &indent_reduced(40, &fine_mesh));
    let points = probe_points(&reduced);
    let Mesh::Tet(fm) = &fine.mesh else {
        unreachable!()
    };
    let on_fine = BarycentricMapping::onto_tets(&points, fm);
    let on_coarse = BarycentricMapping::onto_tets(&points, {
        let Mesh::Tet(cm) = &reduced.mesh else {
            unreachable!()
        };
        cm
    });
    let (mut hf, mut hr) = (Vec::new(), Vec::new());
    for _ in 0..50 {
        fine.step().unwrap();
        hf.push(mean_at(&fine, &on_fine));
        reduced.step().unwrap();
        hr.push(mean_at(&reduced, &on_coarse));
    }
    // The load's static shape is in the basis, and at 1 ms the modes above
    // the 40 kept answer it almost quasi-statically (h²λ ≫ 1), which that
    // shape holds: measured 1.5e-5 relative RMS over the history (the
    // first steps' transient in those modes), the end state to 1e-13.
    // 1e-4 fails at once if a mode, the load's projection or the
    // interpolation is wrong (each moves it to percents).
    let e = history_error(&hr, &hf);
    assert!(e < 1e-4, "reduced against fine: {e:e} (relative RMS)");
    assert!(
        hf[49].norm() > 1e-4,
        "the load moved the wall: {:?}",
        hf[49]
    );
}

/// The pressurised thick tube (the sweep's pressure problem: 3 mm lumen,
/// 3 mm wall, 60 mm long, ends clamped, 1 kPa), reduced from quadratic
/// tetrahedra and shown on a coarse linear mesh, settles to Lamé's
/// plane-strain radial displacement at the lumen, mid-length, within 2 %
/// (the pressure target; the clamped ends are ten radii away, and
/// the fine P2 mesh's own error is well under it).
#[test]
fn the_reduced_tube_settles_to_lames_thick_tube() {
    let text = "[mesh]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.003, length = 0.06, around = 12, along = 10, through = 2 }\n\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.3\ndensity = 1060.0\n\n[model]\nkind = \"fem-linear\"\n\n[solver]\ndt = 1e-3\nrayleigh_mass = 100.0\n\n[[fixed]]\nselect = { open_ends = true }\n\n[[load]]\nkind = \"pressure\"\nvalue = 1.0e3\nfollow = false\nselect = { cylinder = { point = [0, 0, 0], axis = [0, 0, 1], r_max = 0.0030001 } }\n\n[reduced]\nmodes = 24\n[reduced.fine]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.003, length = 0.06, around = 16, along = 12, through = 2, order = 2 }\n";
    let mut sim = build("lame", text);
    for _ in 0..2000 {
        sim.step().unwrap();
    }
    assert!(
        sim.max_speed() < 1e-9,
        "not settled: {} m/s",
        sim.max_speed()
    );
    let probe: Vec<usize> = (0..sim.mesh.nodes().len())
        .filter(|&i| {
            let q = sim.mesh.nodes()[i];
            ((q.x * q.x + q.y * q.y).sqrt() - 0.003).abs() < 1e-9 && (q.z - 0.03).abs() < 1e-9
        })
        .collect();
    assert!(!probe.is_empty());
    let radial = probe
        .iter()
        .map(|&i| {
            let q = sim.mesh.nodes()[i];
            (sim.state.x[i] - q).dot(&Vec3::new(q.x, q.y, 0.0).normalize())
        })
        .sum::<Real>()
        / probe.len() as Real;
    let (a, b, p, e, nu) = (0.003, 0.006, 1.0e3, 5.0e5, 0.3);
    let lame = p * a * a / (b * b - a * a) * (1.0 + nu) / e * ((1.0 - 2.0 * nu) * a + b * b / a);
    let err = (radial - lame).abs() / lame;
    assert!(
        err < 0.02,
        "radial {radial:e} m vs Lamé {lame:e} m: {err:.4}"
    );
}

/// The energy a reduced scene reports is the fine model's in the basis,
/// `½ qᵀ Λ q` (before, the emptied coarse system reported zero): settled
/// under a dead load, where `λᵢ qᵢ = gᵢ`, it is half the load's work
/// `½ Σ gᵢ² / λᵢ` (Clapeyron).
#[test]
fn a_settled_reduced_scene_reports_the_fine_models_elastic_energy() {
    let fine_mesh = tube(24, 16, 2, 1);
    let mut sim = build("energy", &indent_reduced(20, &fine_mesh));
    for _ in 0..3000 {
        sim.step().unwrap();
    }
    let vesselsim::physics::integrate::Integrator::Modal(m) = &sim.integrator else {
        panic!("not a reduced scene: {}", sim.info.integrator)
    };
    let model = m.model();
    let x = sim.displacements();
    let work: Real = model
        .load
        .iter()
        .zip(&model.eigenvalues)
        .map(|(g, l)| g * g / l)
        .sum();
    let e = sim.elastic_energy();
    assert!(e > 0.0 && x.iter().any(|u| u.norm() > 0.0));
    // Settled to 1e-6 (3 s at α = 20/s damps the slowest mode by e⁻⁶⁰).
    assert!(
        (e - 0.5 * work).abs() <= 1e-6 * e,
        "energy {e:e} J vs half the load's work {:e} J",
        0.5 * work
    );
}

/// With the tool's nodes' residual compliance, the reduced model's
/// static compliance at a touchable node is the fine model's, whatever
/// the number of modes: `Ψⱼ Λ⁻¹ Ψⱼᵀ + Rⱼⱼ = Pⱼ K⁻¹ Pⱼᵀ`. The fine side is
/// solved here apart, by CG to 1e-12 on the fine model's own scene;
/// 1e-6 relative leaves that solve's error and nothing else. Without the
/// residual the basis alone is tens of percent too stiff (asserted too),
/// which is what the tool felt before it.
#[test]
fn at_a_touchable_node_the_reduced_compliance_is_the_fine_models() {
    let fine_mesh = tube(36, 24, 2, 1);
    let reduced = build(
        "reduced-tool",
        &(without_load(indent_reduced(20, &fine_mesh)) + TOOL),
    );
    let mut fine = build("fine", &without_load(indent_full(&fine_mesh)));
    let vesselsim::physics::integrate::Integrator::Modal(m) = &reduced.integrator else {
        panic!("not reduced")
    };
    let model = m.model();
    let nc = reduced.mesh.nodes().len();
    // The touchable node nearest the lumen at mid-length, facing +x.
    let target = Vec3::new(0.003, 0.0, 0.015);
    let (t, &j) = model
        .touchable
        .iter()
        .enumerate()
        .min_by(|a, b| {
            let d = |j: u32| (reduced.mesh.nodes()[j as usize] - target).norm();
            d(*a.1).total_cmp(&d(*b.1))
        })
        .unwrap();
    let j = j as usize;
    let f = Vec3::new(0.01, 0.0, 0.0);
    let t3 = 3 * model.touchable.len();
    let (mut modal, mut with_residual) = (Vec3::zeros(), Vec3::zeros());
    for a in 0..3 {
        for b in 0..3 {
            let psi = |i: usize, c: usize| model.coarse[i * 3 * nc + 3 * j + c];
            let g: Real = (0..model.rank())
                .map(|i| psi(i, a) * psi(i, b) / model.eigenvalues[i])
                .sum();
            modal[a] += g * f[b];
            with_residual[a] += (g + model.residual[(3 * t + a) * t3 + 3 * t + b]) * f[b];
        }
    }
    // The fine model's static answer to the same force, spread on its
    // nodes by the shape functions at the coarse node.
    let Mesh::Tet(fm) = &fine.mesh else {
        unreachable!()
    };
    let at = BarycentricMapping::onto_tets(&[reduced.mesh.nodes()[j]], fm);
    for (n, w) in at.entries(0) {
        fine.system.applied[n as usize] += f * w;
    }
    let mut x = fine.mesh.nodes().to_vec();
    let r = vesselsim::physics::statics::solve_static(
        &fine.system,
        &mut x,
        1e-12,
        3,
        vesselsim::physics::linalg::CgSettings {
            max_iterations: 50_000,
            tolerance: 1e-13,
        },
    );
    assert!(r.relative_residual < 1e-10, "{r:?}");
    let u_fine: Vec3 = at
        .entries(0)
        .map(|(n, w)| (x[n as usize] - fine.mesh.nodes()[n as usize]) * w)
        .sum();
    let rel = |u: Vec3| (u - u_fine).norm() / u_fine.norm();
    assert!(
        rel(with_residual) < 1e-6,
        "with the residual: {with_residual:?} vs fine {u_fine:?}"
    );
    assert!(
        rel(modal) > 0.1,
        "the basis alone already holds the dent? {modal:?} vs {u_fine:?}"
    );
}

/// End to end through the contact path: the reduced model stepped on
/// the fine model's own mesh, the tool pushed 0.1 mm into the lumen wall
/// and held, feels the force the full model feels. The dent under the
/// tool is the residual compliance in series with the penalty, shared
/// among the contacts around one node; without the sharing it was 17 %
/// too stiff (measured), without the residual altogether far more.
/// Measured 1.0 %; 3 % because the two detect different contact sets
/// (the reduced surface does not show the dent: 2 contacts against 4).
#[test]
fn held_in_the_wall_the_reduced_model_feels_the_full_models_force() {
    let mesh = tube(36, 24, 2, 1);
    let reduced_text =
        without_load(indent_reduced(48, &mesh)).replace(&tube(18, 12, 1, 1), &mesh) + TOOL;
    let full_text = without_load(indent_full(&mesh)) + TOOL;
    let held = |name: &str, text: &str| {
        let mut sim = build(name, text);
        for k in 0..=400 {
            let x = 0.0021 * (k as Real / 200.0).min(1.0);
            sim.set_tool_pose([x, 0.0, 0.015], [1.0, 0.0, 0.0, 0.0]);
            sim.step().unwrap();
        }
        assert!(sim.max_speed() < 1e-6, "{name}: not held still");
        (sim.tool_sample().force, sim.tool_sample().depth)
    };
    let ((fr, dr), (ff, df)) = (held("reduced", &reduced_text), held("full", &full_text));
    // The depth reported is the penetration into the dented wall (the
    // penalty's compression), as the full model's is: within a factor of
    // two of it. Into the displayed surface it was ten times deeper.
    assert!(
        dr > 0.5 * df && dr < 2.0 * df,
        "depth {dr:e} m against {df:e} m"
    );
    assert!(ff.norm() > 1e-3, "the full model felt {ff:?}");
    let rel = (fr - ff).norm() / ff.norm();
    assert!(
        rel < 0.03,
        "reduced {fr:?} N against full {ff:?} N: {rel:.4}"
    );
}

/// A `[reduced]` section that cannot be built is refused with the scene,
/// the field and what was expected, before any offline work is kept.
#[test]
fn bad_reduced_sections_are_refused_with_the_field_named() {
    let fine = tube(24, 16, 2, 1);
    let cases = [
        (
            indent_reduced(0, &fine),
            "reduced",
            "modes = 0",
        ),
        (
            indent_reduced(20, &fine).replace("kind = \"fem-linear\"", "kind = \"fem-corotational\""),
            "model.kind",
            "corotation has no exact projection",
        ),
        (
            indent_reduced(20, &fine).replace(
                "[reduced.fine]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03",
                "[reduced.fine]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.0032, wall = 0.0006, length = 0.03",
            ),
            "reduced.fine",
            "outside the fine mesh",
        ),
        (
            indent_reduced(20, &fine).replace("modes = 20", "modes = 20\nderivatives = 3"),
            "reduced.derivatives",
            "model.kind = \"fem-stvk\"",
        ),
        (
            indent_reduced(20, &fine).replace("modes = 20", "modes = 20\nsnapshots = [1.0]"),
            "reduced.snapshots",
            "model.kind = \"fem-stvk\"",
        ),
        (
            indent_reduced(20, &fine)
                .replace("kind = \"fem-linear\"", "kind = \"fem-stvk\"")
                .replace("modes = 20", "modes = 20\nsnapshots = [1.0, 0.5]"),
            "reduced.snapshots",
            "ascending multiples",
        ),
        (
            indent_reduced(20, &fine).replace("modes = 20", "modes = 20\nmode = 3"),
            "unknown field",
            "mode",
        ),
        (
            indent_reduced(20, &fine).replace("dt = 1e-3", "dt = 1e-3\nintegrator = \"explicit-euler\""),
            "solver.integrator",
            "expected \"implicit-euler\"",
        ),
        (
            indent_reduced(20, &fine).replace(
                "[[load]]\nkind = \"force\"\nvalue = [-0.05, 0.0, 0.0]\nselect = { sphere = { center = [0.0036, 0.0, 0.015], radius = 0.0012 } }",
                "[[load]]\nkind = \"pressure\"\nvalue = 1e3\nfollow = true",
            ),
            "load[0].follow",
            "dead load",
        ),
    ];
    for (text, field, what) in cases {
        let err = match scene::build(
            "bad.toml",
            &text,
            &vesselsim_io::SceneDir::new(std::path::Path::new(".")),
        ) {
            Ok(_) => panic!("{field}: accepted"),
            Err(e) => e.to_string(),
        };
        assert!(
            err.starts_with("bad.toml") && err.contains(field) && err.contains(what),
            "{field}: {err}"
        );
    }
}

/// A step the guard refuses leaves the reduced model where it was (its
/// modal state too, not only the coarse nodes), and a reset goes back to
/// rest: after either, the run continues bit for bit as a run that never
/// had them.
#[test]
fn a_refused_step_and_a_reset_leave_no_trace_in_the_reduced_model() {
    let text = indent_reduced(20, &tube(24, 16, 2, 1));
    let mut clean = build("clean", &text);
    let mut tried = build("tried", &text);
    for _ in 0..10 {
        clean.step().unwrap();
        tried.step().unwrap();
    }
    // A speed limit the next step's push exceeds: refused, then lifted.
    let speed = tried.max_speed();
    tried.set_guard(vesselsim::guard::GuardSettings {
        max_speed: speed * 1e-3,
        check_inversion: true,
    });
    assert!(tried.step().is_err(), "the guard let a step through");
    assert_eq!(
        tried.state.x, clean.state.x,
        "a refused step moved the nodes"
    );
    tried.set_guard(vesselsim::guard::GuardSettings::default());
    for _ in 0..10 {
        clean.step().unwrap();
        tried.step().unwrap();
    }
    assert_eq!(
        tried.state.x, clean.state.x,
        "the refused step left a trace"
    );
    assert_eq!(tried.state.v, clean.state.v);
    // Back to rest, then the same first steps as a fresh scene.
    let mut fresh = build("fresh", &text);
    tried.reset();
    assert_eq!(tried.elastic_energy(), 0.0);
    for _ in 0..10 {
        fresh.step().unwrap();
        tried.step().unwrap();
    }
    assert_eq!(tried.state.x, fresh.state.x, "a reset left a trace");
}

/// Each load keeps its own waveform in the reduced model: the indentation
/// force ramped in by a waveform file and a lumen pressure pulsed at
/// 600 beats/min act together, and the reduced model follows the fine
/// model it reduces through both (each load's static shape is in the
/// basis, so any mix of their scales is; what is left is the modes' lag).
#[test]
fn each_load_keeps_its_waveform_in_the_reduced_model() {
    let dir = std::env::temp_dir().join(format!("vesselsim-reduced-wave-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(
        dir.join("ramp.csv"),
        "# the force: off for 20 ms, on over 30 ms, then held\nt,factor\n0,0\n0.02,0\n0.05,1\n10,1\n",
    )
    .unwrap();
    let loads = "[[load]]\nkind = \"force\"\nvalue = [-0.05, 0.0, 0.0]\nselect = { sphere = { center = [0.0036, 0.0, 0.015], radius = 0.0012 } }\nwaveform = { file = \"ramp.csv\" }\n\n[[load]]\nkind = \"pressure\"\nselect = { cylinder = { point = [0, 0, 0], axis = [0, 0, 1], r_max = 0.0030001 } }\nwaveform = { pulse = { diastolic = 500.0, systolic = 2000.0, heart_rate = 600 } }\n";
    let with_waves = |text: String| text.replace(INDENT_LOAD, loads);
    let fine_mesh = tube(36, 24, 2, 1);
    let build_in = |name: &str, text: &str| {
        let mut s = scene::build(name, text, &vesselsim_io::SceneDir::new(&dir))
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        s.prepare();
        s
    };
    let mut fine = build_in("fine", &with_waves(indent_full(&fine_mesh)));
    let mut reduced = build_in("reduced", &with_waves(indent_reduced(40, &fine_mesh)));
    let points = probe_points(&reduced);
    let (Mesh::Tet(fm), Mesh::Tet(cm)) = (&fine.mesh, &reduced.mesh) else {
        unreachable!()
    };
    let on_fine = BarycentricMapping::onto_tets(&points, fm);
    let on_coarse = BarycentricMapping::onto_tets(&points, cm);
    let (mut hf, mut hr) = (Vec::new(), Vec::new());
    for _ in 0..200 {
        fine.step().unwrap();
        hf.push(mean_at(&fine, &on_fine));
        reduced.step().unwrap();
        hr.push(mean_at(&reduced, &on_coarse));
    }
    // The force is off for 20 ms: what moved the wall then is the pulse.
    let (before, after) = (hf[15].norm(), hf[199].norm());
    assert!(
        before > 0.0 && after > 3.0 * before,
        "{before} then {after}"
    );
    // Measured 2.8e-7 relative RMS; a load at the wrong scale (the force
    // on from the start, or the pulse held) is off by tens of percent.
    let e = history_error(&hr, &hf);
    assert!(e < 1e-5, "reduced against fine: {e:e} (relative RMS)");
}
