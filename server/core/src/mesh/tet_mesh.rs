//! `TetMesh`: a tetrahedral volume mesh of the vessel wall.

use super::topology;
use crate::{Real, Vec3};

/// Nodes and tetrahedra, linear (4 nodes) or quadratic (10: the corners
/// in `tets` and the mid-edge nodes in `mid_edges`, in
/// [`super::quadratic::MID_EDGES`] order). Positive orientation means
/// `(x1 − x0) × (x2 − x0) · (x3 − x0) > 0` for the corners.
#[derive(Debug, Clone, Default)]
pub struct TetMesh {
    pub nodes: Vec<Vec3>,
    pub tets: Vec<[usize; 4]>,
    /// Each element's six mid-edge nodes, for a quadratic mesh.
    pub mid_edges: Option<Vec<[usize; 6]>>,
}

impl TetMesh {
    pub fn new(nodes: Vec<Vec3>, tets: Vec<[usize; 4]>) -> Self {
        TetMesh {
            nodes,
            tets,
            mid_edges: None,
        }
    }

    /// A quadratic mesh from its 10-node elements (corners, then mid-edge
    /// nodes in [`super::quadratic::MID_EDGES`] order).
    pub fn quadratic(nodes: Vec<Vec3>, elements: &[[usize; 10]]) -> Self {
        let tets = elements.iter().map(|e| [e[0], e[1], e[2], e[3]]).collect();
        let mids = elements
            .iter()
            .map(|e| [e[4], e[5], e[6], e[7], e[8], e[9]])
            .collect();
        TetMesh {
            nodes,
            tets,
            mid_edges: Some(mids),
        }
    }

    /// The polynomial order of the elements: 1 (4-node) or 2 (10-node).
    pub fn order(&self) -> u8 {
        if self.mid_edges.is_some() {
            2
        } else {
            1
        }
    }

    /// Every element's nodes, corners then mid-edge nodes (a quadratic
    /// mesh; empty for a linear one).
    pub fn elements10(&self) -> Vec<[usize; 10]> {
        match &self.mid_edges {
            Some(m) => super::quadratic::elements10(&self.tets, m),
            None => Vec::new(),
        }
    }

    /// Signed volume of tetrahedron `e` (positive when well oriented).
    pub fn signed_volume(&self, e: usize) -> Real {
        signed_volume(&self.nodes, self.tets[e])
    }

    /// Unique node pairs `[i, j]` (`i < j`, sorted) that share an
    /// element: the edges of a linear mesh, every pair of a quadratic
    /// element's ten nodes (the coupling its stiffness has).
    pub fn edges(&self) -> Vec<[usize; 2]> {
        match self.order() {
            2 => topology::element_edges(&self.elements10()),
            _ => topology::element_edges(&self.tets),
        }
    }

    /// Faces that belong to exactly one tetrahedron, wound so that their
    /// normal `(b − a) × (c − a)` points out of the solid; a quadratic
    /// mesh's 6-node faces each split in four at their mid-edge nodes.
    pub fn boundary_faces(&self) -> Vec<[usize; 3]> {
        match &self.mid_edges {
            Some(m) => super::quadratic::split_boundary_faces(&self.nodes, &self.tets, m),
            None => topology::tet_boundary_faces(&self.nodes, &self.tets),
        }
    }
}

/// Signed volume of the tetrahedron with the given node indices.
pub fn signed_volume(nodes: &[Vec3], t: [usize; 4]) -> Real {
    let [a, b, c, d] = t.map(|i| nodes[i]);
    (b - a).cross(&(c - a)).dot(&(d - a)) / 6.0
}
