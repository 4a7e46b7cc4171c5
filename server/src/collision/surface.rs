//! `CollisionSurface`: the triangles the tool can touch — a triangle
//! mesh's own triangles, a tetrahedral mesh's boundary faces, or a separate
//! surface mapped onto the mechanical mesh ([`BarycentricMapping`]) — with
//! their current vertex positions, a refitted [`AabbTree`] and the feature
//! degrees (triangles per edge and per vertex) that the contact search
//! needs to keep one contact per local minimum of distance.
//!
//! One-sided surfaces (closed, wound outward of the material: a
//! tetrahedral mesh's boundary) are touched from the front only; a
//! membrane (a triangle mesh's mid-surface) from either side, at half its
//! thickness.

use super::bvh::AabbTree;
use super::closest::TrianglePoint;
use super::mapping::{nearest_triangle, BarycentricMapping};
use crate::mesh::topology::edge_use_counts;
use crate::mesh::{Mesh, TriMesh};
use crate::physics::contact::ContactPoint;
use crate::physics::per_element::PerElement;
use crate::{Real, Vec3};

/// Where a surface vertex comes from.
#[derive(Debug, Clone)]
pub enum VertexSource {
    /// Vertex `v` is mechanical node `nodes[v]`.
    Nodes(Vec<usize>),
    /// Vertex `v` is mapped point `v`.
    Mapped(BarycentricMapping),
}

#[derive(Debug, Clone)]
pub struct CollisionSurface {
    /// Triangles over the surface's vertices.
    pub triangles: Vec<[usize; 3]>,
    pub source: VertexSource,
    /// Current vertex positions (after [`CollisionSurface::update`]).
    pub positions: Vec<Vec3>,
    pub one_sided: bool,
    /// Distance of the touched surface from each triangle (half a
    /// membrane's thickness there; 0 for a volume's boundary).
    pub offsets: PerElement<Real>,
    /// The largest of [`Self::offsets`], for the broad phase's margins.
    pub offset: Real,
    /// Triangles sharing each edge `k` (corners `k`, `k+1`) of each triangle.
    pub edge_degree: Vec<[u8; 3]>,
    /// Triangles sharing each vertex.
    pub vertex_degree: Vec<u32>,
    pub tree: AabbTree,
}

impl CollisionSurface {
    fn new(
        triangles: Vec<[usize; 3]>,
        source: VertexSource,
        positions: Vec<Vec3>,
        one_sided: bool,
        offsets: PerElement<Real>,
    ) -> Self {
        let offset = offsets.range(triangles.len()).1.max(0.0);
        let counts = edge_use_counts(&triangles);
        let edge_degree = triangles
            .iter()
            .map(|t| {
                let mut d = [0u8; 3];
                for k in 0..3 {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    let key = [a.min(b), a.max(b)];
                    d[k] = counts.get(&key).copied().unwrap_or(1).min(255) as u8;
                }
                d
            })
            .collect();
        let mut vertex_degree = vec![0u32; positions.len()];
        for t in &triangles {
            for &v in t {
                vertex_degree[v] += 1;
            }
        }
        let tree = AabbTree::build(&positions, &triangles);
        CollisionSurface {
            triangles,
            source,
            positions,
            one_sided,
            offsets,
            offset,
            edge_degree,
            vertex_degree,
            tree,
        }
    }

    /// The mechanical mesh's own surface: a tetrahedral mesh's boundary
    /// faces (one-sided), or a triangle mesh (a membrane of `thickness`,
    /// one for all triangles or one per triangle).
    pub fn of_mesh(mesh: &Mesh, thickness: impl Into<PerElement<Real>>) -> Self {
        Self::of_mesh_part(mesh, thickness, None)
    }

    /// [`CollisionSurface::of_mesh`], a tetrahedral mesh's boundary kept to
    /// the faces whose corners are all in `part` (a named boundary part:
    /// the lumen side `inner` of a wall, which an instrument inside must
    /// never be pushed through to the outside).
    pub fn of_mesh_part(
        mesh: &Mesh,
        thickness: impl Into<PerElement<Real>>,
        part: Option<&[usize]>,
    ) -> Self {
        match mesh {
            Mesh::Tet(m) => {
                let mut faces = m.boundary_faces();
                if let Some(part) = part {
                    let mut kept = vec![false; m.nodes.len()];
                    for &i in part {
                        kept[i] = true;
                    }
                    faces.retain(|f| f.iter().all(|&i| kept[i]));
                }
                let mut nodes: Vec<usize> = faces.iter().flatten().copied().collect();
                nodes.sort_unstable();
                nodes.dedup();
                let mut local = vec![usize::MAX; m.nodes.len()];
                for (v, &i) in nodes.iter().enumerate() {
                    local[i] = v;
                }
                let tris = faces.iter().map(|f| f.map(|i| local[i])).collect();
                let positions = nodes.iter().map(|&i| m.nodes[i]).collect();
                Self::new(
                    tris,
                    VertexSource::Nodes(nodes),
                    positions,
                    true,
                    PerElement::All(0.0),
                )
            }
            Mesh::Tri(m) => {
                let nodes: Vec<usize> = (0..m.nodes.len()).collect();
                Self::new(
                    m.tris.clone(),
                    VertexSource::Nodes(nodes),
                    m.nodes.clone(),
                    false,
                    thickness.into().map(|t| 0.5 * t),
                )
            }
        }
    }

