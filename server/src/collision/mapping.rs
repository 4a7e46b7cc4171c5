//! `BarycentricMapping`: points of another model (a collision surface, a
//! visual mesh) written as fixed weighted sums of the mechanical nodes, so
//! that the mechanical, collision and visual models stay consistent as the
//! wall deforms (SOFA's multi-model idea). Onto a tetrahedral mesh a point
//! takes the barycentric coordinates of the tetrahedron holding it (or,
//! outside the mesh, the least-outside nearby one, extrapolated); onto
//! quadratic tetrahedra, the ten shape functions at the point's reference
//! coordinates in the curved element (found by Newton's method from the
//! straight tetrahedron's), so a point on the curved wall stays on it and
//! follows the quadratic displacement field exactly; onto a
//! triangle mesh, those of its nearest point plus an offset along the
//! triangle's current normal, so a point off a membrane follows its turn.
//! Built once at load; applying it allocates nothing.

use super::bvh::{Aabb, AabbTree};
use super::closest::point_triangle;
use crate::mesh::tet10_shape as tet10;
use crate::mesh::{TetMesh, TriMesh};
use crate::{Mat3, Real, Vec3};

/// Most nodes a mapped point is a weighted sum of (a quadratic tetrahedron's).
pub const MAX_MAPPED_NODES: usize = 10;

#[derive(Debug, Clone)]
pub struct BarycentricMapping {
    /// Per point: its nodes (10 for a quadratic tetrahedron, 4 for a
    /// linear one, 3 for a triangle; unused entries after them).
    pub nodes: Vec<[u32; MAX_MAPPED_NODES]>,
    pub weights: Vec<[Real; MAX_MAPPED_NODES]>,
    /// Nodes per point: 10, 4 or 3.
    pub corners: usize,
    /// Triangle meshes: offset (m) along the host triangle's normal.
    pub offset: Vec<Real>,
    /// The largest distance (m) of a point from the host mesh (0 when every
    /// point lies in or on it): what the mapping had to extrapolate.
    pub max_outside: Real,
}

impl BarycentricMapping {
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Maps `points` into the tetrahedra of `mesh`.
    pub fn onto_tets(points: &[Vec3], mesh: &TetMesh) -> Self {
        let tree = AabbTree::build(&mesh.nodes, &mesh.tets);
        let diag = tree.bounds().map(|b| (b.max - b.min).norm()).unwrap_or(1.0);
        let mut candidates = Vec::with_capacity(mesh.tets.len());
        let mut nodes = Vec::with_capacity(points.len());
        let mut weights = Vec::with_capacity(points.len());
        let mut max_outside: Real = 0.0;
        let elements10 = mesh.elements10();
        for &p in points {
            let mut half = 0.0;
            let mut best: Option<(Real, usize, [Real; 4])> = None;
            loop {
                candidates.clear();
                tree.query(&Aabb::of_points([p]).inflate(half), &mut candidates);
                for &t in &candidates {
                    let tet = mesh.tets[t as usize];
                    if let Some(b) = tet_barycentric(p, tet.map(|i| mesh.nodes[i])) {
                        let worst = b.iter().copied().fold(Real::INFINITY, Real::min);
                        if best.is_none_or(|(w, _, _)| worst > w) {
                            best = Some((worst, t as usize, b));
                        }
                    }
                }
                let inside = best.is_some_and(|(w, _, _)| w >= -1e-9);
                if inside || (best.is_some() && half > 0.0) || half > 4.0 * diag {
                    break;
                }
                half = if half == 0.0 { diag * 1e-3 } else { half * 2.0 };
            }
            let (_, t, b) = best.expect("a non-empty mesh hosts every point");
            let tet = mesh.tets[t];
            if !elements10.is_empty() {
                // Curved elements: their faces are not the straight ones
                // (inner faces too, where mid-edge nodes sit on arcs), so the
                // host is the candidate whose curved element holds p best.
                let (e, l, x) = curved_host(p, &candidates, mesh, &elements10, (t, b));
                if l.iter().any(|&w| w < -1e-9) {
                    max_outside = max_outside.max(curved_outside_distance(p, &x, l));
                }
                nodes.push(e.map(|i| i as u32));
                weights.push(tet10::shape_values(l));
                continue;
            }
            // Distance outside: how far p is from the host tetrahedron.
            if b.iter().any(|&w| w < -1e-9) {
                max_outside = max_outside.max(outside_distance(p, tet, mesh));
            }
            nodes.push(pad(tet.map(|i| i as u32), 0));
            weights.push(pad(b, 0.0));
        }
        BarycentricMapping {
            nodes,
            weights,
            corners: if elements10.is_empty() { 4 } else { 10 },
            offset: Vec::new(),
            max_outside,
        }
    }

