//! Lumped mass: each tetrahedron gives `ρ V / 4` to each of its corners,
//! each triangle `ρ A t / 3`. A quadratic tetrahedron's mass is lumped by
//! HRZ (Hinton, Rock & Zienkiewicz 1976): each node gets the element's
//! mass in proportion to its diagonal of the consistent mass matrix,
//! `ρV/36` at a corner and `4ρV/27` at a mid-edge node. Row-sum lumping
//! would give the corners `−ρV/20` (negative masses an explicit or implicit
//! step cannot take); the consistent matrix would take the diagonal mass
//! every solver, contact update and guard here relies on.

use crate::mesh::{TetMesh, TriMesh};
use crate::Real;

/// Lumped nodal masses (kg) of a tetrahedral mesh. Nodes in no element get
/// zero mass (the scene builder fixes them).
pub fn lumped_tet(mesh: &TetMesh, density: Real) -> Vec<Real> {
    if mesh.order() == 2 {
        return lumped_tet10(mesh, density);
    }
    let mut m = vec![0.0; mesh.nodes.len()];
    for (e, t) in mesh.tets.iter().enumerate() {
        let share = density * mesh.signed_volume(e).abs() / 4.0;
        for &i in t {
            m[i] += share;
        }
    }
    m
}

/// Lumped nodal masses (kg) of a membrane of thickness `thickness`.
pub fn lumped_tri(mesh: &TriMesh, density: Real, thickness: Real) -> Vec<Real> {
    let mut m = vec![0.0; mesh.nodes.len()];
    for (e, t) in mesh.tris.iter().enumerate() {
        let share = density * mesh.area(e) * thickness / 3.0;
        for &i in t {
            m[i] += share;
        }
    }
    m
}

/// HRZ-lumped nodal masses of a quadratic tetrahedral mesh (see the module
/// docs): positive at every node, summing to `ρ V` per element.
fn lumped_tet10(mesh: &TetMesh, density: Real) -> Vec<Real> {
    let mut m = vec![0.0; mesh.nodes.len()];
    for e in mesh.elements10() {
        let v = crate::physics::forcefield::tet10::volume(&e.map(|i| mesh.nodes[i]));
        for (k, &i) in e.iter().enumerate() {
            m[i] += density * v * if k < 4 { 1.0 / 36.0 } else { 4.0 / 27.0 };
        }
    }
    m
}
