//! Lumped mass: each tetrahedron gives `ρ V / 4` to each of its corners,
//! each triangle `ρ A t / 3`. A quadratic tetrahedron's mass is lumped by
//! HRZ (Hinton, Rock & Zienkiewicz 1976): each node gets the element's
//! mass in proportion to its diagonal of the consistent mass matrix,
//! `ρV/36` at a corner and `4ρV/27` at a mid-edge node. Row-sum lumping
//! would give the corners `−ρV/20` (negative masses an explicit or implicit
//! step cannot take); the consistent matrix would take the diagonal mass
//! every solver, contact update and guard here relies on.
//!
//! A body force is another matter: its consistent nodal load `∫ ρ N_i dV`
//! ([`body_force_weights`]) is what the element's equations take, negative
//! corners and all; only the mass is lumped.

use crate::mesh::{TetMesh, TriMesh};
use crate::physics::per_element::PerElement;
use crate::Real;

/// Lumped nodal masses (kg) of a tetrahedral mesh, of a density given for
/// all elements or per element. Nodes in no element get zero mass (the
/// scene builder fixes them).
pub fn lumped_tet(mesh: &TetMesh, density: impl Into<PerElement<Real>>) -> Vec<Real> {
    let density = density.into();
    if mesh.order() == 2 {
        return lumped_tet10(mesh, &density);
    }
    let mut m = vec![0.0; mesh.nodes.len()];
    for (e, t) in mesh.tets.iter().enumerate() {
        let share = density.at(e) * mesh.signed_volume(e).abs() / 4.0;
        for &i in t {
            m[i] += share;
        }
    }
    m
}

/// Lumped nodal masses (kg) of a membrane of thickness `thickness`.
pub fn lumped_tri(
    mesh: &TriMesh,
    density: impl Into<PerElement<Real>>,
    thickness: impl Into<PerElement<Real>>,
) -> Vec<Real> {
    let (density, thickness) = (density.into(), thickness.into());
    let mut m = vec![0.0; mesh.nodes.len()];
    for (e, t) in mesh.tris.iter().enumerate() {
        let share = density.at(e) * mesh.area(e) * thickness.at(e) / 3.0;
        for &i in t {
            m[i] += share;
        }
    }
    m
}

/// HRZ-lumped nodal masses of a quadratic tetrahedral mesh (see the module
/// docs): positive at every node, summing to `ρ V` per element.
fn lumped_tet10(mesh: &TetMesh, density: &PerElement<Real>) -> Vec<Real> {
    let mut m = vec![0.0; mesh.nodes.len()];
    for (el, e) in mesh.elements10().into_iter().enumerate() {
        let v = crate::physics::forcefield::tet10::volume(&e.map(|i| mesh.nodes[i]));
        for (k, &i) in e.iter().enumerate() {
            m[i] += density.at(el) * v * if k < 4 { 1.0 / 36.0 } else { 4.0 / 27.0 };
        }
    }
    m
}

/// The consistent nodal weights `∫ ρ N_i dV` (kg) of a body force per unit
/// acceleration on a quadratic tetrahedral mesh, through each element's
/// own (possibly curved) geometry: a flat element gives its corners
/// `−ρV/20` and its mid-edge nodes `ρV/5`. Linear meshes: the lumped
/// masses, which are their consistent weights already.
pub fn body_force_weights(mesh: &TetMesh, density: impl Into<PerElement<Real>>) -> Vec<Real> {
    use crate::physics::forcefield::tet10::{gauss_points, quadrature, shape_values};
    let density = density.into();
    if mesh.order() != 2 {
        return lumped_tet(mesh, density);
    }
    let mut w = vec![0.0; mesh.nodes.len()];
    for (el, e) in mesh.elements10().into_iter().enumerate() {
        let density = density.at(el);
        // An inverted element was refused when the mesh was validated.
        let Ok(q) = quadrature(&e.map(|i| mesh.nodes[i])) else {
            continue;
        };
        for ((l, _), g) in gauss_points().into_iter().zip(q.iter()) {
            let n = shape_values(l);
            for (k, &i) in e.iter().enumerate() {
                w[i] += density * n[k] * g.weight;
            }
        }
    }
    w
}