    /// Maps `points` onto the nearest triangles of `mesh`.
    pub fn onto_tris(points: &[Vec3], mesh: &TriMesh) -> Self {
        let tree = AabbTree::build(&mesh.nodes, &mesh.tris);
        let diag = tree.bounds().map(|b| (b.max - b.min).norm()).unwrap_or(1.0);
        let mut candidates = Vec::with_capacity(mesh.tris.len());
        let mut nodes = Vec::with_capacity(points.len());
        let mut weights = Vec::with_capacity(points.len());
        let mut offset = Vec::with_capacity(points.len());
        let mut max_outside: Real = 0.0;
        for &p in points {
            let (t, tp, _) =
                nearest_triangle(&tree, &mesh.nodes, &mesh.tris, p, diag, &mut candidates)
                    .expect("a non-empty mesh has a nearest triangle");
            let tri = mesh.tris[t];
            let c = tri.map(|i| mesh.nodes[i]);
            let n = triangle_normal(c);
            // Offset along the normal and the (possibly extrapolated)
            // barycentric coordinates of the projection on the plane, so
            // the point is reproduced exactly and moves rigidly with the
            // triangle.
            let off = (p - c[0]).dot(&n);
            let b = plane_barycentric(p - n * off, c);
            // How far the projection falls outside the host triangle.
            max_outside = max_outside.max((p - n * off - tp.point).norm());
            nodes.push(pad([tri[0] as u32, tri[1] as u32, tri[2] as u32], 0));
            weights.push(pad(b, 0.0));
            offset.push(off);
        }
        BarycentricMapping {
            nodes,
            weights,
            corners: 3,
            offset,
            max_outside,
        }
    }

    /// Position of point `i` for node positions `x`.
    #[inline]
    pub fn point(&self, i: usize, x: &[Vec3]) -> Vec3 {
        let (n, w) = (&self.nodes[i], &self.weights[i]);
        let mut p = Vec3::zeros();
        for k in 0..self.corners {
            p += x[n[k] as usize] * w[k];
        }
        if self.corners == 3 && self.offset[i] != 0.0 {
            let nrm = triangle_normal([x[n[0] as usize], x[n[1] as usize], x[n[2] as usize]]);
            p += nrm * self.offset[i];
        }
        p
    }

    /// `out[i] ←` point `i` for node positions `x`.
    pub fn apply(&self, x: &[Vec3], out: &mut [Vec3]) {
        for (i, o) in out.iter_mut().enumerate() {
            *o = self.point(i, x);
        }
    }

    /// The weighted nodes of point `i` (for spreading a force).
    pub fn entries(&self, i: usize) -> impl Iterator<Item = (u32, Real)> + '_ {
        (0..self.corners).map(move |k| (self.nodes[i][k], self.weights[i][k]))
    }
}

/// `a` followed by `fill` up to [`MAX_MAPPED_NODES`] entries.
fn pad<T: Copy, const N: usize>(a: [T; N], fill: T) -> [T; MAX_MAPPED_NODES] {
    let mut out = [fill; MAX_MAPPED_NODES];
    out[..N].copy_from_slice(&a);
    out
}

/// How far `p` lies outside the straight tetrahedron `tet`.
fn outside_distance(p: Vec3, tet: [usize; 4], mesh: &TetMesh) -> Real {
    crate::mesh::topology::tet_faces(tet)
        .iter()
        .map(|f| {
            let tp = point_triangle(p, mesh.nodes[f[0]], mesh.nodes[f[1]], mesh.nodes[f[2]]);
            (tp.point - p).norm()
        })
        .fold(Real::INFINITY, Real::min)
}

