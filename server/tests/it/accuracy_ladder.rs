//! Accuracy of the rest of the ladder against closed forms and against
//! FEM: the pressurised membrane tube (Laplace), mass-spring against
//! linear FEM on the same tube, and the out-of-plane stiffness that
//! SOFA's identity-for-projector choice adds to a membrane.

use std::path::Path;
use vesselsim::mesh::Mesh;
use vesselsim::physics::forcefield::{ForceField, HingeBending, TensorMassTri};
use vesselsim::physics::linalg::{BlockCsr, CgSettings};
use vesselsim::physics::load::Load;
use vesselsim::physics::statics::solve_static;
use vesselsim::physics::system::MechanicalSystem;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const CG: CgSettings = CgSettings {
    max_iterations: 20_000,
    tolerance: 1e-11,
};

fn settle(sim: &Simulation) -> Vec<Vec3> {
    let mut x = sim.state.x.clone();
    // Follower pressure: a few Newton steps (each gains ~p/E).
    // 1e-6 of the load: the clamped mass-spring tangent converges more
    // slowly where springs are compressed; displacements are then good to
    // far better than the bands asserted below.
    let r = solve_static(&sim.system, &mut x, 1e-9, 12, CG);
    assert!(r.relative_residual < 1e-6, "{r:?}");
    x
}

fn mid_radial(sim: &Simulation, x: &[Vec3], z: Real) -> Real {
    let rest = sim.mesh.nodes();
    let zs: Vec<Real> = rest.iter().map(|p| (p.z - z).abs()).collect();
    let zmin = zs.iter().copied().fold(Real::MAX, Real::min);
    let (mut s, mut n) = (0.0, 0);
    for (i, p) in rest.iter().enumerate() {
        if zs[i] <= zmin + 1e-12 {
            let r = (p.x * p.x + p.y * p.y).sqrt();
            s += (x[i] - p).dot(&Vec3::new(p.x / r, p.y / r, 0.0));
            n += 1;
        }
    }
    s / n as Real
}

fn membrane_tube(model: &str, extra_fixed: &str) -> String {
    // Linear models take the dead load of linear theory; StVK the
    // following one it is consistent with.
    let follow = model == "tensor-mass-stvk";
    format!(
        r#"
[mesh]
generate = {{ kind = "tube-tri", inner_radius = 0.0027, wall = 0.0006, length = 0.06, around = 48, along = 60 }}
[material]
young_modulus = 5.0e5
poisson_ratio = 0.0
density = 1060.0
thickness = 0.0006
[model]
kind = "{model}"
{extra_fixed}
[[load]]
kind = "pressure"
value = 500.0
follow = {follow}
"#
    )
}

