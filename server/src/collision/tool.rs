//! `Tool`: the rigid instrument at the commanded `servo_cp` pose — a
//! sphere, or a capsule (a catheter tip): a segment swept by a radius. The
//! tool's origin is the capsule's tip-end core point; its body runs
//! `length` back along the tool's local −z axis (it advances along +z).
//! The tool is kinematic: it goes where it is commanded, and the contact
//! forces it would feel are reported, not applied to it.

use crate::{Mat3, Real, Vec3};
use nalgebra::{Quaternion, UnitQuaternion};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToolShape {
    Sphere,
    Capsule { length: Real },
}

/// A rigid pose: position (m) and orientation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    pub position: Vec3,
    pub orientation: UnitQuaternion<Real>,
}

impl Pose {
    pub fn identity_at(position: Vec3) -> Self {
        Pose {
            position,
            orientation: UnitQuaternion::identity(),
        }
    }

    /// From a position and a quaternion `[w, x, y, z]` (normalised here;
    /// the caller has rejected zero and non-finite ones).
    pub fn from_wxyz(position: [Real; 3], q: [Real; 4]) -> Self {
        Pose {
            position: Vec3::from(position),
            orientation: UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])),
        }
    }

    #[inline]
    pub fn rotation(&self) -> Mat3 {
        *self.orientation.to_rotation_matrix().matrix()
    }

    /// World point of tool-frame point `p`.
    #[inline]
    pub fn apply(&self, p: Vec3) -> Vec3 {
        self.position + self.orientation * p
    }

    /// Tool-frame coordinates of world point `p`.
    #[inline]
    pub fn inverse_apply(&self, p: Vec3) -> Vec3 {
        self.orientation.inverse() * (p - self.position)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tool {
    pub shape: ToolShape,
    /// m.
    pub radius: Real,
    /// Pose the current step uses (the latest commanded).
    pub pose: Pose,
    /// Pose of the previous step: the sweep runs from it to `pose`.
    pub previous: Pose,
    /// False until a pose is commanded (or given in the scene): an absent
    /// tool touches nothing.
    pub present: bool,
}

impl Tool {
    /// The core segment `(tip, tail)` at `pose` (equal for a sphere).
    pub fn core(&self, pose: &Pose) -> (Vec3, Vec3) {
        match self.shape {
            ToolShape::Sphere => (pose.position, pose.position),
            ToolShape::Capsule { length } => {
                (pose.position, pose.apply(Vec3::new(0.0, 0.0, -length)))
            }
        }
    }

    /// Velocity over the last step `h` of the tool's material at world
    /// point `p` (rigid motion from `previous` to `pose`).
    pub fn velocity_at(&self, p: Vec3, h: Real) -> Vec3 {
        let local = self.pose.inverse_apply(p);
        (p - self.previous.apply(local)) / h
    }

    /// Signed distance from `p` to the tool's surface (negative inside).
    pub fn signed_distance(&self, p: Vec3) -> Real {
        let (a, b) = self.core(&self.pose);
        let ab = b - a;
        let t = if ab.norm_squared() > 0.0 {
            ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (p - (a + ab * t)).norm() - self.radius
    }
}
