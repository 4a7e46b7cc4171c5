//! Isotropic remeshing of a lumen surface to a target edge length, so a
//! segmentation of tens of thousands of triangles becomes a mesh that
//! steps at haptic rate, with triangles good enough to extrude into
//! tetrahedra.
//!
//! The method of Botsch & Kobbelt ("A remeshing approach to multiresolution
//! modeling", SGP 2004): repeat (split edges longer than 4/3 L, collapse
//! edges shorter than 4/5 L, flip edges where that raises the smaller
//! angle, smooth each vertex tangentially and project it back onto the
//! input surface). Open rims are kept: their vertices only move along the
//! rim (a rim edge collapses into one of its ends), so a clamp placed on a
//! cut end still finds it. A collapse that would fold a triangle, create a
//! long edge or break the surface's topology (the link condition) is not
//! made.
//!
//! Written here rather than taken from a crate: meshopt (meshoptimizer)
//! simplifies by quadric error for appearance, with no edge-length target
//! and no guard on the triangles' quality, which the wall's elements need;
//! no maintained Rust crate offers isotropic remeshing.

use crate::mesh::TriMesh;
use crate::{Real, Vec3};
use std::collections::HashMap;

/// Rounds of split, collapse, flip and smooth: Botsch & Kobbelt report
/// convergence in 5–10.
const ROUNDS: usize = 8;
/// A collapse or flip must leave triangles whose quality
/// (4√3 area / Σ edge², 1 for equilateral) is at least this, or no worse
/// than before.
const MIN_QUALITY: Real = 0.3;
/// Two triangles are flipped only when their normals are within ~18°, so
/// that flips do not cut across a fold of the vessel.
const FLIP_COS: Real = 0.95;
/// A collapse must not turn a triangle's normal by more than 60°.
const FOLD_COS: Real = 0.5;

/// The surface remeshed towards edges of length `target` (same unit as its
/// coordinates). The surface must be a manifold with consistent winding
/// (what `clean` returns).
pub fn remesh(surface: &TriMesh, target: Real) -> TriMesh {
    let mut w = Work::new(surface);
    let reference = Projector::new(surface, target);
    let (low, high) = (0.8 * target, 4.0 / 3.0 * target);
    for _ in 0..ROUNDS {
        w.split_long(high);
        w.collapse_short(low, high);
        w.flip_edges();
        w.smooth(&reference);
    }
    w.into_mesh()
}

/// The surface being remeshed: triangles may die, vertices may die.
struct Work {
    nodes: Vec<Vec3>,
    tris: Vec<[usize; 3]>,
    alive: Vec<bool>,
    /// Per vertex: its live triangles.
    around: Vec<Vec<usize>>,
    /// Per vertex: on an open rim.
    rim: Vec<bool>,
    dead: Vec<bool>,
}

impl Work {
    fn new(s: &TriMesh) -> Self {
        let mut around = vec![Vec::new(); s.nodes.len()];
        for (f, t) in s.tris.iter().enumerate() {
            for &i in t {
                around[i].push(f);
            }
        }
        let mut rim = vec![false; s.nodes.len()];
        for [a, b] in s.boundary_edges() {
            rim[a] = true;
            rim[b] = true;
        }
        Work {
            nodes: s.nodes.clone(),
            tris: s.tris.clone(),
            alive: vec![true; s.tris.len()],
            around,
            rim,
            dead: vec![false; s.nodes.len()],
        }
    }

    /// Live edges `[a, b]`, `a < b`, each once.
    fn edges(&self) -> Vec<[usize; 2]> {
        let mut e: Vec<[usize; 2]> = (0..self.tris.len())
            .filter(|&f| self.alive[f])
            .flat_map(|f| {
                let t = self.tris[f];
                (0..3).map(move |k| {
                    let (a, b) = (t[k], t[(k + 1) % 3]);
                    [a.min(b), a.max(b)]
                })
            })
            .collect();
        e.sort_unstable();
        e.dedup();
        e
    }

    fn len(&self, [a, b]: [usize; 2]) -> Real {
        (self.nodes[a] - self.nodes[b]).norm()
    }

    /// The live triangles on edge `a–b`.
    fn on_edge(&self, a: usize, b: usize) -> Vec<usize> {
        self.around[a]
            .iter()
            .copied()
            .filter(|&f| self.tris[f].contains(&b))
            .collect()
    }

