//! `AabbTree`: a bounding-volume hierarchy of axis-aligned boxes over
//! primitives (triangles, tetrahedra), built once top-down on the rest
//! shape by median splits and *refitted* every step to the deformed shape —
//! O(n) with a small constant and no allocation, and the tree stays good
//! because a vessel wall deforms smoothly. Queries return the primitives
//! whose boxes overlap a box, into a caller's preallocated list.

use crate::{Real, Vec3};

/// Primitives per leaf.
const LEAF_SIZE: usize = 4;
/// Deepest tree a query walks (median splits: depth ≈ log₂(n / 4) + 1).
const MAX_DEPTH: usize = 64;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb {
    pub min: Vec3,
    pub max: Vec3,
}

impl Aabb {
    pub fn empty() -> Self {
        Aabb {
            min: Vec3::repeat(Real::INFINITY),
            max: Vec3::repeat(Real::NEG_INFINITY),
        }
    }

    pub fn of_points(points: impl IntoIterator<Item = Vec3>) -> Self {
        let mut b = Aabb::empty();
        for p in points {
            b.grow(p);
        }
        b
    }

    #[inline]
    pub fn grow(&mut self, p: Vec3) {
        self.min = self.min.inf(&p);
        self.max = self.max.sup(&p);
    }

    #[inline]
    pub fn merge(&self, o: &Aabb) -> Aabb {
        Aabb {
            min: self.min.inf(&o.min),
            max: self.max.sup(&o.max),
        }
    }

    #[inline]
    pub fn inflate(&self, r: Real) -> Aabb {
        Aabb {
            min: self.min - Vec3::repeat(r),
            max: self.max + Vec3::repeat(r),
        }
    }

    #[inline]
    pub fn overlaps(&self, o: &Aabb) -> bool {
        self.min.x <= o.max.x
            && o.min.x <= self.max.x
            && self.min.y <= o.max.y
            && o.min.y <= self.max.y
            && self.min.z <= o.max.z
            && o.min.z <= self.max.z
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    bounds: Aabb,
    /// Leaf: `first..first + count` in `order`; inner node: `count == 0`,
    /// children at `first` (left) and `right`.
    first: u32,
    count: u32,
    right: u32,
}

/// The tree. Node 0 is the root; children come after their parent, so a
/// reverse sweep refits bottom-up.
#[derive(Debug, Clone)]
pub struct AabbTree {
    nodes: Vec<Node>,
    /// Primitive indices, leaf by leaf.
    order: Vec<u32>,
}

impl AabbTree {
    /// Builds over primitives with corner lists `prims` at `points`.
    pub fn build<const N: usize>(points: &[Vec3], prims: &[[usize; N]]) -> Self {
        let centroids: Vec<Vec3> = prims
            .iter()
            .map(|p| p.iter().map(|&i| points[i]).sum::<Vec3>() / N as Real)
            .collect();
        let mut order: Vec<u32> = (0..prims.len() as u32).collect();
        let mut nodes = Vec::with_capacity(2 * prims.len() / LEAF_SIZE + 1);
        if !prims.is_empty() {
            split(&mut nodes, &mut order, 0, prims.len(), &centroids);
        }
        let mut tree = AabbTree { nodes, order };
        tree.refit(points, prims, 0.0);
        tree
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Recomputes every box for positions `points`, each leaf box grown by
    /// `margin`.
    pub fn refit<const N: usize>(&mut self, points: &[Vec3], prims: &[[usize; N]], margin: Real) {
        for k in (0..self.nodes.len()).rev() {
            let node = self.nodes[k];
            let bounds = if node.count > 0 {
                let mut b = Aabb::empty();
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    for &i in &prims[t as usize] {
                        b.grow(points[i]);
                    }
                }
                b.inflate(margin)
            } else {
                self.nodes[node.first as usize]
                    .bounds
                    .merge(&self.nodes[node.right as usize].bounds)
            };
            self.nodes[k].bounds = bounds;
        }
    }