#[test]
fn pressurised_membrane_tube_matches_laplace() {
    // Clamped rims, ν = 0 (so clamping the axial strain adds no hoop
    // stress; with ν the clamped value is (1 − ν²) of this): the hoop
    // strain gives u_r = p r² / (E t) at mid-length, 10 radii from the
    // rims. r = 3 mm mid-surface; 500 Pa keeps the strain at 0.3 % (linear
    // regime). The band, 1 %, covers the 48-gon's chord effect
    // (cos(π/48) ≈ 0.2 %) and the follower load's second-order term.
    let fixed = r#"
[[fixed]]
select = { open_ends = true }
"#;
    let (p, r, e, t) = (500.0, 0.003, 5.0e5, 0.0006);
    let laplace = p * r * r / (e * t);
    for model in [
        "tensor-mass",
        "fem-linear",
        "tensor-mass-stvk",
        "fem-corotational",
    ] {
        let sim = scene::build(
            model,
            &membrane_tube(model, fixed),
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .unwrap();
        let x = settle(&sim);
        let u = mid_radial(&sim, &x, 0.03);
        let err = (u - laplace).abs() / laplace;
        eprintln!(
            "Laplace {model}: u_r = {u:.6e} m, p r²/(E t) = {laplace:.6e} m, {:+.3} %",
            (u / laplace - 1.0) * 100.0
        );
        assert!(err < 0.01, "{model}: {:.3} %", err * 100.0);
    }
}

#[test]
fn mass_spring_lands_near_fem_and_the_distance_is_printed() {
    // The same clamped, pressurised tubes; the probe is the mid-length
    // radial displacement. Van Gelder's rule ignores ν, so the distance is
    // a property of the rule: measured +22.6 % (tetrahedra, ν = 0.45) and
    // −5.6 % (membrane). The bound, 25 %, keeps a margin over both.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
    let load = |name: &str| {
        let text = std::fs::read_to_string(dir.join(name))
            .unwrap()
            .replace("value = 2.0e3", "value = 2.0e3\nfollow = false");
        scene::build(name, &text, &vesselsim_io::SceneDir::new(&dir)).unwrap()
    };
    for (ms, fem, z) in [
        ("tet_mass_spring_468.toml", "tet_fem_linear_468.toml", 0.015),
        ("tri_mass_spring_252.toml", "tri_fem_linear_252.toml", 0.015),
    ] {
        let (a, b) = (load(ms), load(fem));
        let (xa, xb) = (settle(&a), settle(&b));
        let (ua, ub) = (mid_radial(&a, &xa, z), mid_radial(&b, &xb, z));
        let distance = ua / ub - 1.0;
        eprintln!(
            "mass-spring vs FEM ({ms}): {ua:.6e} m vs {ub:.6e} m: {:+.2} %",
            distance * 100.0
        );
        assert!(
            ub > 0.0 && distance.abs() < 0.25,
            "{ms}: {:+.2} %",
            distance * 100.0
        );
    }
}

#[test]
fn identity_projector_stiffens_a_point_load_on_the_membrane_tube() {
    // SOFA builds its triangular tensor-mass edge tensors with I where the
    // in-plane projector belongs. On the 252-node tube, a 10 mN inward
    // point load at mid-length: the identity variant resists it through
    // the spurious n nᵀ stiffness; the true membrane deflects far more;
    // real (hinge) bending brings it back to a physical value.
    let file =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes/tri_tensor_mass_252.toml");
    let text = std::fs::read_to_string(&file).unwrap();
    let text = &text[..text.find("[[load]]").unwrap()];
    let sim = scene::build("tube", text, &vesselsim_io::SceneDir::new(Path::new("."))).unwrap();
    let Mesh::Tri(m) = &sim.mesh else {
        panic!("triangle scene")
    };
    // The node nearest (r, 0, L/2).
    let target = Vec3::new(0.0033, 0.0, 0.015);
    let i = (0..m.nodes.len())
        .min_by(|&a, &b| {
            (m.nodes[a] - target)
                .norm()
                .total_cmp(&(m.nodes[b] - target).norm())
        })
        .unwrap();
    let ps = vesselsim::physics::material::Material {
        young_modulus: 5.0e5,
        poisson_ratio: 0.45,
        density: 1060.0,
        thickness: Some(0.0006),
    };
    let lame = ps.lame_plane_stress();
    let t = 0.0006;
    let mut pairs = m.edges();
    pairs.extend(HingeBending::extra_pairs(&m.tris));
    let pattern = BlockCsr::from_edges(m.nodes.len(), &pairs);
    let rigidity = 5.0e5 * t * t * t / (12.0 * (1.0 - 0.45 * 0.45));
    let deflect = |fields: Vec<Box<dyn ForceField>>| {
        let sys = MechanicalSystem {
            mass: sim.system.mass.clone(),
            fields,
            loads: vec![Load::Force {
                nodes: vec![i],
                per_node: Vec3::new(-0.01, 0.0, 0.0),
            }],
            load_scale: Vec::new(),
            fixed: sim.system.fixed.clone(),
            rayleigh_mass: 0.0,
            rayleigh_stiffness: 0.0,
            pattern: pattern.clone(),
            applied: vec![Vec3::zeros(); m.nodes.len()],
        };
        let mut x = m.nodes.clone();
        let r = solve_static(&sys, &mut x, 1e-10, 2, CG);
        assert!(r.relative_residual < 1e-8, "{r:?}");
        x[i].x - m.nodes[i].x
    };
    let sofa = deflect(vec![Box::new(TensorMassTri::with_identity_projector(
        &m.nodes, &m.tris, t, lame, &pattern,
    ))]);
    let membrane = deflect(vec![Box::new(TensorMassTri::new(
        &m.nodes, &m.tris, t, lame, &pattern,
    ))]);
    let shell = deflect(vec![
        Box::new(TensorMassTri::new(&m.nodes, &m.tris, t, lame, &pattern)),
        Box::new(HingeBending::new(&m.nodes, &m.tris, rigidity, &pattern)),
    ]);
    eprintln!("10 mN point load on the 252-node tube: identity (SOFA) {:.4} mm, membrane {:.4} mm, membrane + bending {:.4} mm", sofa * 1e3, membrane * 1e3, shell * 1e3);
    // The identity variant's spurious stiffness dominates: it deflects at
    // least 5× less than the true membrane; bending stiffens the membrane
    // but stays softer than the spurious term.
    assert!(sofa < 0.0 && membrane < 0.0 && shell < 0.0);
    assert!(membrane.abs() > 5.0 * sofa.abs(), "{membrane} vs {sofa}");
    assert!(shell.abs() < membrane.abs());
}
