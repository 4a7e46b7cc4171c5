//! An instrument's bore as the lumen of the one inside it: a catheter's
//! inner wall around its centreline (the polyline of its nodes), for the
//! guidewire that slides in it. Past the catheter's tip (or behind its
//! entry node) there is no bore: the wire is out of the catheter there.
//! And the other way round ([`WireInBore`]): the wire inside, seen from
//! the catheter's nodes, pressing its bore's wall outwards.

use super::lumen::{Lumen, WallPoint};
use super::rod::Rod;
use crate::{Mat3, Real, Vec3};

/// The bore of `outer`, of radius `radius` (m).
pub struct Bore<'a> {
    pub outer: &'a Rod,
    pub radius: Real,
}

/// Where on a rod's centreline a point is nearest: the segment, how far along
/// it (0 … 1), the point and the unit tangent.
#[derive(Debug, Clone, Copy)]
pub struct OnBore {
    pub segment: usize,
    pub along: Real,
    pub point: Vec3,
    pub tangent: Vec3,
}

impl Bore<'_> {
    /// The centreline point nearest `p`, if `p` lies beside the bore (not
    /// past either end).
    pub fn nearest(&self, p: &Vec3) -> Option<OnBore> {
        nearest_on(self.outer, p)
    }
}

/// The point of `rod`'s centreline (the polyline of its nodes) nearest
/// `p`, if `p` lies beside it (not past either end).
fn nearest_on(rod: &Rod, p: &Vec3) -> Option<OnBore> {
    let x = rod.positions();
    let mut best: Option<(Real, OnBore)> = None;
    for s in 0..x.len().saturating_sub(1) {
        let (a, b) = (x[s], x[s + 1]);
        let ab = b - a;
        let length2 = ab.norm_squared();
        let t = ((p - a).dot(&ab) / length2).clamp(0.0, 1.0);
        let c = a + ab * t;
        let d = (p - c).norm_squared();
        if best.as_ref().is_none_or(|(bd, _)| d < *bd) {
            let on = OnBore {
                segment: s,
                along: t,
                point: c,
                tangent: ab / length2.sqrt(),
            };
            best = Some((d, on));
        }
    }
    let (_, on) = best?;
    let last = x.len() - 2;
    let beyond = (on.segment == 0 && on.along <= 0.0) || (on.segment == last && on.along >= 1.0);
    (!beyond).then_some(on)
}

/// A wall met across a line of tangent `t` at `distance` from it: the
/// normal turns as the node moves round the line, `−(I − n nᵀ − t tᵀ)/ρ`.
fn round_wall(depth: Real, normal: Vec3, t: Vec3, distance: Real) -> WallPoint {
    let round = Mat3::identity() - normal * normal.transpose() - t * t.transpose();
    WallPoint {
        depth,
        normal,
        normal_gradient: -round / distance,
    }
}

impl Lumen for Bore<'_> {
    /// As for a round tube: the normal points back to the centreline and
    /// turns as the node moves round it, `−(I − n nᵀ − t tᵀ)/ρ`.
    fn wall_near(&self, centre: &Vec3, radius: Real, margin: Real) -> Option<WallPoint> {
        let on = self.nearest(centre)?;
        let off = centre - on.point;
        let distance = off.norm();
        let depth = distance + radius - self.radius;
        (depth > -margin && distance > 0.0)
            .then(|| round_wall(depth, -off / distance, on.tangent, distance))
    }
}

/// The wire in a catheter's bore as the catheter's nodes meet it: where
/// the wire lies off the catheter's axis by more than the clearance
/// (the bore's radius less the wire's), it presses the bore's wall
/// outwards, towards itself. The catheter's step sees the wire where the
/// last step left it, as the wire's step sees the bore: each side
/// resolves the overlap with its own implicit penalty, an exchange that
/// contracts from tick to tick whatever the two stiffnesses (see
/// [`super::in_vessel`]); a force handed over from the last step instead
/// grew without bound on a catheter's free distal end, whose compliance
/// is far above the penalty's.
pub struct WireInBore<'a> {
    pub wire: &'a Rod,
    /// The bore's radius less the wire's (m).
    pub clearance: Real,
}

impl Lumen for WireInBore<'_> {
    /// The catheter's node is pushed towards the wire, `n = (q − c)/|q − c|`,
    /// which turns as the node moves round the wire, `−(I − n nᵀ − t tᵀ)/ρ`.
    fn wall_near(&self, centre: &Vec3, _radius: Real, margin: Real) -> Option<WallPoint> {
        let on = nearest_on(self.wire, centre)?;
        let off = on.point - centre;
        let distance = off.norm();
        let depth = distance - self.clearance;
        (depth > -margin && distance > 0.0)
            .then(|| round_wall(depth, off / distance, on.tangent, distance))
    }
}