    /// A separate surface mapped onto the mechanical mesh. It is touched
    /// from the front only when it is closed (every edge shared by two
    /// triangles), after winding it outward; otherwise from both sides.
    pub fn mapped(surface: &TriMesh, mesh: &Mesh) -> Self {
        let map = match mesh {
            Mesh::Tet(m) => BarycentricMapping::onto_tets(&surface.nodes, m),
            Mesh::Tri(m) => BarycentricMapping::onto_tris(&surface.nodes, m),
        };
        let closed = edge_use_counts(&surface.tris).values().all(|&c| c == 2);
        let mut tris = surface.tris.clone();
        if closed {
            let volume: Real = tris
                .iter()
                .map(|t| {
                    let [a, b, c] = t.map(|i| surface.nodes[i]);
                    a.dot(&b.cross(&c)) / 6.0
                })
                .sum();
            if volume < 0.0 {
                for t in &mut tris {
                    t.swap(1, 2);
                }
            }
        }
        Self::new(
            tris,
            VertexSource::Mapped(map),
            surface.nodes.clone(),
            closed,
            PerElement::All(0.0),
        )
    }

    /// The mechanical nodes a contact on this surface can spread onto
    /// (sorted, distinct).
    pub fn mechanical_nodes(&self) -> Vec<usize> {
        let mut nodes: Vec<usize> = match &self.source {
            VertexSource::Nodes(nodes) => nodes.clone(),
            VertexSource::Mapped(map) => (0..map.len())
                .flat_map(|v| map.entries(v).map(|(j, _)| j as usize))
                .collect(),
        };
        nodes.sort_unstable();
        nodes.dedup();
        nodes
    }

    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Vertex positions for node positions `x`, and the tree refitted.
    pub fn update(&mut self, x: &[Vec3]) {
        match &self.source {
            VertexSource::Nodes(nodes) => {
                for (p, &i) in self.positions.iter_mut().zip(nodes) {
                    *p = x[i];
                }
            }
            VertexSource::Mapped(map) => map.apply(x, &mut self.positions),
        }
        self.tree.refit(&self.positions, &self.triangles, 0.0);
    }

    /// Adds vertex `v` with weight `w` to a contact's node spread. False if
    /// the contact already spreads onto the most nodes it can.
    pub fn spread_vertex(&self, v: usize, w: Real, c: &mut ContactPoint) -> bool {
        match &self.source {
            VertexSource::Nodes(nodes) => c.push_node(nodes[v] as u32, w),
            VertexSource::Mapped(map) => map.entries(v).all(|(j, wj)| c.push_node(j, w * wj)),
        }
    }

    /// The surface point nearest to `p` (current positions): its triangle
    /// and where on it; `scratch` holds the query's candidates.
    pub fn nearest_point(&self, p: Vec3, scratch: &mut Vec<u32>) -> Option<(usize, TrianglePoint)> {
        let diag = self.tree.bounds().map(|b| (b.max - b.min).norm())?;
        let (t, tp, _) = nearest_triangle(
            &self.tree,
            &self.positions,
            &self.triangles,
            p,
            diag,
            scratch,
        )?;
        Some((t, tp))
    }

    /// The surface point nearest to `p` (current positions), as a spread
    /// over mechanical nodes; `scratch` holds the query's candidates.
    pub fn nearest(&self, p: Vec3, scratch: &mut Vec<u32>) -> Option<ContactPoint> {
        let (t, tp) = self.nearest_point(p, scratch)?;
        let mut c = ContactPoint::empty();
        for k in 0..3 {
            if tp.bary[k] != 0.0 && !self.spread_vertex(self.triangles[t][k], tp.bary[k], &mut c) {
                return None;
            }
        }
        c.point = tp.point;
        Some(c)
    }
}
