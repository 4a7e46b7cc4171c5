//! The rest of the model ladder, checked like the tetrahedral core:
//! membrane tensor-mass, membrane linear FEM and StVK, hinge bending,
//! mass-spring (tetrahedra and triangles) and corotational FEM — forces
//! against finite differences of the energy, stiffness against finite
//! differences of the forces, rigid motions, ghost forces, and the
//! clamped mass-spring tangent.

use crate::common;

use common::*;
use vesselsim::mesh::TriMesh;
use vesselsim::physics::forcefield::{
    FemCorotationalTet, FemCorotationalTri, FemLinearTri, ForceField, HingeBending, MassSpring,
    StvkTri, TensorMassTri,
};
use vesselsim::physics::linalg::BlockCsr;
use vesselsim::physics::material::{Lame, Material};
use vesselsim::{Real, Vec3};

const E: Real = 5.0e5;
const T: Real = 6e-4;

fn material(nu: Real) -> Material {
    Material {
        young_modulus: E,
        poisson_ratio: nu,
        density: 1060.0,
        thickness: Some(T),
    }
}

fn tri_pattern(m: &TriMesh, bending: bool) -> BlockCsr {
    let mut pairs = m.edges();
    if bending {
        pairs.extend(HingeBending::extra_pairs(&m.tris));
    }
    BlockCsr::from_edges(m.nodes.len(), &pairs)
}

fn tri_fields(m: &TriMesh, nu: Real, p: &BlockCsr) -> Vec<Box<dyn ForceField>> {
    let ps: Lame = material(nu).lame_plane_stress();
    let d = E * T.powi(3) / (12.0 * (1.0 - nu * nu));
    vec![
        Box::new(TensorMassTri::new(&m.nodes, &m.tris, T, ps, p)),
        Box::new(FemLinearTri::new(&m.nodes, &m.tris, T, ps, p)),
        Box::new(StvkTri::new(&m.nodes, &m.tris, T, ps, p)),
        Box::new(MassSpring::tri(&m.nodes, &m.tris, E, T, p)),
        Box::new(HingeBending::new(&m.nodes, &m.tris, d, p)),
        Box::new(FemCorotationalTri::new(&m.nodes, &m.tris, T, ps, p, false)),
    ]
}

/// Rest scaled by 1.05 about the centroid plus a random 1 % of the cell:
/// every spring stretched, so the mass-spring tangent is exact there.
fn stretched(nodes: &[Vec3], seed: u64, cell: Real) -> Vec<Vec3> {
    let c: Vec3 = nodes.iter().sum::<Vec3>() / nodes.len() as Real;
    let mut rng = Rng::new(seed);
    nodes
        .iter()
        .map(|p| c + (p - c) * 1.05 + rng.vec3() * (0.01 * cell))
        .collect()
}

/// A flat `lx × ly` strip of `nx × ny` quads with alternating diagonals.
fn strip(nx: usize, ny: usize, lx: Real, ly: Real) -> TriMesh {
    let idx = |i: usize, j: usize| j * (nx + 1) + i;
    let mut nodes = Vec::new();
    for j in 0..=ny {
        for i in 0..=nx {
            nodes.push(Vec3::new(
                lx * i as Real / nx as Real,
                ly * j as Real / ny as Real,
                0.0,
            ));
        }
    }
    let mut tris = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1));
            if (i + j) % 2 == 0 {
                tris.push([a, b, c]);
                tris.push([a, c, d]);
            } else {
                tris.push([a, b, d]);
                tris.push([b, c, d]);
            }
        }
    }
    TriMesh::new(nodes, tris)
}

#[test]
fn membrane_and_bending_forces_are_energy_gradients() {
    // Tolerance 1e-6: see common::gradient_error (Richardson central
    // differences; truncation ~1e-12, round-off ~1e-10).
    for (seed, nu) in [(1, 0.3), (2, 0.45)] {
        let m = perturbed_tri_tube(seed, 0.1);
        let p = tri_pattern(&m, true);
        let x = stretched(&m.nodes, seed + 5, 2.4e-3);
        let mut rng = Rng::new(seed + 9);
        for ff in tri_fields(&m, nu, &p) {
            for _ in 0..2 {
                let d: Vec<Vec3> = x.iter().map(|_| rng.vec3() * 2.4e-3).collect();
                let e = gradient_error(ff.as_ref(), &x, &d);
                assert!(e < 1e-6, "{} ν={nu}: gradient error {e:e}", ff.name());
                let s = stiffness_error(ff.as_ref(), &p, &x, &d);
                assert!(s < 1e-6, "{} ν={nu}: stiffness error {s:e}", ff.name());
            }
        }
    }
}

