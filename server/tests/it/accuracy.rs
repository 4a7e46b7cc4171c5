//! Accuracy against closed-form solutions: the Lamé thick-walled tube
//! under internal pressure (generated meshes with refinement, and the
//! third-party svFSI wall mesh), and Euler–Bernoulli's cantilever.

use crate::common;

use std::path::Path;
use vesselsim::mesh::Mesh;
use vesselsim::physics::constraint::FixedNodes;
use vesselsim::physics::forcefield::TensorMassTet;
use vesselsim::physics::linalg::{BlockCsr, CgSettings};
use vesselsim::physics::load::Load;
use vesselsim::physics::material::Material;
use vesselsim::physics::statics::solve_static;
use vesselsim::physics::system::MechanicalSystem;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const CG: CgSettings = CgSettings {
    max_iterations: 20_000,
    tolerance: 1e-10,
};

/// Lamé plane strain: u_r(r) = A (1 + ν) / E · ((1 − 2ν) r + b² / r).
fn lame_plane_strain(a: Real, b: Real, p: Real, e: Real, nu: Real, r: Real) -> Real {
    let big_a = p * a * a / (b * b - a * a);
    big_a * (1.0 + nu) / e * ((1.0 - 2.0 * nu) * r + b * b / r)
}

/// Mean radial displacement of the nodes at radius `r` (±`tol_r`) and
/// axial position `z` (±`tol_z`), in metres.
fn mean_radial(sim: &Simulation, x: &[Vec3], r: Real, tol_r: Real, z: Real, tol_z: Real) -> Real {
    let rest = sim.mesh.nodes();
    let (mut sum, mut n) = (0.0, 0);
    for (i, p) in rest.iter().enumerate() {
        let rr = (p.x * p.x + p.y * p.y).sqrt();
        if (rr - r).abs() <= tol_r && (p.z - z).abs() <= tol_z {
            let radial = Vec3::new(p.x / rr, p.y / rr, 0.0);
            sum += (x[i] - p).dot(&radial);
            n += 1;
        }
    }
    assert!(n > 0, "no nodes at r = {r}, z = {z}");
    sum / n as Real
}

fn static_solution(sim: &Simulation) -> Vec<Vec3> {
    let mut x = sim.state.x.clone();
    // The pressure follows the surface, which the linear tangent ignores:
    // each Newton step gains a factor ~p/E, so allow a few.
    let r = solve_static(&sim.system, &mut x, 1e-9, 8, CG);
    assert!(
        r.relative_residual < 1e-8,
        "static solve did not converge: {r:?}"
    );
    x
}

fn tube_scene(around: usize, along: usize, through: usize) -> String {
    format!(
        r#"
[mesh]
generate = {{ kind = "tube-tet", inner_radius = 0.003, wall = 0.003, length = 0.06, around = {around}, along = {along}, through = {through} }}
[material]
young_modulus = 5.0e5
poisson_ratio = 0.3
density = 1060.0
[model]
kind = "tensor-mass"
[[fixed]]
select = {{ open_ends = true }}
[[load]]
kind = "pressure"
value = 1.0e3
select = {{ cylinder = {{ point = [0, 0, 0], axis = [0, 0, 1], r_max = 0.0030001 }} }}
"#
    )
}

