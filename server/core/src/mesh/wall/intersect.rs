//! Self-intersection of a closed triangle surface: where a wall offset in a
//! tight bend, or between two branches that run close, pierces itself or
//! the lumen. Triangles that share a vertex are not tested (they meet by
//! construction); two others intersect when an edge of one crosses the
//! other's interior. Coplanar overlaps are not detected: an offset surface
//! does not produce them without also producing a crossing edge nearby.

use crate::{Real, Vec3};
use std::collections::{HashMap, HashSet};

/// Pairs `(f, g)`, `f < g`, of triangles of `tris` that intersect.
pub fn self_intersections(nodes: &[Vec3], tris: &[[usize; 3]]) -> Vec<(usize, usize)> {
    if tris.is_empty() {
        return Vec::new();
    }
    let mut lengths: Vec<Real> = tris
        .iter()
        .map(|t| (nodes[t[0]] - nodes[t[1]]).norm())
        .collect();
    lengths.sort_by(Real::total_cmp);
    let cell = (2.0 * lengths[lengths.len() / 2]).max(Real::MIN_POSITIVE);
    let key = |p: Vec3| (p / cell).map(|c| c.floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (f, t) in tris.iter().enumerate() {
        let p = t.map(|i| nodes[i]);
        let (lo, hi) = (
            key(p[0].inf(&p[1]).inf(&p[2])),
            key(p[0].sup(&p[1]).sup(&p[2])),
        );
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    grid.entry([x, y, z]).or_default().push(f);
                }
            }
        }
    }
    let mut tested = HashSet::new();
    let mut out = Vec::new();
    for list in grid.values() {
        for (i, &f) in list.iter().enumerate() {
            for &g in &list[i + 1..] {
                let (f, g) = (f.min(g), f.max(g));
                if tris[f].iter().any(|v| tris[g].contains(v)) || !tested.insert((f, g)) {
                    continue;
                }
                if triangles_cross(tris[f].map(|i| nodes[i]), tris[g].map(|i| nodes[i])) {
                    out.push((f, g));
                }
            }
        }
    }
    out.sort_unstable();
    out
}

/// Whether an edge of either triangle crosses the other.
pub fn triangles_cross(a: [Vec3; 3], b: [Vec3; 3]) -> bool {
    (0..3).any(|k| segment_crosses(a[k], a[(k + 1) % 3], b))
        || (0..3).any(|k| segment_crosses(b[k], b[(k + 1) % 3], a))
}

/// Whether segment `pq` passes through the interior of triangle `t`
/// (strictly on both sides of its plane, strictly inside its edges).
fn segment_crosses(p: Vec3, q: Vec3, [a, b, c]: [Vec3; 3]) -> bool {
    let side = |x: Vec3| orient(a, b, c, x);
    let (sp, sq) = (side(p), side(q));
    if !((sp > 0.0 && sq < 0.0) || (sp < 0.0 && sq > 0.0)) {
        return false;
    }
    let (u, v, w) = (orient(p, q, a, b), orient(p, q, b, c), orient(p, q, c, a));
    (u > 0.0 && v > 0.0 && w > 0.0) || (u < 0.0 && v < 0.0 && w < 0.0)
}

/// Six times the signed volume of tetrahedron `abcd`.
fn orient(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> Real {
    (b - a).cross(&(c - a)).dot(&(d - a))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_and_apart() {
        let t = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(0.0, 1.0, 0.0),
        ];
        let through = [
            Vec3::new(0.2, 0.2, -1.0),
            Vec3::new(0.2, 0.2, 1.0),
            Vec3::new(0.3, 0.9, 1.0),
        ];
        let above = through.map(|p| p + Vec3::new(0.0, 0.0, 1.5));
        assert!(triangles_cross(t, through));
        assert!(!triangles_cross(t, above));
    }
}