/// Among the straight host `best` and the query's `candidates` near `p`,
/// the 10-node element whose curved shape holds `p` best (largest least
/// coordinate), with `p`'s coordinates in it and its nodes' positions.
fn curved_host(
    p: Vec3,
    candidates: &[u32],
    mesh: &TetMesh,
    elements10: &[[usize; 10]],
    best: (usize, [Real; 4]),
) -> ([usize; 10], [Real; 4], [Vec3; 10]) {
    let solve = |t: usize, start: [Real; 4]| {
        let x = elements10[t].map(|i| mesh.nodes[i]);
        (t, curved_coordinates(p, &x, start), x)
    };
    let least = |l: &[Real; 4]| l.iter().copied().fold(Real::INFINITY, Real::min);
    let mut host = solve(best.0, best.1);
    for &c in candidates {
        if least(&host.1) >= -1e-12 {
            break;
        }
        let t = c as usize;
        let Some(b) = tet_barycentric(p, mesh.tets[t].map(|i| mesh.nodes[i])) else {
            continue;
        };
        // Only near neighbours: a curved face moves a fraction of a cell.
        if t == best.0 || least(&b) < -0.5 {
            continue;
        }
        let other = solve(t, b);
        if least(&other.1) > least(&host.1) {
            host = other;
        }
    }
    (elements10[host.0], host.1, host.2)
}

/// About how far `p` (at coordinates `l`, some negative) lies outside the
/// curved element `x`: its distance from the element's point at `l`
/// clamped into the simplex.
fn curved_outside_distance(p: Vec3, x: &[Vec3; 10], l: [Real; 4]) -> Real {
    let c = l.map(|v| v.max(0.0));
    let sum: Real = c.iter().sum();
    let c = c.map(|v| v / sum.max(1e-300));
    let n = tet10::shape_values(c);
    let q: Vec3 = (0..10).map(|a| x[a] * n[a]).sum();
    (p - q).norm()
}

/// The barycentric coordinates `L` of `p` in the curved 10-node element
/// with nodes `x` (`Σ N_a(L) x_a = p`), by Newton's method from the
/// straight tetrahedron's coordinates `start`. The map is smooth and close
/// to affine on any element the validator accepts (det J > 0 at its
/// quadrature points), so a few iterations reach round-off; the iterate is
/// kept if they do not (a point far outside, extrapolated).
fn curved_coordinates(p: Vec3, x: &[Vec3; 10], start: [Real; 4]) -> [Real; 4] {
    let mut xi = Vec3::new(start[1], start[2], start[3]);
    let scale = (x[1] - x[0]).norm().max((x[2] - x[0]).norm()).max(1e-300);
    let coords = |xi: Vec3| [1.0 - xi.x - xi.y - xi.z, xi.x, xi.y, xi.z];
    for _ in 0..20 {
        let l = coords(xi);
        let n = tet10::shape_values(l);
        let dn = tet10::shape_derivatives(l);
        let mut r = -p;
        let mut j = Mat3::zeros();
        for a in 0..10 {
            r += x[a] * n[a];
            j += x[a] * dn[a].transpose();
        }
        if r.norm() <= 1e-13 * scale {
            break;
        }
        let Some(step) = j.try_inverse().map(|ji| ji * r) else {
            break;
        };
        xi -= step;
    }
    coords(xi)
}

/// The nearest triangle to `p`: `(index, closest point, distance)`, found
/// by growing box queries until the box holds the nearest candidate.
pub(crate) fn nearest_triangle(
    tree: &AabbTree,
    points: &[Vec3],
    tris: &[[usize; 3]],
    p: Vec3,
    diag: Real,
    scratch: &mut Vec<u32>,
) -> Option<(usize, super::closest::TrianglePoint, Real)> {
    let mut half = diag * 1e-3;
    loop {
        scratch.clear();
        tree.query(&Aabb::of_points([p]).inflate(half), scratch);
        let mut best: Option<(usize, super::closest::TrianglePoint, Real)> = None;
        for &t in scratch.iter() {
            let tri = tris[t as usize];
            let tp = point_triangle(p, points[tri[0]], points[tri[1]], points[tri[2]]);
            let d = (tp.point - p).norm();
            if best.as_ref().is_none_or(|b| d < b.2) {
                best = Some((t as usize, tp, d));
            }
        }
        // Anything nearer than `half` overlaps the box, so the answer is
        // final once the best lies within it.
        if let Some(b) = &best {
            if b.2 <= half {
                return best;
            }
        }
        if half > 4.0 * diag + (p.norm() + 1.0) * 1e3 {
            return best;
        }
        half *= 2.0;
    }
}