#[test]
fn lame_tube_matches_plane_strain_and_converges() {
    // A thick tube (b = 2a), 10 radii long, clamped at both ends: at
    // mid-length the state is plane strain. 1 kPa on 0.5 MPa keeps strains
    // at 0.1 %, where linear elasticity is the right model.
    let (a, b, p, e, nu) = (0.003, 0.006, 1.0e3, 5.0e5, 0.3);
    let exact = lame_plane_strain(a, b, p, e, nu, a);
    let mut errors = Vec::new();
    let mut sizes = Vec::new();
    for (around, along, through) in [(12, 10, 2), (24, 20, 4), (48, 40, 8)] {
        let sim = scene::build(
            "lame",
            &tube_scene(around, along, through),
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .expect("scene builds");
        let x = static_solution(&sim);
        let u = mean_radial(&sim, &x, a, 1e-9, 0.03, 1e-9);
        let err = (u - exact).abs() / exact;
        eprintln!("Lamé around={around} along={along} through={through}: u_r(a) = {u:.6e} m, exact {exact:.6e} m, error {:.3} %", err * 100.0);
        errors.push(err);
        sizes.push(1.0 / around as Real);
    }
    let order = |i: usize| (errors[i] / errors[i + 1]).ln() / (sizes[i] / sizes[i + 1]).ln();
    eprintln!("Lamé observed order: {:.2}, {:.2}", order(0), order(1));
    // The error must fall with each refinement, at a rate of at least
    // first order (linear tetrahedra and a polygonal boundary give about
    // two), and the finest mesh must be within 1 %.
    assert!(
        errors[1] < errors[0] && errors[2] < errors[1],
        "errors {errors:?}"
    );
    assert!(order(1) > 1.0, "observed order {:.2}", order(1));
    assert!(errors[2] < 0.01, "finest error {:.3} %", errors[2] * 100.0);
}

#[test]
fn lame_on_the_svfsi_wall_mesh() {
    // The third-party SimVascular wall mesh (cm; a = 1, b = 1.2, length
    // 10, 22 377 nodes / 85 220 tets), ends clamped, 1 kPa inside.
    let scene_text = r#"
[mesh]
file = "../config/meshes/svfsi_pipe_wall_tet/mesh-complete.mesh.vtu"
unit = "cm"
[material]
young_modulus = 1.0e6
poisson_ratio = 0.3
density = 1000.0
[model]
kind = "tensor-mass"
[[fixed]]
select = { open_ends = true }
[[load]]
kind = "pressure"
value = 1.0e3
select = { cylinder = { point = [0, 0, 0], axis = [0, 0, 1], r_max = 1.0001 } }
"#;
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let sim = scene::build("svfsi", scene_text, &vesselsim_io::SceneDir::new(dir))
        .expect("svFSI scene builds");
    assert!(matches!(sim.mesh, Mesh::Tet(_)));
    assert_eq!(sim.mesh.nodes().len(), 22377);
    let x = static_solution(&sim);
    let exact = lame_plane_strain(0.01, 0.012, 1.0e3, 1.0e6, 0.3, 0.01);
    // Float32 coordinates: nodes on the inner wall lie within 1e-6 cm.
    let u = mean_radial(&sim, &x, 0.01, 1e-7, 0.05, 0.005);
    let err = (u - exact).abs() / exact;
    eprintln!(
        "svFSI Lamé: u_r(a) = {u:.6e} m, exact {exact:.6e} m, error {:.3} %",
        err * 100.0
    );
    // A coarse-through-the-wall third-party mesh: 3 % (we measured the
    // error and keep a margin; a wrong sign, unit or load is off by far more).
    assert!(err < 0.03, "error {:.3} %", err * 100.0);
}

#[test]
fn cantilever_tip_deflection_matches_euler_bernoulli() {
    // A 100 × 10 × 10 mm square bar (I = h⁴/12), E = 1 MPa, ν = 0 (no
    // anticlastic coupling), clamped at x = 0, 1 mN down at the tip:
    // δ = P L³ / (3 E I) = 0.4 mm (0.4 % of L: small deflection).
    let (l, h, e, p) = (0.1, 0.01, 1.0e6, 1.0e-3);
    let mesh = common::box_tet([80, 8, 8], [l, h, h]);
    let n = mesh.nodes.len();
    let lame = Material {
        young_modulus: e,
        poisson_ratio: 0.0,
        density: 1000.0,
        thickness: None,
    }
    .lame();
    let pattern = BlockCsr::from_edges(n, &mesh.edges());
    let field = TensorMassTet::new(&mesh.nodes, &mesh.tets, lame, &pattern);
    let clamped: Vec<usize> = (0..n).filter(|&i| mesh.nodes[i].x < 1e-12).collect();
    let tip: Vec<usize> = (0..n).filter(|&i| mesh.nodes[i].x > l - 1e-12).collect();
    let mut fixed = FixedNodes::none(n);
    fixed.fix(&clamped, [true; 3]);
    let sys = MechanicalSystem {
        mass: vec![1.0; n],
        fields: vec![Box::new(field)],
        loads: vec![Load::Force {
            nodes: tip.clone(),
            per_node: Vec3::new(0.0, 0.0, -p / tip.len() as Real),
        }],
        load_scale: Vec::new(),
        fixed,
        rayleigh_mass: 0.0,
        rayleigh_stiffness: 0.0,
        pattern,
        applied: vec![Vec3::zeros(); n],
    };
    let mut x = mesh.nodes.clone();
    let r = solve_static(&sys, &mut x, 1e-9, 2, CG);
    assert!(r.relative_residual < 1e-8, "{r:?}");
    let tip_w: Real =
        tip.iter().map(|&i| x[i].z - mesh.nodes[i].z).sum::<Real>() / tip.len() as Real;
    let i_area = h.powi(4) / 12.0;
    let exact = -p * l.powi(3) / (3.0 * e * i_area);
    let err = (tip_w - exact).abs() / exact.abs();
    eprintln!(
        "cantilever: tip {tip_w:.6e} m, Euler–Bernoulli {exact:.6e} m, error {:.2} %",
        err * 100.0
    );
    // Linear tetrahedra are stiff in bending (shear locking) and
    // Timoshenko shear adds 0.6 % the other way; 8 elements through the
    // depth measured 4.6 % stiff; 6 % keeps a margin and still fails on
    // any wrong modulus, inertia or load (those are off by tens of %).
    assert!(err < 0.06, "error {:.2} %", err * 100.0);
}
