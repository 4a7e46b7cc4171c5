//! Issue 16: the tool's force spread over its contact patch
//! (`[tool] patch_radius`, collision/patch.rs). The felt compliance of a
//! point contact grows without bound as the mesh is refined; the patch's
//! converges, to scikit-fem's answer on its own meshes
//! (`tests/golden/patch_compliance_skfem.json`, re-derived by
//! `tests/python/patch_compliance.py`), and a reduced model shown on the
//! coarse mesh carries its fine model's.

use serde_json::Value;
use std::process::Command;
use vesselsim::collision::{contact_nearest, CollisionSurface};
use vesselsim::physics::contact::ContactPoint;
use vesselsim::physics::integrate::Integrator;
use vesselsim::physics::statics::{contact_compliance, contact_compliance_direct};
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

/// The patch radius of the checks: a 1 mm tip's Hertz contact radius
/// `√(Rδ)` at a quarter-millimetre dent.
const PATCH: Real = 0.0005;

fn tube(around: usize, along: usize, through: usize, order: u8) -> String {
    format!("{{ kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = {around}, along = {along}, through = {through}, order = {order} }}")
}

/// The problem of patch_compliance.py: a carotid-sized tube, ends
/// clamped, linear elasticity.
fn wall(mesh: &str) -> String {
    format!("[mesh]\ngenerate = {mesh}\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\n[model]\nkind = \"fem-linear\"\n[solver]\nlinear = \"cholesky\"\ndt = 1e-3\nrayleigh_mass = 20.0\n[[fixed]]\nselect = {{ open_ends = true }}\n")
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

/// The contact at the inner wall nearest to `p`, spread over a patch of
/// radius `a` (0: the point's barycentric spread), pushing along +x.
fn contact_at(sim: &Simulation, p: Vec3, a: Real) -> ContactPoint {
    let surface = CollisionSurface::of_mesh(&sim.mesh, 0.0);
    let mut c = contact_nearest(&surface, p, a).expect("a contact there");
    c.normal = Vec3::new(-1.0, 0.0, 0.0);
    c
}

/// `nᵀ J K⁻¹ Jᵀ n` along +x (m/N): the static compliance of the wall
/// under the contact, by a sparse Cholesky factor of the full model's
/// stiffness (the models here are linear; the factor and Newton–CG agree,
/// `direct_and_iterative_compliances_agree`).
fn static_compliance(sim: &mut Simulation, c: &ContactPoint) -> Real {
    let rest = sim.mesh.nodes().to_vec();
    contact_compliance_direct(&sim.system, &rest, c, Vec3::x())
        .unwrap_or_else(|e| panic!("the direct compliance failed: {e}"))
}

/// The factor's compliance is Newton–CG's (to 1e-12) on a small P2 tube,
/// under the patch and under a point: to 1e-9, CG's tolerance and the
/// factor's round-off.
#[test]
fn direct_and_iterative_compliances_agree() {
    let mut sim = build("small p2", &wall(&tube(12, 8, 1, 2)));
    let rest = sim.mesh.nodes().to_vec();
    for a in [PATCH, 0.0] {
        let c = contact_at(&sim, Vec3::new(0.0029, 0.0, 0.015), a);
        let direct = contact_compliance_direct(&sim.system, &rest, &c, Vec3::x()).unwrap();
        let cg = contact_compliance(&mut sim.system, &rest, &c, Vec3::x(), 1e-12)
            .unwrap_or_else(|r| panic!("the static solve did not converge: {r:?}"));
        assert!(
            ((direct - cg) / cg).abs() < 1e-9 && cg > 0.0,
            "patch {a}: direct {direct:e} against CG {cg:e} m/N"
        );
    }
}

/// The reduced model's static compliance under a contact on its coarse
/// mesh: the modes' `Σ (n·JΨᵢ)² / λᵢ` plus the residual dent the step
/// puts in series with the penalty.
fn reduced_compliance(sim: &Simulation, c: &ContactPoint) -> Real {
    let Integrator::Modal(m) = &sim.integrator else {
        panic!("not reduced")
    };
    let model = m.model();
    let nc = sim.mesh.nodes().len();
    let modal: Real = (0..model.rank())
        .map(|i| {
            let col = &model.coarse[i * 3 * nc..(i + 1) * 3 * nc];
            let g: Real = (0..c.count)
                .map(|k| col[3 * c.nodes[k] as usize] * c.weights[k])
                .sum();
            g * g / model.eigenvalues[i]
        })
        .sum();
    modal + m.dent_along(c)
}

/// The reference of `tests/golden/patch_compliance_skfem.json`, checked
/// to be what scikit-fem computes: its coarsest level is recomputed here
/// (2 s) and must agree to 1e-9 (round-off of the sparse solve).
fn scikit_fem_reference() -> Real {
    let root = vesselsim_tests::workspace_root();
    let golden: Value = serde_json::from_str(
        &std::fs::read_to_string(root.join("tests/golden/patch_compliance_skfem.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(golden["patch_radius_m"].as_f64(), Some(PATCH));
    let out = Command::new("python3")
        .arg(root.join("tests/python/patch_compliance.py"))
        .args(["--radius", &PATCH.to_string(), "--levels", "1"])
        .output()
        .expect("python3 runs");
    assert!(
        out.status.success(),
        "patch_compliance.py: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let now: Value = serde_json::from_slice(&out.stdout).unwrap();
    let level = |v: &Value| v["meshes"][0]["compliance_m_per_n"].as_f64().unwrap();
    let (stored, recomputed) = (level(&golden), level(&now));
    assert!(
        ((stored - recomputed) / stored).abs() < 1e-9,
        "the golden file is not scikit-fem's answer: {stored} stored, {recomputed} now"
    );
    golden["extrapolated_m_per_n"].as_f64().unwrap()
}

/// Our quadratic tetrahedra under the patch feel the wall scikit-fem
/// feels: the P2 36×24×2 tube (17.6k nodes, the shipped reduced scene's
/// fine model) within 2 % of scikit-fem's mesh-converged compliance
/// (measured +0.75 %). The point contact on the same mesh has no such
/// limit: its compliance grows with every refinement (27.2, 33.6 and
/// 36.5 mm/N at 2.7k, 17.6k and 55k nodes, measured) and is asserted
/// here to exceed the patch's by more than the tolerance.
#[test]
fn under_the_patch_quadratic_tetrahedra_feel_the_wall_scikit_fem_feels() {
    let reference = scikit_fem_reference();
    let mut sim = build("p2", &wall(&tube(36, 24, 2, 2)));
    let q = Vec3::new(0.0029, 0.0, 0.015);
    let patch = contact_at(&sim, q, PATCH);
    let point = contact_at(&sim, q, 0.0);
    let c = static_compliance(&mut sim, &patch);
    let rel = (c - reference) / reference;
    assert!(
        rel.abs() < 0.02,
        "patch: {c:e} m/N against scikit-fem's {reference:e}: {rel:+.4}"
    );
    let c_point = static_compliance(&mut sim, &point);
    assert!(
        c_point > 1.05 * c,
        "the point contact is as compliant as the patch: {c_point:e} against {c:e} m/N"
    );
}

/// A reduced model shown on the coarse 468-node tube, its fine model a
/// P1 tube fine enough along its axis to resolve a 1 mm patch, feels
/// under a patch contact the compliance of its fine model under the same
/// patch. At a coarse node the coarse patch is that node, and the fine
/// patch's residual makes the two equal (measured 9e-5; 1e-3 asserted,
/// which the modes read at the node without the patch's own residual
/// fail by 2 %).
/// Between nodes the compliance is the nodes' interpolated
/// (`ModalEuler::dent_along`): measured within 1.3 % over half a cell
/// along; 3 % asserted, which the dent interpolated without the basis'
/// share (7 % low, measured) or the point dent instead of the patch's
/// fail.
#[test]
fn on_the_coarse_mesh_the_reduced_model_feels_its_fine_models_patch() {
    let a = 0.001;
    let fine_mesh = tube(36, 48, 2, 1);
    let text = format!(
        "{}\n[tool]\nshape = \"sphere\"\nradius = 0.001\nstiffness = 2000.0\npatch_radius = {a}\n[reduced]\nmodes = 48\n[reduced.fine]\ngenerate = {fine_mesh}\n",
        wall(&tube(18, 12, 1, 1))
    );
    let reduced = build("reduced", &text);
    let mut fine = build("fine", &wall(&fine_mesh));
    // From a coarse node (z = 15 mm, angle 0) across a cell along.
    for (k, z) in [0.015, 0.0155, 0.016, 0.0165, 0.017]
        .into_iter()
        .enumerate()
    {
        let q = Vec3::new(0.0029, 0.0, z);
        let cr = reduced_compliance(&reduced, &contact_at(&reduced, q, a));
        let on_fine = contact_at(&fine, q, a);
        let cf = static_compliance(&mut fine, &on_fine);
        let rel = (cr - cf) / cf;
        let tolerance = if k == 0 { 1e-3 } else { 0.03 };
        assert!(
            rel.abs() < tolerance,
            "z = {z}: reduced {cr:e} m/N against the fine model's {cf:e}: {rel:+.4}"
        );
    }
}
