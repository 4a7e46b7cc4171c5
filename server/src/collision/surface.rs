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
    /// A quadratic mesh's boundary: the six-node face behind each
    /// triangle, which a point on it spreads by.
    pub quadratic: Option<QuadraticFaces>,
}

/// A quadratic mesh's boundary faces behind its collision triangles. Each
/// six-node face is met as its four flat sub-triangles (split at its
/// mid-edge nodes, so the collision surface follows the curved face), but
/// a point found on one spreads with the whole face's six shape functions
/// (a corner `L (2L − 1)`, a mid-edge node `4 L_i L_j`), as the element's
/// own load would: the sub-triangles' hat functions are not them.
#[derive(Debug, Clone)]
pub struct QuadraticFaces {
    /// Per collision triangle: its face's six vertices (corners `a, b, c`,
    /// then the mid-edge nodes of `ab, bc, ca`), as surface vertices.
    pub face: Vec<[usize; 6]>,
    /// Per collision triangle: its three corners' barycentric coordinates
    /// in the face.
    pub corners: Vec<[[Real; 3]; 3]>,
}

impl QuadraticFaces {
    /// The barycentric coordinates in its face of each of a six-node
    /// face's nodes (corners, then the mid-edge nodes of `ab, bc, ca`).
    const AT: [[Real; 3]; 6] = [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.5, 0.5, 0.0],
        [0.0, 0.5, 0.5],
        [0.5, 0.0, 0.5],
    ];

    /// The collision triangles of six-node `faces` (mechanical nodes),
    /// split as the mesh's own boundary is, and what stands behind each.
    fn split(faces: &[[usize; 6]]) -> (Vec<[usize; 3]>, QuadraticFaces) {
        let mut triangles = Vec::with_capacity(4 * faces.len());
        let mut q = QuadraticFaces {
            face: Vec::with_capacity(4 * faces.len()),
            corners: Vec::with_capacity(4 * faces.len()),
        };
        for f in faces {
            for sub in crate::mesh::quadratic::FACE_SPLIT {
                triangles.push(sub.map(|k| f[k]));
                q.face.push(*f);
                q.corners.push(sub.map(|k| Self::AT[k]));
            }
        }
        (triangles, q)
    }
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
            quadratic: None,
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
                let kept = part.map(|part| {
                    let mut kept = vec![false; m.nodes.len()];
                    for &i in part {
                        kept[i] = true;
                    }
                    kept
                });
                let keep =
                    |nodes: &[usize]| kept.as_ref().is_none_or(|k| nodes.iter().all(|&i| k[i]));
                let (faces, mut quadratic) = match &m.mid_edges {
                    Some(mids) => {
                        let mut six =
                            crate::mesh::quadratic::boundary_faces6(&m.nodes, &m.tets, mids);
                        six.retain(|f| keep(f));
                        let (faces, q) = QuadraticFaces::split(&six);
                        (faces, Some(q))
                    }
                    None => {
                        let mut faces = m.boundary_faces();
                        faces.retain(|f| keep(f));
                        (faces, None)
                    }
                };
                let mut nodes: Vec<usize> = faces.iter().flatten().copied().collect();
                nodes.sort_unstable();
                nodes.dedup();
                let mut local = vec![usize::MAX; m.nodes.len()];
                for (v, &i) in nodes.iter().enumerate() {
                    local[i] = v;
                }
                let tris = faces.iter().map(|f| f.map(|i| local[i])).collect();
                if let Some(q) = &mut quadratic {
                    for f in &mut q.face {
                        *f = f.map(|i| local[i]);
                    }
                }
                let positions = nodes.iter().map(|&i| m.nodes[i]).collect();
                let mut surface = Self::new(
                    tris,
                    VertexSource::Nodes(nodes),
                    positions,
                    true,
                    PerElement::All(0.0),
                );
                surface.quadratic = quadratic;
                surface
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

    /// Adds the point of triangle `t` at barycentric coordinates `bary`,
    /// weight `w`, to a contact's node spread: with the face's six shape
    /// functions on a quadratic mesh, the corners' three otherwise. Returns
    /// the point as the spread places it (on a curved quadratic face, off
    /// the flat triangle), or None if the contact already spreads onto the
    /// most nodes it can.
    pub fn spread_point(
        &self,
        t: usize,
        bary: [Real; 3],
        w: Real,
        c: &mut ContactPoint,
    ) -> Option<Vec3> {
        let tri = self.triangles[t];
        let Some(q) = &self.quadratic else {
            let mut at = Vec3::zeros();
            for k in 0..3 {
                if bary[k] != 0.0 && !self.spread_vertex(tri[k], w * bary[k], c) {
                    return None;
                }
                at += self.positions[tri[k]] * bary[k];
            }
            return Some(at);
        };
        // The point's coordinates in its face, then the face's six
        // shape functions there.
        let mut l = [0.0; 3];
        for (k, corner) in q.corners[t].iter().enumerate() {
            for m in 0..3 {
                l[m] += bary[k] * corner[m];
            }
        }
        let face = q.face[t];
        let mut at = Vec3::zeros();
        for k in 0..3 {
            let corner = l[k] * (2.0 * l[k] - 1.0);
            let edge = 4.0 * l[k] * l[(k + 1) % 3];
            for (v, n) in [(face[k], corner), (face[3 + k], edge)] {
                if n != 0.0 && !self.spread_vertex(v, w * n, c) {
                    return None;
                }
                at += self.positions[v] * n;
            }
        }
        Some(at)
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
        c.point = self.spread_point(t, tp.bary, 1.0, &mut c)?;
        Some(c)
    }
}