    fn neighbours(&self, v: usize) -> Vec<usize> {
        let mut n: Vec<usize> = self.around[v]
            .iter()
            .flat_map(|&f| self.tris[f])
            .filter(|&u| u != v)
            .collect();
        n.sort_unstable();
        n.dedup();
        n
    }

    fn split_long(&mut self, high: Real) {
        let mut long: Vec<[usize; 2]> = self
            .edges()
            .into_iter()
            .filter(|&e| self.len(e) > high)
            .collect();
        long.sort_by(|x, y| self.len(*y).total_cmp(&self.len(*x)));
        for [a, b] in long {
            if self.len([a, b]) > high {
                self.split(a, b);
            }
        }
    }

    /// Puts a vertex at the middle of `a–b` and splits its triangles in two.
    fn split(&mut self, a: usize, b: usize) {
        let faces = self.on_edge(a, b);
        if faces.is_empty() {
            return;
        }
        let m = self.nodes.len();
        self.nodes.push(0.5 * (self.nodes[a] + self.nodes[b]));
        self.rim.push(faces.len() == 1);
        self.dead.push(false);
        self.around.push(Vec::new());
        for f in faces {
            let t = self.tris[f];
            let k = (0..3)
                .find(|&k| {
                    let (x, y) = (t[k], t[(k + 1) % 3]);
                    (x == a && y == b) || (x == b && y == a)
                })
                .expect("the triangle holds the edge");
            let (x, y, c) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            let g = self.tris.len();
            self.tris[f] = [x, m, c];
            self.tris.push([m, y, c]);
            self.alive.push(true);
            self.around[y].retain(|&h| h != f);
            self.around[y].push(g);
            self.around[c].push(g);
            self.around[m].extend([f, g]);
        }
    }

    fn collapse_short(&mut self, low: Real, high: Real) {
        for _ in 0..20 {
            let mut short: Vec<[usize; 2]> = self
                .edges()
                .into_iter()
                .filter(|&e| self.len(e) < low)
                .collect();
            short.sort_by(|x, y| self.len(*x).total_cmp(&self.len(*y)));
            let mut done = 0;
            for [a, b] in short {
                if self.dead[a] || self.dead[b] || self.len([a, b]) >= low {
                    continue;
                }
                done += self.try_collapse(a, b, high) as usize;
            }
            if done == 0 {
                break;
            }
        }
    }

    /// Merges `a` and `b` if that keeps the surface valid and good.
    fn try_collapse(&mut self, a: usize, b: usize, high: Real) -> bool {
        let faces = self.on_edge(a, b);
        let rim_edge = faces.len() == 1;
        if faces.is_empty() || faces.len() > 2 {
            return false;
        }
        // Where the merged vertex goes: a rim vertex stays put.
        let (keep, gone, at) = match (self.rim[a], self.rim[b]) {
            (false, false) => (a, b, 0.5 * (self.nodes[a] + self.nodes[b])),
            (true, false) => (a, b, self.nodes[a]),
            (false, true) => (b, a, self.nodes[b]),
            (true, true) if rim_edge => (a, b, self.nodes[a]),
            (true, true) => return false, // would pinch the surface across
        };
        // Link condition: the two ends share exactly the edge's opposite vertices.
        let (na, nb) = (self.neighbours(a), self.neighbours(b));
        let common = na.iter().filter(|v| nb.contains(v)).count();
        if common != faces.len() {
            return false;
        }
        let survivors: Vec<usize> = self.around[a]
            .iter()
            .chain(&self.around[b])
            .copied()
            .filter(|f| !faces.contains(f))
            .collect();
        for &f in &survivors {
            let old = self.tris[f].map(|i| self.nodes[i]);
            let new = self.tris[f].map(|i| if i == a || i == b { at } else { self.nodes[i] });
            let (n0, n1) = (normal(old), normal(new));
            if !(n0.norm() > 0.0 && n1.norm() > 0.0)
                || n0.normalize().dot(&n1.normalize()) < FOLD_COS
                || quality(new) < MIN_QUALITY.min(quality(old))
            {
                return false;
            }
            if new.iter().any(|p| (p - at).norm() > high) {
                return false;
            }
        }
        for &f in &faces {
            self.alive[f] = false;
            for i in self.tris[f] {
                self.around[i].retain(|&g| g != f);
            }
        }
        let moved = std::mem::take(&mut self.around[gone]);
        for f in moved {
            for i in self.tris[f].iter_mut() {
                if *i == gone {
                    *i = keep;
                }
            }
            self.around[keep].push(f);
        }
        self.nodes[keep] = at;
        self.dead[gone] = true;
        true
    }

