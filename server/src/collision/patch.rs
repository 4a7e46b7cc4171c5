//! `ContactPatch`: a contact's force spread over the tool's footprint on
//! the wall instead of onto the one triangle nearest to the tool.
//!
//! **Why.** A force at a point of an elastic solid dents it without bound
//! as the mesh is refined (the displacement under a point load in 3-D
//! goes like `1/r`): spread barycentrically onto one triangle, the wall's
//! compliance under the tool, and so the force the surgeon feels, grows
//! with every refinement and has no mesh-converged value (measured on the
//! probe trace: 22.8 → 14.2 → 7.4 mN from 468 to 17.6k nodes). A real tip
//! presses a patch. Spread over a disc of radius `a` with a smooth bell
//! `p(r) ∝ (1 − r²/a²)²` (zero, with zero slope, at the rim: a tool that
//! slides moves its force smoothly from vertex to vertex), the load
//! converges to a continuum traction and the felt force to a limit, like
//! the wall's own stiffness does. The footprint is fixed, not Hertz's
//! `√(Rδ)` that grows with the dent: the user gives it (`[tool]
//! patch_radius`), as the size of the tip's contact.
//!
//! **The spread.** Around the contact's nearest point `q`, every surface
//! vertex within `a` of it on triangles facing the same way as the
//! contact's own (normals within 60°: the far side of a thin wall or of
//! a narrow lumen is not in the patch) gets weight
//! `A_v (1 − r_v²/a²)²`, `A_v` the vertex's rest area (a third of its
//! triangles'), normalised to sum 1. On a mesh too coarse to resolve the
//! disc the patch's mass `M = Σ A_v (…)²` falls short of the exact
//! `∫ (1 − r²/a²)² dA = πa²/3`; the spread is then blended with the
//! point's barycentric one by `θ = min(1, 2M / (πa²/3))`, so that it
//! tends to the point contact continuously as a vertex leaves the disc,
//! and a patch the mesh resolves is pure patch. Every weight is ≥ 0 and
//! continuous in `q`: a sliding tool's force does not jump.
//!
//! The force direction stays the contact's normal; the depth is still the
//! tool's penetration at `q`, linearised through the patch's mean motion,
//! so that the contact energy `½ k d²` and its gradient stay consistent.

use super::bvh::Aabb;
use super::closest::TrianglePoint;
use super::mapping::triangle_normal;
use super::surface::CollisionSurface;
use crate::physics::contact::{ContactPoint, MAX_CONTACT_NODES};
use crate::Real;

/// Triangles facing within this angle's cosine of the contact's own are
/// part of its patch.
const FACING: Real = 0.5;

#[derive(Debug, Clone)]
pub struct ContactPatch {
    /// m (in the surface's coordinates).
    pub radius: Real,
    /// Each surface vertex's rest area: a third of its triangles'.
    area: Vec<Real>,
    /// Scratch: candidate triangles, the patch's vertices and weights,
    /// and a mark per vertex (cleared after each use).
    candidates: Vec<u32>,
    members: Vec<(u32, Real)>,
    marked: Vec<bool>,
}

impl ContactPatch {
    pub fn new(surface: &CollisionSurface, radius: Real) -> Self {
        let mut area = vec![0.0; surface.vertex_count()];
        for t in &surface.triangles {
            let [a, b, c] = t.map(|v| surface.positions[v]);
            let third = (b - a).cross(&(c - a)).norm() / 6.0;
            for &v in t {
                area[v] += third;
            }
        }
        ContactPatch {
            radius,
            area,
            candidates: Vec::with_capacity(surface.triangles.len()),
            members: Vec::with_capacity(surface.vertex_count()),
            marked: vec![false; surface.vertex_count()],
        }
    }

