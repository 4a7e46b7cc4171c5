//! The vessel's own wall as the lumen an instrument lies in: the
//! collision surface of the wall's mesh (its inner boundary, or a membrane
//! with its half-thickness), as it deforms.
//!
//! A node's wall is the nearest triangle within reach (its radius, the
//! membrane's offset and the margin), found through the surface's
//! bounding-volume tree; the depth is measured along that triangle's
//! normal turned into the lumen. Which side is the lumen is read once,
//! from a point known to be in it (the introducer's entry): triangle
//! winding differs between generators and files. On a face the normal is
//! the face's and does not turn as a node slides; nearest an edge or a
//! corner it is the direction from that point to the node, which turns
//! continuously from one face's normal to the next.

use std::cell::RefCell;

use super::lumen::{Lumen, WallPoint};
use crate::collision::{point_triangle, triangle_normal, Aabb, CollisionSurface, Feature};
use crate::physics::contact::ContactPoint;
use crate::{Mat3, Real, Vec3};

/// A collision surface seen from its lumen.
pub struct SurfaceLumen<'a> {
    surface: &'a CollisionSurface,
    /// +1 when the triangles' normals point into the lumen, −1 when out.
    side: Real,
    scratch: RefCell<Vec<u32>>,
}

impl<'a> SurfaceLumen<'a> {
    /// The surface, its lumen the side `inside` is on; `None` when the
    /// surface has no triangle near enough to tell.
    pub fn new(surface: &'a CollisionSurface, inside: Vec3) -> Option<SurfaceLumen<'a>> {
        // The tree's query fills no more than the capacity (it never
        // allocates): room for every triangle.
        Self::with_scratch(surface, inside, Vec::with_capacity(surface.triangles.len()))
    }

    /// [`SurfaceLumen::new`] with the queries' candidates in `scratch`
    /// (kept from tick to tick: given room for every triangle, nothing is
    /// allocated).
    pub fn with_scratch(
        surface: &'a CollisionSurface,
        inside: Vec3,
        mut scratch: Vec<u32>,
    ) -> Option<SurfaceLumen<'a>> {
        scratch.reserve(surface.triangles.len().saturating_sub(scratch.len()));
        let mut lumen = SurfaceLumen {
            surface,
            side: 1.0,
            scratch: RefCell::new(scratch),
        };
        let (t, point) = surface.nearest_point(inside, &mut lumen.scratch.borrow_mut())?;
        let n = lumen.triangle_normal(t);
        lumen.side = if (inside - point.point).dot(&n) >= 0.0 {
            1.0
        } else {
            -1.0
        };
        Some(lumen)
    }

    /// The candidates' storage, back for the next tick.
    pub fn into_scratch(self) -> Vec<u32> {
        self.scratch.into_inner()
    }

    /// The wall's point nearest `centre` as a spread over the mechanical
    /// nodes (where a rod's force on the wall goes).
    pub fn spread_at(&self, centre: &Vec3) -> Option<ContactPoint> {
        self.surface
            .nearest(*centre, &mut self.scratch.borrow_mut())
    }

    fn triangle_normal(&self, t: usize) -> Vec3 {
        let tri = self.surface.triangles[t];
        let p = &self.surface.positions;
        triangle_normal([p[tri[0]], p[tri[1]], p[tri[2]]])
    }
}

impl Lumen for SurfaceLumen<'_> {
    fn wall_near(&self, centre: &Vec3, radius: Real, margin: Real) -> Option<WallPoint> {
        // Three radii: a node pushed deeper than its own radius behind the
        // surface (a hard push, a fast wall) is still found, and pushed back.
        let reach = 3.0 * radius + self.surface.offset + margin;
        let mut scratch = self.scratch.borrow_mut();
        scratch.clear();
        self.surface
            .tree
            .query(&Aabb::of_points([*centre]).inflate(reach), &mut scratch);
        let p = &self.surface.positions;
        let mut best: Option<(Real, usize, Vec3, Feature)> = None;
        for &t in scratch.iter() {
            let tri = self.surface.triangles[t as usize];
            let tp = point_triangle(*centre, p[tri[0]], p[tri[1]], p[tri[2]]);
            let d = (tp.point - centre).norm();
            if best.is_none_or(|b| d < b.0) {
                best = Some((d, t as usize, tp.point, tp.feature));
            }
        }
        let (_, t, point, feature) = best?;
        let face = self.triangle_normal(t) * self.side;
        let offset = self.surface.offsets.at(t);
        let off = centre - point;
        let distance = off.norm();
        let in_front = off.dot(&face) > 1e-9 * distance.max(radius);
        // Nearest an edge or corner in front of the node, the normal is the
        // direction from it (continuous from face to face); its turning is
        // left out of the tangent: on a facet's diagonal it does not turn at
        // all, and on a ridge seen from the lumen it would be a negative
        // stiffness (the step's matrix lost definiteness on it).
        let (normal, gap) = match feature {
            Feature::Edge(_) | Feature::Vertex(_) if in_front => (off / distance, distance),
            _ => (face, off.dot(&face)),
        };
        let depth = radius + offset - gap;
        (depth > -margin).then_some(WallPoint {
            depth,
            normal,
            normal_gradient: Mat3::zeros(),
        })
    }
}