#[test]
fn tet_mass_spring_and_corotational_match_finite_differences() {
    let m = perturbed_tube(3, 0.2);
    let p = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let lame = material(0.45).lame();
    let fields: Vec<Box<dyn ForceField>> = vec![
        Box::new(MassSpring::tet(&m.nodes, &m.tets, E, &p)),
        Box::new(FemCorotationalTet::new(&m.nodes, &m.tets, lame, &p, false)),
    ];
    let r = rotation(Vec3::new(0.2, 1.0, -0.4), 0.6);
    let mut rng = Rng::new(4);
    for ff in &fields {
        // Stretched, and stretched-then-rotated (corotational must follow).
        let s = stretched(&m.nodes, 5, 4e-4);
        for x in [s.clone(), s.iter().map(|q| r * q).collect::<Vec<_>>()] {
            let d: Vec<Vec3> = x.iter().map(|_| rng.vec3() * 4e-4).collect();
            let e = gradient_error(ff.as_ref(), &x, &d);
            assert!(e < 1e-6, "{}: gradient error {e:e}", ff.name());
            let st = stiffness_error(ff.as_ref(), &p, &x, &d);
            assert!(st < 1e-6, "{}: stiffness error {st:e}", ff.name());
        }
    }
}

#[test]
fn rigid_rotation_costs_nothing_for_the_invariant_models() {
    let r = rotation(Vec3::new(-0.5, 0.3, 1.0), 1.1);
    let t = Vec3::new(0.003, -0.001, 0.02);
    // Reference scale: forces of a 1 % stretch.
    let tet = perturbed_tube(6, 0.2);
    let pt = BlockCsr::from_edges(tet.nodes.len(), &tet.edges());
    let lame = material(0.45).lame();
    let rotated: Vec<Vec3> = tet.nodes.iter().map(|q| r * q + t).collect();
    let tet_fields: Vec<Box<dyn ForceField>> = vec![
        Box::new(MassSpring::tet(&tet.nodes, &tet.tets, E, &pt)),
        Box::new(FemCorotationalTet::new(
            &tet.nodes, &tet.tets, lame, &pt, false,
        )),
    ];
    for ff in &tet_fields {
        let scale = norm(&force(ff.as_ref(), &stretched(&tet.nodes, 7, 4e-4)));
        let f = norm(&force(ff.as_ref(), &rotated));
        // Round-off of f64 on forces built from ~1e4 N/m × 1e-2 m terms.
        assert!(
            f < 1e-8 * scale,
            "{}: {f:e} under rotation vs {scale:e}",
            ff.name()
        );
    }
    let tri = perturbed_tri_tube(8, 0.1);
    let p = tri_pattern(&tri, true);
    let rotated: Vec<Vec3> = tri.nodes.iter().map(|q| r * q + t).collect();
    let fields = tri_fields(&tri, 0.45, &p);
    for ff in &fields {
        let scale = norm(&force(ff.as_ref(), &stretched(&tri.nodes, 9, 2.4e-3)));
        let f = norm(&force(ff.as_ref(), &rotated));
        match ff.name() {
            "tensor-mass-stvk" | "mass-spring" | "fem-corotational" => {
                assert!(
                    f < 1e-8 * scale,
                    "{}: {f:e} under rotation vs {scale:e}",
                    ff.name()
                )
            }
            // Linear membrane and linearised bending: the documented ghost
            // force of a 1.1 rad rotation is as large as real loads.
            _ => assert!(
                f > 0.1 * scale,
                "{}: expected a ghost force, got {f:e} vs {scale:e}",
                ff.name()
            ),
        }
    }
}

#[test]
fn membrane_tensor_mass_equals_membrane_fem() {
    let m = perturbed_tri_tube(10, 0.15);
    let p = tri_pattern(&m, false);
    let ps = material(0.45).lame_plane_stress();
    let tm = TensorMassTri::new(&m.nodes, &m.tris, T, ps, &p);
    let fem = FemLinearTri::new(&m.nodes, &m.tris, T, ps, &p);
    let x = stretched(&m.nodes, 11, 2.4e-3);
    let (a, b) = (force(&tm, &x), force(&fem, &x));
    let diff: Vec<Vec3> = a.iter().zip(&b).map(|(p, q)| p - q).collect();
    assert!(norm(&diff) < 1e-12 * norm(&b));
}