    /// The footprint of a contact at point `tp` of triangle `tri`: the
    /// blend `θ` and the patch's surface vertices with their weights
    /// (summing to 1); the contact's spread is `(1 − θ)` of the point's
    /// barycentric one plus `θ` of these. Allocates nothing.
    fn footprint(
        &mut self,
        surface: &CollisionSurface,
        tri: u32,
        tp: &TrianglePoint,
    ) -> (Real, &[(u32, Real)]) {
        let a = self.radius;
        let q = tp.point;
        let own = triangle_normal(surface.triangles[tri as usize].map(|v| surface.positions[v]));
        self.candidates.clear();
        self.members.clear();
        // A query that overflows its buffer leaves the patch short, which
        // the blend below turns towards the point contact.
        let _ = surface
            .tree
            .query(&Aabb::of_points([q]).inflate(a), &mut self.candidates);
        let mut mass = 0.0;
        for &t in &self.candidates {
            let tv = surface.triangles[t as usize];
            if triangle_normal(tv.map(|v| surface.positions[v])).dot(&own) < FACING {
                continue;
            }
            for v in tv {
                if self.marked[v] {
                    continue;
                }
                self.marked[v] = true;
                let r2 = (surface.positions[v] - q).norm_squared() / (a * a);
                if r2 < 1.0 && self.members.len() < self.members.capacity() {
                    let w = self.area[v] * (1.0 - r2) * (1.0 - r2);
                    self.members.push((v as u32, w));
                    mass += w;
                }
            }
        }
        for &t in &self.candidates {
            for v in surface.triangles[t as usize] {
                self.marked[v] = false;
            }
        }
        let exact = std::f64::consts::PI * a * a / 3.0;
        let theta = (2.0 * mass / exact).min(1.0);
        if mass > 0.0 {
            for m in &mut self.members {
                m.1 /= mass;
            }
        }
        (theta, &self.members)
    }

    /// The spread of a contact at point `tp` of triangle `tri`, surface
    /// vertex by vertex: `(1 − θ)` of the point's barycentric weights and
    /// `θ` of the footprint's, each handed to `each(vertex, weight)`
    /// (a vertex may come twice). False if any `each` was. Allocates
    /// nothing.
    pub fn for_each_weight(
        &mut self,
        surface: &CollisionSurface,
        tri: u32,
        tp: &TrianglePoint,
        mut each: impl FnMut(usize, Real) -> bool,
    ) -> bool {
        let (theta, members) = self.footprint(surface, tri, tp);
        let corners = surface.triangles[tri as usize];
        let mut ok = true;
        if theta < 1.0 {
            for k in 0..3 {
                if tp.bary[k] != 0.0 {
                    ok &= each(corners[k], (1.0 - theta) * tp.bary[k]);
                }
            }
        }
        if theta > 0.0 {
            for &(v, w) in members {
                ok &= each(v as usize, theta * w);
            }
        }
        ok
    }

    /// Writes the spread of a contact at point `tp` of triangle `tri` onto
    /// `c`'s nodes. False when it needs more than [`MAX_CONTACT_NODES`].
    pub fn spread(
        &mut self,
        surface: &CollisionSurface,
        tri: u32,
        tp: &TrianglePoint,
        c: &mut ContactPoint,
    ) -> bool {
        self.for_each_weight(surface, tri, tp, |v, w| surface.spread_vertex(v, w, c))
    }

    /// The most mechanical nodes a patch centred on a surface vertex
    /// spreads onto, over every vertex of the rest surface: what a scene
    /// is checked against ([`MAX_CONTACT_NODES`]) when it is built.
    pub fn widest(&mut self, surface: &CollisionSurface) -> usize {
        let mut widest = 0;
        for (t, tri) in surface.triangles.iter().enumerate() {
            for (k, &v) in tri.iter().enumerate() {
                let mut bary = [0.0; 3];
                bary[k] = 1.0;
                let tp = TrianglePoint {
                    point: surface.positions[v],
                    bary,
                    feature: super::closest::Feature::Vertex(k as u8),
                };
                let mut c = ContactPoint::empty();
                if !self.spread(surface, t as u32, &tp, &mut c) {
                    return MAX_CONTACT_NODES + 1;
                }
                widest = widest.max(c.count);
            }
        }
        widest
    }
}