#[cfg(test)]
mod tests {
    use super::{CollisionSurface, VertexSource};
    use crate::mesh::quadratic::MID_EDGES;
    use crate::mesh::{Mesh, TetMesh};
    use crate::physics::contact::ContactPoint;
    use crate::Vec3;

    #[test]
    fn points_on_a_quadratic_face_spread_with_its_six_shape_functions() {
        let corners = [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
        let mut nodes = corners.to_vec();
        for [i, j] in MID_EDGES {
            nodes.push((corners[i] + corners[j]) * 0.5);
        }
        let mesh = Mesh::Tet(TetMesh::quadratic(nodes, &[std::array::from_fn(|a| a)]));
        let surface = CollisionSurface::of_mesh(&mesh, 0.0);
        let q = surface
            .quadratic
            .as_ref()
            .expect("a quadratic mesh's surface");
        let VertexSource::Nodes(mech) = &surface.source else {
            panic!("the mesh's own nodes")
        };
        // Four faces, each met as four sub-triangles.
        assert_eq!(surface.triangles.len(), 16);
        let third = 1.0 / 3.0;
        for face in 0..4 {
            // The middle sub-triangle (ab, bc, ca) holds the face's centroid.
            let t = 4 * face + 3;
            let mids: Vec<u32> = q.face[t][3..].iter().map(|&v| mech[v] as u32).collect();
            // At the centroid a corner takes L (2L − 1) = −1/9 and a
            // mid-edge node 4 L_i L_j = 4/9; the weights sum to 1 (the
            // sub-triangle's own hats would give the mid-edge nodes 1/3
            // each and the corners nothing).
            let mut c = ContactPoint::empty();
            surface.spread_point(t, [third; 3], 1.0, &mut c).unwrap();
            assert_eq!(c.count, 6, "face {face}");
            let sum: f64 = c.weights[..c.count].iter().sum();
            assert!((sum - 1.0).abs() < 1e-15, "face {face}: {sum}");
            for k in 0..c.count {
                let want = if mids.contains(&c.nodes[k]) {
                    4.0 / 9.0
                } else {
                    -1.0 / 9.0
                };
                assert!(
                    (c.weights[k] - want).abs() < 1e-15,
                    "face {face}: {:?}",
                    &c.weights[..6]
                );
            }
            // Point forces A/3 at the three edge middles, a rule exact for
            // the quadratic shape functions, then give a uniform load's
            // exact nodal forces: none at the corners, a third at each
            // mid-edge node; each at its node.
            let mut load = ContactPoint::empty();
            for k in 0..3 {
                let mut bary = [0.0; 3];
                bary[k] = 1.0;
                let at = surface.spread_point(t, bary, third, &mut load).unwrap();
                let v = surface.triangles[t][k];
                assert!((at - surface.positions[v]).norm() < 1e-15);
            }
            assert_eq!(load.count, 3);
            for k in 0..load.count {
                assert!(mids.contains(&load.nodes[k]), "face {face}");
                assert!((load.weights[k] - third).abs() < 1e-15, "face {face}");
            }
        }
    }
}
