//! Lumped mass: each tetrahedron gives `ρ V / 4` to each of its corners,
//! each triangle `ρ A t / 3`.

use crate::mesh::{TetMesh, TriMesh};
use crate::Real;

/// Lumped nodal masses (kg) of a tetrahedral mesh. Nodes in no element get
/// zero mass (the scene builder fixes them).
pub fn lumped_tet(mesh: &TetMesh, density: Real) -> Vec<Real> {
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