    /// Flips interior edges where the two new triangles' worse angle beats
    /// the old ones'.
    fn flip_edges(&mut self) {
        for [a, b] in self.edges() {
            let faces = self.on_edge(a, b);
            if faces.len() != 2 {
                continue;
            }
            // f runs a → b; g runs b → a.
            let (f, g) = if runs(self.tris[faces[0]], a, b) {
                (faces[0], faces[1])
            } else {
                (faces[1], faces[0])
            };
            let c = opposite(self.tris[f], a, b);
            let d = opposite(self.tris[g], a, b);
            if c == d || self.neighbours(c).contains(&d) {
                continue;
            }
            // Each end keeps at least three triangles (two on a rim).
            let min_left = |v: usize| if self.rim[v] { 2 } else { 3 };
            if self.around[a].len() <= min_left(a) || self.around[b].len() <= min_left(b) {
                continue;
            }
            let p = |i: usize| self.nodes[i];
            let (old1, old2) = ([p(a), p(b), p(c)], [p(b), p(a), p(d)]);
            let (new1, new2) = ([p(a), p(d), p(c)], [p(d), p(b), p(c)]);
            let (m1, m2) = (normal(old1), normal(old2));
            if !(m1.norm() > 0.0 && m2.norm() > 0.0)
                || m1.normalize().dot(&m2.normalize()) < FLIP_COS
            {
                continue;
            }
            let before = min_angle(old1).min(min_angle(old2));
            let after = min_angle(new1).min(min_angle(new2));
            let mean = m1 + m2;
            if after <= before + 1e-3
                || normal(new1).dot(&mean) <= 0.0
                || normal(new2).dot(&mean) <= 0.0
            {
                continue;
            }
            self.tris[f] = [a, d, c];
            self.tris[g] = [d, b, c];
            self.around[a].retain(|&h| h != g);
            self.around[b].retain(|&h| h != f);
            self.around[c].push(g);
            self.around[d].push(f);
        }
    }

    /// Moves each inner vertex half-way to its neighbours' centroid within
    /// its tangent plane, then back onto the input surface.
    fn smooth(&mut self, reference: &Projector) {
        let moved: Vec<(usize, Vec3)> = (0..self.nodes.len())
            .filter(|&v| !self.dead[v] && !self.rim[v] && !self.around[v].is_empty())
            .map(|v| {
                let nb = self.neighbours(v);
                let centroid: Vec3 =
                    nb.iter().map(|&u| self.nodes[u]).sum::<Vec3>() / nb.len() as Real;
                let n: Vec3 = self.around[v]
                    .iter()
                    .map(|&f| normal(self.tris[f].map(|i| self.nodes[i])))
                    .sum();
                let d = centroid - self.nodes[v];
                let d = match n.try_normalize(0.0) {
                    Some(n) => d - n * n.dot(&d),
                    None => d,
                };
                (v, reference.project(self.nodes[v] + 0.5 * d))
            })
            .collect();
        for (v, p) in moved {
            // A move that folds a triangle is not made.
            let folds = self.around[v].iter().any(|&f| {
                let old = self.tris[f].map(|i| self.nodes[i]);
                let new = self.tris[f].map(|i| if i == v { p } else { self.nodes[i] });
                normal(old).dot(&normal(new)) <= 0.0
            });
            if !folds {
                self.nodes[v] = p;
            }
        }
    }

    fn into_mesh(self) -> TriMesh {
        let mut index = vec![usize::MAX; self.nodes.len()];
        let mut nodes = Vec::new();
        let mut tris = Vec::new();
        for (f, t) in self.tris.iter().enumerate() {
            if !self.alive[f] {
                continue;
            }
            tris.push(t.map(|i| {
                if index[i] == usize::MAX {
                    index[i] = nodes.len();
                    nodes.push(self.nodes[i]);
                }
                index[i]
            }));
        }
        TriMesh::new(nodes, tris)
    }
}

/// Twice the area times the unit normal.
fn normal([a, b, c]: [Vec3; 3]) -> Vec3 {
    (b - a).cross(&(c - a))
}

