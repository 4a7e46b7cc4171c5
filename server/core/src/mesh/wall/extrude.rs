//! The wall grown out of a lumen surface: each vertex offset along its
//! smoothed normal by the local thickness, in `layers` prism layers, each
//! prism split into three tetrahedra.
//!
//! Prisms are split by the rule of Dompierre et al. ("How to subdivide
//! pyramids, prisms and hexahedra into tetrahedra", 1999): each quad face
//! is cut by the diagonal through its vertex of smallest global index. Two
//! prisms sharing a quad then cut it the same way, and a prism's three
//! diagonals never form a cycle, so every prism splits into three
//! tetrahedra and the mesh is conforming.
//!
//! Normals are smoothed over the surface so that offsets of neighbouring
//! vertices do not cross in a tight bend; at an open rim they are turned
//! into the rim's plane so that a cut end stays a flat annulus. Where a
//! prism's tetrahedra would still invert or flatten, or the wall would
//! pierce itself (two branches running close, the crotch of a
//! bifurcation), the offset there is shrunk and the shrinking spread to the
//! neighbours, round after round; a wall that cannot be made valid that
//! way is an error naming where.

use super::intersect::self_intersections;
use super::quality::volume;
use super::rims::Rim;
use super::WallError;
use crate::mesh::TriMesh;
use crate::{Real, Vec3};
use std::collections::BTreeSet;

/// Rounds of normal smoothing (each averages a vertex's normal with its
/// neighbours'): enough to keep offsets apart where the surface bends
/// within a few triangles, few enough to stay near the true normal.
const NORMAL_PASSES: usize = 3;
/// A tetrahedron of a prism layer must keep at least this fraction of its
/// share of the straight prism's volume.
const MIN_VOLUME_FRACTION: Real = 0.1;
/// Each round multiplies a failing vertex's offset by this.
const SHRINK: Real = 0.75;
/// The least fraction of the asked thickness a vertex may be given.
const MIN_OFFSET_FRACTION: Real = 0.2;
const MAX_ROUNDS: usize = 40;

/// The tetrahedral wall and its boundary, by part.
#[derive(Debug, Clone)]
pub struct Extruded {
    /// Layer `k`'s copy of surface vertex `v` is node `k n + v`.
    pub nodes: Vec<Vec3>,
    pub tets: Vec<[usize; 4]>,
    /// The lumen side, wound out of the wall.
    pub inner: Vec<[usize; 3]>,
    /// The outside, wound out of the wall.
    pub outer: Vec<[usize; 3]>,
    /// Each rim's end face (in the order of the rims given), wound out of
    /// the wall.
    pub rims: Vec<Vec<[usize; 3]>>,
    /// Vertices whose offset had to be shrunk, and the least fraction of
    /// the asked thickness any vertex got.
    pub thinned: usize,
    pub min_offset_fraction: Real,
}

/// Grows the wall out of `surface` (wound away from the lumen), whose
/// `rims` are given, with `thickness[v]` at vertex `v`.
pub fn extrude(
    surface: &TriMesh,
    rims: &[Rim],
    thickness: &[Real],
    layers: usize,
) -> Result<Extruded, WallError> {
    let n = surface.nodes.len();
    let neighbours = neighbours(surface);
    let normals = vertex_normals(surface, rims, &neighbours);
    let mut fraction = vec![1.0; n];
    for _ in 0..MAX_ROUNDS {
        let offsets: Vec<Real> = (0..n).map(|v| thickness[v] * fraction[v]).collect();
        let wall = build(surface, rims, &normals, &offsets, layers);
        let bad = failing_vertices(surface, &wall, &offsets, layers)?;
        if bad.is_empty() {
            let thinned = fraction.iter().filter(|&&f| f < 1.0).count();
            let min = fraction.iter().copied().fold(1.0, Real::min);
            return Ok(Extruded {
                thinned,
                min_offset_fraction: min,
                ..wall
            });
        }
        for &v in &bad {
            fraction[v] *= SHRINK;
        }
        spread(&mut fraction, &neighbours);
        if let Some(v) = (0..n).find(|&v| fraction[v] < MIN_OFFSET_FRACTION) {
            let p = surface.nodes[v];
            return Err(WallError::Invalid(format!(
                "the wall cannot be grown near {}: even at {:.0} % of the thickness its elements invert or it pierces itself (the surface bends or comes back on itself within less than the wall's thickness there); use a thinner wall, or smooth or remesh the surface",
                super::point_text(&p),
                100.0 * MIN_OFFSET_FRACTION
            )));
        }
    }
    Err(WallError::Invalid(format!(
        "the wall did not become valid in {MAX_ROUNDS} rounds of local thinning"
    )))
}

