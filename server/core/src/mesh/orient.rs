//! Orientation of a triangle surface: a consistent winding, and which side
//! of it is the lumen. A pressure on a membrane pushes against its faces'
//! normals, so the lumen's side must be known whatever the file's winding:
//! segmentation tools and most exported surfaces wind outward, our tube
//! generator winds towards the lumen, and some files mix both.
//!
//! How: each connected part is oriented consistently by a walk over its
//! manifold edges (a neighbour must run their shared edge the other way);
//! then its open rims are capped (a fan from each rim's centroid) and the
//! signed volume of the closed surface says which way the normals point:
//! negative, towards the enclosed lumen (the convention of the engine's
//! pressure: `−p A n` on a face with `n` towards the lumen inflates it).

use crate::{Real, Vec3};
use std::collections::HashMap;

/// What [`lumen_winding`] found.
#[derive(Debug, Clone, PartialEq)]
pub struct LumenWinding {
    /// Per triangle: reverse it to have its normal towards the lumen.
    pub flip: Vec<bool>,
    /// Triangles whose winding disagreed with their part's (made
    /// consistent).
    pub inconsistent: usize,
    /// Connected parts whose enclosed volume was too small to tell the
    /// lumen's side (a flat patch): left as wound.
    pub undecided_parts: usize,
    /// Edges shared by more than two triangles (not walked across).
    pub non_manifold_edges: usize,
    /// Per triangle: it lies in an undecided part (its `flip` only makes
    /// the part agree with the file's majority winding).
    pub undecided: Vec<bool>,
}

/// Which way to reverse each triangle of `tris` (over `nodes`) so that
/// every normal points towards the lumen.
pub fn lumen_winding(nodes: &[Vec3], tris: &[[usize; 3]]) -> LumenWinding {
    let mut by_edge: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            by_edge.entry((a.min(b), a.max(b))).or_default().push(t);
        }
    }
    let non_manifold_edges = by_edge.values().filter(|v| v.len() > 2).count();
    // Walk each part: `flip[t]` makes t agree with the part's first one.
    let mut flip = vec![false; tris.len()];
    let mut part = vec![usize::MAX; tris.len()];
    let mut parts = 0;
    let mut inconsistent = 0;
    let mut stack = Vec::new();
    for seed in 0..tris.len() {
        if part[seed] != usize::MAX {
            continue;
        }
        part[seed] = parts;
        stack.push(seed);
        while let Some(t) = stack.pop() {
            let tri = oriented(tris[t], flip[t]);
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let shared = &by_edge[&(a.min(b), a.max(b))];
                if shared.len() != 2 {
                    continue;
                }
                let u = if shared[0] == t { shared[1] } else { shared[0] };
                // u agrees when it runs the edge b → a.
                let runs_ab = runs(tris[u], a, b);
                if part[u] == usize::MAX {
                    part[u] = parts;
                    flip[u] = runs_ab;
                    stack.push(u);
                }
            }
        }
        parts += 1;
    }
    // Count disagreements against the file's winding, part by part: the
    // smaller set of a part is what was inconsistent.
    let mut flipped_in = vec![0usize; parts];
    let mut size = vec![0usize; parts];
    for t in 0..tris.len() {
        size[part[t]] += 1;
        flipped_in[part[t]] += flip[t] as usize;
    }
    for p in 0..parts {
        inconsistent += flipped_in[p].min(size[p] - flipped_in[p]);
    }
    // The lumen's side of each part from its capped signed volume.
    let mut undecided_parts = 0;
    let mut undecided = vec![false; tris.len()];
    for p in 0..parts {
        let members: Vec<usize> = (0..tris.len()).filter(|&t| part[t] == p).collect();
        let oriented_tris: Vec<[usize; 3]> = members
            .iter()
            .map(|&t| oriented(tris[t], flip[t]))
            .collect();
        let (volume, area) = capped_volume(nodes, &oriented_tris);
        // A part enclosing less than a thousandth of a sphere of its area
        // has no inside to speak of.
        if volume.abs() <= 1e-3 * area.powf(1.5) {
            undecided_parts += 1;
            for &t in &members {
                undecided[t] = true;
            }
            // Keep the file's winding for the majority of the part.
            if flipped_in[p] * 2 > size[p] {
                for &t in &members {
                    flip[t] = !flip[t];
                }
            }
            continue;
        }
        if volume > 0.0 {
            // Normals point out of the enclosed volume: away from the lumen.
            for &t in &members {
                flip[t] = !flip[t];
            }
        }
    }
    LumenWinding {
        flip,
        inconsistent,
        undecided_parts,
        non_manifold_edges,
        undecided,
    }
}