    /// Appends to `out` every primitive whose box overlaps `query`, up to
    /// `out`'s capacity (never allocates). Returns false if some were left
    /// out for lack of room. Leaves are returned whole (their primitives'
    /// own boxes are not tested: the narrow phase rejects the few extra).
    pub fn query(&self, query: &Aabb, out: &mut Vec<u32>) -> bool {
        if self.nodes.is_empty() {
            return true;
        }
        let mut stack = [0u32; MAX_DEPTH];
        let mut top = 1;
        let mut complete = true;
        while top > 0 {
            top -= 1;
            let node = &self.nodes[stack[top] as usize];
            if !node.bounds.overlaps(query) {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    if out.len() == out.capacity() {
                        complete = false;
                        break;
                    }
                    out.push(t);
                }
            } else if top + 2 <= MAX_DEPTH {
                stack[top] = node.first;
                stack[top + 1] = node.right;
                top += 2;
            } else {
                complete = false;
            }
        }
        complete
    }

    /// The root box (the whole surface).
    pub fn bounds(&self) -> Option<Aabb> {
        self.nodes.first().map(|n| n.bounds)
    }
}

/// Builds the subtree over `order[lo..hi]` and returns its node index.
fn split(nodes: &mut Vec<Node>, order: &mut [u32], lo: usize, hi: usize, c: &[Vec3]) -> u32 {
    let me = nodes.len() as u32;
    nodes.push(Node {
        bounds: Aabb::empty(),
        first: lo as u32,
        count: (hi - lo) as u32,
        right: 0,
    });
    if hi - lo <= LEAF_SIZE {
        return me;
    }
    let b = Aabb::of_points(order[lo..hi].iter().map(|&t| c[t as usize]));
    let ext = b.max - b.min;
    let axis = if ext.x >= ext.y && ext.x >= ext.z {
        0
    } else if ext.y >= ext.z {
        1
    } else {
        2
    };
    let mid = (lo + hi) / 2;
    order[lo..hi].select_nth_unstable_by(mid - lo, |&p, &q| {
        c[p as usize][axis].total_cmp(&c[q as usize][axis])
    });
    let left = split(nodes, order, lo, mid, c);
    let right = split(nodes, order, mid, hi, c);
    nodes[me as usize].first = left;
    nodes[me as usize].count = 0;
    nodes[me as usize].right = right;
    me
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::generate::{tube_tri, TubeSpec};

    #[test]
    fn query_finds_every_overlapping_triangle_after_refit() {
        let spec = TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.03,
            around: 24,
            along: 20,
            through: 1,
            bend_radius: None,
            order: 1,
        };
        let m = tube_tri(&spec);
        let mut pts = m.nodes.clone();
        let mut tree = AabbTree::build(&pts, &m.tris);
        // Deform (a bulge) and refit: the tree must follow.
        for p in &mut pts {
            let s = 1.0 + 0.3 * (p.z * 200.0).sin();
            p.x *= s;
            p.y *= s;
        }
        tree.refit(&pts, &m.tris, 0.0);
        let q = Aabb {
            min: Vec3::new(0.001, -0.002, 0.01),
            max: Vec3::new(0.005, 0.002, 0.016),
        };
        let mut out = Vec::with_capacity(m.tris.len());
        assert!(tree.query(&q, &mut out));
        out.sort_unstable();
        let brute: Vec<u32> = (0..m.tris.len() as u32)
            .filter(|&t| Aabb::of_points(m.tris[t as usize].iter().map(|&i| pts[i])).overlaps(&q))
            .collect();
        // Leaves are tested whole: every overlapping triangle is returned,
        // with at most a leaf's worth of neighbours around each.
        assert!(!brute.is_empty());
        assert!(brute.iter().all(|t| out.binary_search(t).is_ok()));
        assert!(
            out.len() <= 2 * brute.len() + 4 * LEAF_SIZE,
            "{} vs {}",
            out.len(),
            brute.len()
        );
        // A full list reports that it left some out.
        let mut small = Vec::with_capacity(2);
        assert!(!tree.query(&q, &mut small) || brute.len() <= 2);
    }
}