/// The contact at the surface point nearest to `p` (current positions),
/// spread over a patch of radius `a` (0: the point's barycentric spread):
/// what a tool touching there loads. For offline use (it allocates): the
/// compliance checks and the reduced model's build.
pub fn contact_nearest(
    surface: &CollisionSurface,
    p: crate::Vec3,
    a: Real,
) -> Option<ContactPoint> {
    let mut scratch = Vec::with_capacity(surface.triangles.len());
    let (t, tp) = surface.nearest_point(p, &mut scratch)?;
    let mut c = ContactPoint::empty();
    if a > 0.0 {
        let ok = ContactPatch::new(surface, a).spread(surface, t as u32, &tp, &mut c);
        c.point = tp.point;
        ok.then_some(c)
    } else {
        c.point = surface.spread_point(t, tp.bary, 1.0, &mut c)?;
        Some(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::closest::Feature;
    use crate::mesh::generate::{tube_tet, TubeSpec};
    use crate::mesh::Mesh;
    use crate::Vec3;

    fn tube(around: usize, along: usize) -> (CollisionSurface, Vec<Vec3>) {
        let spec = TubeSpec {
            inner_radius: 0.003,
            wall: 0.0006,
            length: 0.03,
            around,
            along,
            through: 1,
            bend_radius: None,
            order: 1,
        };
        let mesh = tube_tet(&spec);
        let nodes = mesh.nodes.clone();
        (CollisionSurface::of_mesh(&Mesh::Tet(mesh), 0.0), nodes)
    }

    /// The inner-wall point at angle 0, half-way along, as a triangle point.
    fn point_on(s: &CollisionSurface, z: Real) -> (u32, TrianglePoint) {
        let p = Vec3::new(0.0029, 0.0002, z);
        let mut best = (
            0,
            super::super::closest::point_triangle(p, p, p, p),
            Real::MAX,
        );
        for (t, tri) in s.triangles.iter().enumerate() {
            let [a, b, c] = tri.map(|v| s.positions[v]);
            let tp = super::super::closest::point_triangle(p, a, b, c);
            let d = (tp.point - p).norm();
            if d < best.2 {
                best = (t as u32, tp, d);
            }
        }
        (best.0, best.1)
    }

    #[test]
    fn a_resolved_patch_is_a_pure_bell_spread_and_a_tiny_one_is_the_point() {
        let (s, nodes) = tube(72, 60);
        let mut patch = ContactPatch::new(&s, 0.001);
        let (t, tp) = point_on(&s, 0.015);
        let mut c = ContactPoint::empty();
        assert!(patch.spread(&s, t, &tp, &mut c));
        // 72 around a 3 mm radius and 0.5 mm along: ~20 vertices within
        // 1 mm on the inner wall, none of the outer wall (0.6 mm away).
        assert!(c.count > 10, "{} nodes", c.count);
        let sum: Real = c.weights[..c.count].iter().sum();
        assert!((sum - 1.0).abs() < 1e-12, "weights sum to {sum}");
        assert!(c.weights[..c.count].iter().all(|&w| w >= 0.0));
        for &j in &c.nodes[..c.count] {
            let x = nodes[j as usize];
            let radial = (x.x * x.x + x.y * x.y).sqrt();
            assert!(
                (radial - 0.003).abs() < 1e-9,
                "node {j} is not on the inner wall"
            );
            assert!(
                (x - tp.point).norm() < 0.001,
                "node {j} is outside the patch"
            );
        }
        let mut tiny = ContactPatch::new(&s, 1e-6);
        let mut p = ContactPoint::empty();
        assert!(tiny.spread(&s, t, &tp, &mut p));
        let bary = tp.bary.iter().filter(|&&b| b != 0.0).count();
        assert_eq!(p.count, bary, "a patch far under the mesh is the point");
        if let Feature::Face = tp.feature {
            assert_eq!(p.count, 3);
        }
    }

    /// The largest change of a contact's node weights (sum of absolute
    /// changes) between neighbouring points of `steps` along 10 mm of the
    /// wall.
    fn largest_change(s: &CollisionSurface, patch: &mut ContactPatch, steps: usize) -> Real {
        let mut last: Option<Vec<Real>> = None;
        let mut worst: Real = 0.0;
        for i in 0..=steps {
            let z = 0.010 + 0.010 * i as Real / steps as Real;
            let (t, tp) = point_on(s, z);
            let mut c = ContactPoint::empty();
            assert!(patch.spread(s, t, &tp, &mut c));
            // Dense weights by mechanical node.
            let mut w = vec![0.0; 4 * s.vertex_count()];
            for k in 0..c.count {
                w[c.nodes[k] as usize] += c.weights[k];
            }
            if let Some(l) = &last {
                let jump: Real = w.iter().zip(l).map(|(a, b)| (a - b).abs()).sum();
                worst = worst.max(jump);
            }
            last = Some(w);
        }
        worst
    }

    #[test]
    fn the_spread_is_continuous_as_the_tool_slides() {
        // Coarse: the 1 mm patch is not resolved (2.5 mm cells along), so
        // the blend with the point spread is what keeps it continuous.
        let (s, _) = tube(18, 12);
        let mut patch = ContactPatch::new(&s, 0.001);
        let coarse = largest_change(&s, &mut patch, 400);
        let fine = largest_change(&s, &mut patch, 800);
        // A jump (a vertex entering the disc with its whole weight) moves
        // up to 2 in this measure however small the step; a continuous
        // spread changes in proportion to the step: halving it halves the
        // largest change (to within the sampling of the steepest place).
        assert!(coarse < 0.25, "largest change in a 25 µm step {coarse}");
        assert!(fine < 0.6 * coarse, "halving the step: {coarse} → {fine}");
    }
}