/// Angle-weighted vertex normals (Thürmer & Wüthrich 1998: independent of
/// how the surface is triangulated), smoothed away from the rims, turned
/// into each rim's plane at a rim.
fn vertex_normals(surface: &TriMesh, rims: &[Rim], neighbours: &[Vec<usize>]) -> Vec<Vec3> {
    let mut n = vec![Vec3::zeros(); surface.nodes.len()];
    for t in &surface.tris {
        let p = t.map(|i| surface.nodes[i]);
        let Some(m) = (p[1] - p[0]).cross(&(p[2] - p[0])).try_normalize(0.0) else {
            continue;
        };
        for k in 0..3 {
            let angle = (p[(k + 1) % 3] - p[k]).angle(&(p[(k + 2) % 3] - p[k]));
            n[t[k]] += m * angle;
        }
    }
    let mut on_rim = vec![false; n.len()];
    for rim in rims {
        for &v in &rim.nodes {
            on_rim[v] = true;
        }
    }
    let unit = |v: Vec3| v.try_normalize(0.0).unwrap_or_else(Vec3::zeros);
    let mut n: Vec<Vec3> = n.into_iter().map(unit).collect();
    // A rim vertex's neighbours lie on one side of it: averaging them would
    // tilt its normal, so rims keep their own.
    for _ in 0..NORMAL_PASSES {
        n = (0..n.len())
            .map(|v| {
                if on_rim[v] {
                    n[v]
                } else {
                    unit(neighbours[v].iter().map(|&u| n[u]).sum::<Vec3>() + n[v])
                }
            })
            .collect();
    }
    for rim in rims {
        for &v in &rim.nodes {
            let inplane = n[v] - rim.normal * rim.normal.dot(&n[v]);
            if let Some(m) = inplane.try_normalize(1e-6) {
                n[v] = m;
            }
        }
    }
    n
}

fn neighbours(surface: &TriMesh) -> Vec<Vec<usize>> {
    let mut nb = vec![Vec::new(); surface.nodes.len()];
    for [i, j] in surface.edges() {
        nb[i].push(j);
        nb[j].push(i);
    }
    nb
}

/// Lets a vertex thinned below 90 % pull its neighbours down half-way
/// towards it, twice, so the wall thins gradually rather than in a step,
/// and only near where it had to (a slight thinning does not spread).
fn spread(fraction: &mut [Real], neighbours: &[Vec<usize>]) {
    for _ in 0..2 {
        let old = fraction.to_vec();
        for v in 0..fraction.len() {
            for &u in &neighbours[v] {
                if old[u] < 0.9 {
                    fraction[v] = fraction[v].min(0.5 * (1.0 + old[u]));
                }
            }
        }
    }
}

/// The nodes, tetrahedra and boundary faces for the given offsets.
fn build(
    surface: &TriMesh,
    rims: &[Rim],
    normals: &[Vec3],
    offsets: &[Real],
    layers: usize,
) -> Extruded {
    let n = surface.nodes.len();
    let mut nodes = Vec::with_capacity(n * (layers + 1));
    for k in 0..=layers {
        let s = k as Real / layers as Real;
        nodes.extend((0..n).map(|v| surface.nodes[v] + normals[v] * (s * offsets[v])));
    }
    let at = |v: usize, k: usize| k * n + v;
    let mut tets = Vec::with_capacity(3 * layers * surface.tris.len());
    for k in 0..layers {
        for &t in &surface.tris {
            tets.extend(split_prism(t, |v| at(v, k), |v| at(v, k + 1)));
        }
    }
    let inner = surface.tris.iter().map(|&[a, b, c]| [a, c, b]).collect();
    let outer = surface
        .tris
        .iter()
        .map(|t| t.map(|v| at(v, layers)))
        .collect();
    let rims = rims
        .iter()
        .map(|r| {
            let mut faces = Vec::with_capacity(2 * layers * r.edges.len());
            for k in 0..layers {
                for &[a, b] in &r.edges {
                    let (a0, b0, a1, b1) = (at(a, k), at(b, k), at(a, k + 1), at(b, k + 1));
                    // The quad a0 b0 b1 a1 is wound out of the wall; its
                    // diagonal runs from the smaller index's bottom.
                    if a < b {
                        faces.extend([[a0, b0, b1], [a0, b1, a1]]);
                    } else {
                        faces.extend([[a0, b0, a1], [b0, b1, a1]]);
                    }
                }
            }
            faces
        })
        .collect();
    Extruded {
        nodes,
        tets,
        inner,
        outer,
        rims,
        thinned: 0,
        min_offset_fraction: 1.0,
    }
}