fn oriented(t: [usize; 3], flip: bool) -> [usize; 3] {
    if flip {
        [t[0], t[2], t[1]]
    } else {
        t
    }
}

/// Whether triangle `t` runs the edge `a → b` (in its own winding).
fn runs(t: [usize; 3], a: usize, b: usize) -> bool {
    (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b)
}

/// Signed volume enclosed by `tris` once each open rim is capped by a fan
/// from its centroid, and the surface's area. Positive when the normals
/// point out of the enclosed volume.
pub fn capped_volume(nodes: &[Vec3], tris: &[[usize; 3]]) -> (Real, Real) {
    let mut count: HashMap<(usize, usize), i32> = HashMap::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            *count.entry((a.min(b), a.max(b))).or_default() += 1;
        }
    }
    // Boundary edges as their triangle runs them; their rims by union-find
    // of the rim vertices.
    let mut boundary = Vec::new();
    for t in tris {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if count[&(a.min(b), a.max(b))] == 1 {
                boundary.push((a, b));
            }
        }
    }
    let mut parent: HashMap<usize, usize> = HashMap::new();
    fn find(parent: &mut HashMap<usize, usize>, v: usize) -> usize {
        let p = *parent.entry(v).or_insert(v);
        if p == v {
            return v;
        }
        let r = find(parent, p);
        parent.insert(v, r);
        r
    }
    for &(a, b) in &boundary {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent.insert(ra, rb);
        }
    }
    let mut centroid: HashMap<usize, (Vec3, Real)> = HashMap::new();
    let vertices: Vec<usize> = parent.keys().copied().collect();
    for v in vertices {
        let r = find(&mut parent, v);
        let e = centroid.entry(r).or_insert((Vec3::zeros(), 0.0));
        e.0 += nodes[v];
        e.1 += 1.0;
    }
    // Volumes about the surface's mean point (round-off stays relative).
    let origin =
        tris.iter().flatten().map(|&i| nodes[i]).sum::<Vec3>() / (3 * tris.len()).max(1) as Real;
    let tet =
        |a: Vec3, b: Vec3, c: Vec3| (a - origin).dot(&(b - origin).cross(&(c - origin))) / 6.0;
    let mut volume = 0.0;
    let mut area = 0.0;
    for t in tris {
        let [a, b, c] = t.map(|i| nodes[i]);
        volume += tet(a, b, c);
        area += 0.5 * (b - a).cross(&(c - a)).norm();
    }
    for &(a, b) in &boundary {
        let r = find(&mut parent, a);
        let (sum, n) = centroid[&r];
        // The cap runs the rim edge the other way: b → a → centre.
        volume += tet(nodes[b], nodes[a], sum / n);
    }
    (volume, area)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate::{tube_tri, TubeSpec};

    fn tube() -> crate::mesh::TriMesh {
        tube_tri(&TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.03,
            around: 12,
            along: 8,
            through: 1,
            bend_radius: None,
            order: 1,
        })
    }

    #[test]
    fn the_generated_tube_is_already_wound_towards_its_lumen() {
        let m = tube();
        let w = lumen_winding(&m.nodes, &m.tris);
        assert!(w.flip.iter().all(|f| !f), "{w:?}");
        assert_eq!(
            (w.inconsistent, w.undecided_parts, w.non_manifold_edges),
            (0, 0, 0)
        );
    }

    #[test]
    fn outward_and_mixed_windings_are_turned_towards_the_lumen() {
        let m = tube();
        let outward: Vec<[usize; 3]> = m.tris.iter().map(|t| [t[0], t[2], t[1]]).collect();
        let w = lumen_winding(&m.nodes, &outward);
        assert!(w.flip.iter().all(|f| *f));
        assert_eq!(w.inconsistent, 0);
        // Every third triangle reversed: made consistent, and counted.
        let mixed: Vec<[usize; 3]> = m
            .tris
            .iter()
            .enumerate()
            .map(|(k, t)| if k % 3 == 0 { [t[0], t[2], t[1]] } else { *t })
            .collect();
        let w = lumen_winding(&m.nodes, &mixed);
        assert_eq!(w.inconsistent, m.tris.len().div_ceil(3));
        for (k, f) in w.flip.iter().enumerate() {
            assert_eq!(*f, k % 3 == 0, "triangle {k}");
        }
    }
}