#[test]
fn sofa_identity_projector_adds_out_of_plane_stiffness() {
    // With I where P belongs, a purely normal displacement of one node of
    // a flat patch is resisted; with P it is free to first order.
    let m = strip(6, 6, 0.006, 0.006);
    let p = tri_pattern(&m, false);
    let ps = material(0.45).lame_plane_stress();
    let good = TensorMassTri::new(&m.nodes, &m.tris, T, ps, &p);
    let sofa = TensorMassTri::with_identity_projector(&m.nodes, &m.tris, T, ps, &p);
    let (mut kg, mut ks) = (p.clone(), p.clone());
    kg.set_zero();
    ks.set_zero();
    good.add_stiffness(&m.nodes, &mut kg, 1.0);
    sofa.add_stiffness(&m.nodes, &mut ks, 1.0);
    // An interior node of the flat strip (normal z).
    let i = 3 * 7 + 3;
    let d = kg.diag_slot(i);
    let (good_nn, sofa_nn) = (kg.values[d][(2, 2)], ks.values[d][(2, 2)]);
    let in_plane = kg.values[d][(0, 0)];
    assert!(
        good_nn.abs() < 1e-9 * in_plane,
        "membrane has no stiffness along its normal at a vertex: {good_nn:e}"
    );
    assert!(
        sofa_nn > 0.1 * in_plane,
        "identity variant adds {sofa_nn:e} against {in_plane:e}"
    );
}

#[test]
fn clamped_mass_spring_tangent_stays_positive_in_compression() {
    let m = perturbed_tube(13, 0.2);
    let p = BlockCsr::from_edges(m.nodes.len(), &m.edges());
    let ms = MassSpring::tet(&m.nodes, &m.tets, E, &p);
    let c: Vec3 = m.nodes.iter().sum::<Vec3>() / m.nodes.len() as Real;
    let compressed: Vec<Vec3> = m.nodes.iter().map(|q| c + (q - c) * 0.8).collect();
    let mut k = p.clone();
    k.set_zero();
    ms.add_stiffness(&compressed, &mut k, 1.0);
    let mut rng = Rng::new(14);
    for _ in 0..20 {
        let v: Vec<Vec3> = m.nodes.iter().map(|_| rng.vec3()).collect();
        let mut kv = vec![Vec3::zeros(); v.len()];
        k.mul(&v, &mut kv);
        let q: Real = v.iter().zip(&kv).map(|(a, b)| a.dot(b)).sum();
        assert!(q >= 0.0, "vᵀKv = {q:e} < 0 in compression");
    }
}

#[test]
fn hinge_bending_of_a_flat_strip_matches_plate_energy() {
    // A flat strip rolled onto a cylinder of radius R, across and along:
    // the plate energy is ½ D A / R². 5 % at these resolutions (measured
    // within 3 %), in both directions, so the calibration is not tied to
    // one edge orientation.
    let radius = 0.02;
    let d = 1e-3;
    for (nx, ny, lx, ly, along_x) in [(40, 4, 0.04, 0.004, true), (4, 40, 0.004, 0.04, false)] {
        let m = strip(nx, ny, lx, ly);
        let p = tri_pattern(&m, true);
        let hb = HingeBending::new(&m.nodes, &m.tris, d, &p);
        let rolled: Vec<Vec3> = m
            .nodes
            .iter()
            .map(|q| {
                let s = if along_x { q.x } else { q.y };
                let phi = s / radius;
                let (a, b) = (radius * phi.sin(), radius * (1.0 - phi.cos()));
                if along_x {
                    Vec3::new(a, q.y, b)
                } else {
                    Vec3::new(q.x, a, b)
                }
            })
            .collect();
        let exact = 0.5 * d * lx * ly / (radius * radius);
        let e = hb.energy(&rolled);
        eprintln!(
            "hinge bending ({}): {e:.6e} J vs plate {exact:.6e} J ({:+.2} %)",
            if along_x { "x" } else { "y" },
            (e / exact - 1.0) * 100.0
        );
        assert!((e / exact - 1.0).abs() < 0.05);
        // A rigid motion of the flat strip costs nothing (flat rest shape).
        let r = rotation(Vec3::new(1.0, 2.0, 0.5), 0.9);
        let moved: Vec<Vec3> = m
            .nodes
            .iter()
            .map(|q| r * q + Vec3::new(0.1, 0.0, -0.2))
            .collect();
        assert!(hb.energy(&moved) < 1e-12 * exact);
    }
}