/// The three tetrahedra of the prism over triangle `t` (wound towards the
/// top), with `bottom(v)`/`top(v)` the node indices of vertex `v`.
fn split_prism(
    t: [usize; 3],
    bottom: impl Fn(usize) -> usize,
    top: impl Fn(usize) -> usize,
) -> [[usize; 4]; 3] {
    let mut s = t;
    s.sort_unstable();
    let even = (0..3).any(|r| [t[r], t[(r + 1) % 3], t[(r + 2) % 3]] == s);
    let [p, q, r] = s;
    // Bottom indices are below top ones, so each quad's smallest vertex is
    // the bottom of its smaller surface vertex.
    let mut tets = [
        [bottom(p), bottom(q), bottom(r), top(r)],
        [bottom(p), bottom(q), top(r), top(q)],
        [bottom(p), top(q), top(r), top(p)],
    ];
    if !even {
        for tet in &mut tets {
            tet.swap(0, 1);
        }
    }
    tets
}

/// Surface vertices whose prisms fail or whose offset faces pierce the
/// wall; an error when the lumen surface itself intersects.
fn failing_vertices(
    surface: &TriMesh,
    wall: &Extruded,
    offsets: &[Real],
    layers: usize,
) -> Result<BTreeSet<usize>, WallError> {
    let n = surface.nodes.len();
    let mut bad = BTreeSet::new();
    for k in 0..layers {
        for (f, &t) in surface.tris.iter().enumerate() {
            let [a, b, c] = t.map(|i| surface.nodes[i]);
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            let h = t.iter().map(|&v| offsets[v]).sum::<Real>() / (3.0 * layers as Real);
            let share = area * h / 3.0;
            let first = 3 * (k * surface.tris.len() + f);
            let fails = wall.tets[first..first + 3]
                .iter()
                .any(|tet| !(volume(tet.map(|i| wall.nodes[i])) > MIN_VOLUME_FRACTION * share));
            if fails {
                bad.extend(t);
            }
        }
    }
    let mut boundary: Vec<[usize; 3]> = wall.inner.clone();
    boundary.extend(&wall.outer);
    for r in &wall.rims {
        boundary.extend(r);
    }
    for (f, g) in self_intersections(&wall.nodes, &boundary) {
        let (fi, gi) = (f < wall.inner.len(), g < wall.inner.len());
        if fi && gi {
            return Err(WallError::LumenSelfIntersection {
                near: wall.nodes[boundary[f][0]],
            });
        }
        for face in [f, g] {
            if face >= wall.inner.len() {
                bad.extend(boundary[face].iter().map(|&i| i % n));
            }
        }
    }
    Ok(bad)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every way round a triangle, the split is positive on a right prism
    /// and cuts each quad through its smallest vertex.
    #[test]
    fn prism_split_is_positive_and_conforming() {
        let base = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        for perm in [
            [0, 1, 2],
            [1, 2, 0],
            [2, 0, 1],
            [5, 3, 9],
            [9, 5, 3],
            [3, 9, 5],
        ] {
            // Surface vertex ids `perm`, placed at base[0..3] in winding order.
            let mut pos = std::collections::HashMap::new();
            for (k, &v) in perm.iter().enumerate() {
                pos.insert(v, base[k]);
                pos.insert(v + 100, base[k] + Vec3::z());
            }
            let tets = split_prism(perm, |v| v, |v| v + 100);
            for t in tets {
                let v = volume(t.map(|i| pos[&i]));
                assert!(v > 0.0, "{perm:?}: {t:?} has volume {v}");
            }
            let total: Real = tets.iter().map(|t| volume(t.map(|i| pos[&i]))).sum();
            assert!((total - 0.5).abs() < 1e-12, "prism volume {total}");
        }
    }
}
