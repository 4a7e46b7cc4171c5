//! The open rims of a lumen surface: where the segmentation cut the vessel
//! (an inlet, the outlets). Each is named `rim_0`, `rim_1`, … in order of
//! decreasing area, so the name of the largest (usually the inlet) does not
//! depend on the file's vertex order, and is described by its centre and
//! outward normal so a user can tell which is which.

use crate::mesh::TriMesh;
use crate::{Real, Vec3};

/// One open rim of a surface wound away from the lumen.
#[derive(Debug, Clone, PartialEq)]
pub struct Rim {
    /// The rim's vertices in loop order.
    pub nodes: Vec<usize>,
    /// Its directed edges, as the surface's triangles run them.
    pub edges: Vec<[usize; 2]>,
    /// The centroid of the rim line (each edge weighted by its length).
    pub centre: Vec3,
    /// Unit normal of the disc the rim spans, pointing out of the vessel.
    pub normal: Vec3,
    /// Area of that disc (the norm of the loop's vector area).
    pub area: Real,
}

impl Rim {
    /// The radius of a circle of the rim's area.
    pub fn radius(&self) -> Real {
        (self.area / std::f64::consts::PI).sqrt()
    }
}

/// The rims of `surface` (wound away from the lumen), largest first.
pub fn rims(surface: &TriMesh) -> Vec<Rim> {
    let edges = surface.boundary_edges();
    let mut out: Vec<Rim> = crate::mesh::topology::loops(&edges)
        .into_iter()
        .filter(|l| l.len() >= 3)
        .map(|l| describe(&surface.nodes, l))
        .collect();
    out.sort_by(|a, b| b.area.total_cmp(&a.area));
    out
}

fn describe(nodes: &[Vec3], loop_nodes: Vec<usize>) -> Rim {
    let n = loop_nodes.len();
    let edges: Vec<[usize; 2]> = (0..n)
        .map(|k| [loop_nodes[k], loop_nodes[(k + 1) % n]])
        .collect();
    let mut vector_area = Vec3::zeros();
    let mut weighted = Vec3::zeros();
    let mut length = 0.0;
    for &[i, j] in &edges {
        let (p, q) = (nodes[i], nodes[j]);
        vector_area += 0.5 * p.cross(&q);
        let l = (q - p).norm();
        weighted += 0.5 * l * (p + q);
        length += l;
    }
    let centre = if length > 0.0 {
        weighted / length
    } else {
        nodes[loop_nodes[0]]
    };
    // A surface wound away from the lumen runs its rim clockwise seen from
    // outside the vessel, so the loop's vector area points into it.
    let normal = (-vector_area)
        .try_normalize(0.0)
        .unwrap_or_else(Vec3::zeros);
    Rim {
        nodes: loop_nodes,
        edges,
        centre,
        normal,
        area: vector_area.norm(),
    }
}