/// 4√3 area / Σ edge²: 1 for an equilateral triangle, 0 for a degenerate one.
pub(crate) fn quality(t: [Vec3; 3]) -> Real {
    let [a, b, c] = t;
    let sum = (b - a).norm_squared() + (c - b).norm_squared() + (a - c).norm_squared();
    if sum > 0.0 {
        2.0 * (3.0 as Real).sqrt() * normal(t).norm() / sum
    } else {
        0.0
    }
}

fn min_angle([a, b, c]: [Vec3; 3]) -> Real {
    let angle = |p: Vec3, q: Vec3, r: Vec3| (q - p).angle(&(r - p));
    angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
}

fn runs(t: [usize; 3], a: usize, b: usize) -> bool {
    (0..3).any(|k| t[k] == a && t[(k + 1) % 3] == b)
}

fn opposite(t: [usize; 3], a: usize, b: usize) -> usize {
    *t.iter()
        .find(|&&i| i != a && i != b)
        .expect("a triangle has a third vertex")
}

/// Closest points on the input surface, through a hash grid of its
/// triangles.
pub(crate) struct Projector {
    nodes: Vec<Vec3>,
    tris: Vec<[usize; 3]>,
    cell: Real,
    grid: HashMap<[i64; 3], Vec<usize>>,
}

impl Projector {
    /// A grid of cell `cell`: points are looked up within a cell of it.
    pub(crate) fn new(s: &TriMesh, cell: Real) -> Self {
        let cell = cell.max(Real::MIN_POSITIVE);
        let key = |p: Vec3| (p / cell).map(|c| c.floor() as i64);
        let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
        for (f, t) in s.tris.iter().enumerate() {
            let p = t.map(|i| s.nodes[i]);
            let lo = key(p[0].inf(&p[1]).inf(&p[2]));
            let hi = key(p[0].sup(&p[1]).sup(&p[2]));
            for x in lo.x..=hi.x {
                for y in lo.y..=hi.y {
                    for z in lo.z..=hi.z {
                        grid.entry([x, y, z]).or_default().push(f);
                    }
                }
            }
        }
        Projector {
            nodes: s.nodes.clone(),
            tris: s.tris.clone(),
            cell,
            grid,
        }
    }

    /// The closest point of the triangles within a cell of `p`; `p` itself
    /// when there are none (the vertex has not moved that far).
    fn project(&self, p: Vec3) -> Vec3 {
        self.closest(p).map_or(p, |(_, q)| q)
    }

    /// The triangle within a cell of `p` closest to it, and the point.
    pub(crate) fn closest(&self, p: Vec3) -> Option<(usize, Vec3)> {
        let k = (p / self.cell).map(|c| c.floor() as i64);
        let mut best: Option<(Real, usize, Vec3)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let Some(list) = self.grid.get(&[k.x + dx, k.y + dy, k.z + dz]) else {
                        continue;
                    };
                    for &f in list {
                        let q = closest_on_triangle(p, self.tris[f].map(|i| self.nodes[i]));
                        let d = (q - p).norm_squared();
                        if best.is_none_or(|(b, _, _)| d < b) {
                            best = Some((d, f, q));
                        }
                    }
                }
            }
        }
        best.map(|(_, f, q)| (f, q))
    }

    /// The triangle's vertices and `q`'s barycentric weights in it.
    pub(crate) fn weights(&self, f: usize, q: Vec3) -> ([usize; 3], [Real; 3]) {
        let t = self.tris[f];
        let [a, b, c] = t.map(|i| self.nodes[i]);
        let (v0, v1, v2) = (b - a, c - a, q - a);
        let (d00, d01, d11) = (v0.dot(&v0), v0.dot(&v1), v1.dot(&v1));
        let (d20, d21) = (v2.dot(&v0), v2.dot(&v1));
        let den = d00 * d11 - d01 * d01;
        if !(den > 0.0) {
            return (t, [1.0, 0.0, 0.0]);
        }
        let v = (d11 * d20 - d01 * d21) / den;
        let w = (d00 * d21 - d01 * d20) / den;
        (t, [1.0 - v - w, v, w])
    }
}

/// The point of triangle `abc` closest to `p` (Ericson, *Real-Time
/// Collision Detection*, 5.1.5: by the Voronoi region of `p`).
pub(crate) fn closest_on_triangle(p: Vec3, [a, b, c]: [Vec3; 3]) -> Vec3 {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(&ap), ac.dot(&ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(&bp), ac.dot(&bp));
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(&cp), ac.dot(&cp));
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}
