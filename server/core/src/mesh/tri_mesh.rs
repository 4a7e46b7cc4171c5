//! `TriMesh`: a triangular surface mesh (a vessel wall as a membrane, or a
//! collision/visual surface).

use super::topology;
use crate::{Real, Vec3};

/// Nodes and linear triangles. A triangle's normal is `(b − a) × (c − a)`.
#[derive(Debug, Clone, Default)]
pub struct TriMesh {
    pub nodes: Vec<Vec3>,
    pub tris: Vec<[usize; 3]>,
}

impl TriMesh {
    pub fn new(nodes: Vec<Vec3>, tris: Vec<[usize; 3]>) -> Self {
        TriMesh { nodes, tris }
    }

    pub fn area(&self, e: usize) -> Real {
        let [a, b, c] = self.tris[e].map(|i| self.nodes[i]);
        0.5 * (b - a).cross(&(c - a)).norm()
    }

    /// Unique edges `[i, j]` with `i < j`, sorted.
    pub fn edges(&self) -> Vec<[usize; 2]> {
        topology::element_edges(&self.tris)
    }

    /// Edges used by exactly one triangle, oriented as in that triangle.
    pub fn boundary_edges(&self) -> Vec<[usize; 2]> {
        topology::tri_boundary_edges(&self.tris)
    }

    /// Closed loops of boundary edges (a tube has two: its end rims).
    pub fn boundary_loops(&self) -> Vec<Vec<usize>> {
        topology::loops(&self.boundary_edges())
    }
}
