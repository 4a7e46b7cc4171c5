//! `TetMesh`: a tetrahedral volume mesh of the vessel wall.

use super::topology;
use crate::{Real, Vec3};

/// Nodes and linear tetrahedra. Positive orientation means
/// `(x1 − x0) × (x2 − x0) · (x3 − x0) > 0`.
#[derive(Debug, Clone, Default)]
pub struct TetMesh {
    pub nodes: Vec<Vec3>,
    pub tets: Vec<[usize; 4]>,
}

impl TetMesh {
    pub fn new(nodes: Vec<Vec3>, tets: Vec<[usize; 4]>) -> Self {
        TetMesh { nodes, tets }
    }

    /// Signed volume of tetrahedron `e` (positive when well oriented).
    pub fn signed_volume(&self, e: usize) -> Real {
        signed_volume(&self.nodes, self.tets[e])
    }

    /// Unique edges `[i, j]` with `i < j`, sorted.
    pub fn edges(&self) -> Vec<[usize; 2]> {
        topology::element_edges(&self.tets)
    }

    /// Faces that belong to exactly one tetrahedron, wound so that their
    /// normal `(b − a) × (c − a)` points out of the solid.
    pub fn boundary_faces(&self) -> Vec<[usize; 3]> {
        topology::tet_boundary_faces(&self.nodes, &self.tets)
    }
}

/// Signed volume of the tetrahedron with the given node indices.
pub fn signed_volume(nodes: &[Vec3], t: [usize; 4]) -> Real {
    let [a, b, c, d] = t.map(|i| nodes[i]);
    (b - a).cross(&(c - a)).dot(&(d - a)) / 6.0
}