/// Unit normal of a triangle (zero for a degenerate one).
#[inline]
pub fn triangle_normal(c: [Vec3; 3]) -> Vec3 {
    let n = (c[1] - c[0]).cross(&(c[2] - c[0]));
    let l = n.norm();
    if l > 0.0 {
        n / l
    } else {
        Vec3::zeros()
    }
}

/// Barycentric coordinates of `p` (in the triangle's plane) in triangle `c`.
fn plane_barycentric(p: Vec3, c: [Vec3; 3]) -> [Real; 3] {
    let (e1, e2, r) = (c[1] - c[0], c[2] - c[0], p - c[0]);
    let (d11, d12, d22) = (e1.dot(&e1), e1.dot(&e2), e2.dot(&e2));
    let (r1, r2) = (r.dot(&e1), r.dot(&e2));
    let det = d11 * d22 - d12 * d12;
    if det == 0.0 {
        return [1.0, 0.0, 0.0];
    }
    let v = (d22 * r1 - d12 * r2) / det;
    let w = (d11 * r2 - d12 * r1) / det;
    [1.0 - v - w, v, w]
}

/// Barycentric coordinates of `p` in a tetrahedron (None if degenerate).
fn tet_barycentric(p: Vec3, c: [Vec3; 4]) -> Option<[Real; 4]> {
    let m = Mat3::from_columns(&[c[1] - c[0], c[2] - c[0], c[3] - c[0]]);
    let inv = m.try_inverse()?;
    let l = inv * (p - c[0]);
    Some([1.0 - l.x - l.y - l.z, l.x, l.y, l.z])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate::{tube_tet, tube_tri, TubeSpec};

    fn spec() -> TubeSpec {
        TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.02,
            around: 16,
            along: 8,
            through: 1,
            bend_radius: None,
            order: 1,
        }
    }

    #[test]
    fn tet_mapping_reproduces_points_and_follows_affine_motion() {
        let m = tube_tet(&spec());
        // Points inside the wall: mid-wall radius.
        let pts: Vec<Vec3> = (0..40)
            .map(|i| {
                let a = i as Real * 0.37;
                Vec3::new(0.0033 * a.cos(), 0.0033 * a.sin(), 0.0005 * i as Real)
            })
            .collect();
        let map = BarycentricMapping::onto_tets(&pts, &m);
        assert_eq!(map.max_outside, 0.0);
        for (i, p) in pts.iter().enumerate() {
            assert!((map.point(i, &m.nodes) - p).norm() < 1e-12);
            let s: Real = map.weights[i].iter().sum();
            assert!((s - 1.0).abs() < 1e-12);
        }
        // Barycentric mappings are exact for affine motions.
        let a = Mat3::new(1.1, 0.2, 0.0, -0.1, 0.9, 0.05, 0.0, 0.3, 1.2);
        let t = Vec3::new(0.001, -0.002, 0.0005);
        let x: Vec<Vec3> = m.nodes.iter().map(|p| a * p + t).collect();
        for (i, p) in pts.iter().enumerate() {
            assert!((map.point(i, &x) - (a * p + t)).norm() < 1e-12);
        }
    }

    #[test]
    fn tri_mapping_keeps_normal_offsets_through_rotation() {
        let m = tube_tri(&spec());
        // Points 0.1 mm outside the membrane.
        let pts: Vec<Vec3> = (0..30)
            .map(|i| {
                let a = i as Real * 0.41;
                Vec3::new(0.0031 * a.cos(), 0.0031 * a.sin(), 0.0006 * i as Real)
            })
            .collect();
        let map = BarycentricMapping::onto_tris(&pts, &m);
        for (i, p) in pts.iter().enumerate() {
            assert!((map.point(i, &m.nodes) - p).norm() < 1e-12, "point {i}");
        }
        // A rigid rotation carries the mapped points rigidly.
        let r = nalgebra::Rotation3::from_euler_angles(0.3, -0.2, 0.5);
        let x: Vec<Vec3> = m.nodes.iter().map(|p| r * p).collect();
        for (i, p) in pts.iter().enumerate() {
            assert!((map.point(i, &x) - r * p).norm() < 1e-12);
        }
    }
}
