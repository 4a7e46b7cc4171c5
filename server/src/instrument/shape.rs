//! The shapes an instrument is made in: straight, or a distal tip bent
//! into an arc (an angled tip of a few millimetres, or a J of given
//! radius), as the rest curvature the rod returns to.

use crate::Real;

/// The rest shape of an instrument's distal end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PreShape {
    Straight,
    /// The last `radius · angle` metres bent into an arc of this radius
    /// through this angle (rad), about the material `d1` axis, so the tip
    /// turns towards `−d2`.
    Arc {
        radius: Real,
        angle: Real,
    },
}

impl PreShape {
    /// An angled tip: the last `length` metres turn through `angle`.
    pub fn angled(angle: Real, length: Real) -> PreShape {
        PreShape::Arc {
            radius: length / angle,
            angle,
        }
    }

    /// A J tip: a half circle of this radius.
    pub fn j_curve(radius: Real) -> PreShape {
        PreShape::Arc {
            radius,
            angle: std::f64::consts::PI,
        }
    }

    /// The length of the bent part (m).
    pub fn length(&self) -> Real {
        match *self {
            PreShape::Straight => 0.0,
            PreShape::Arc { radius, angle } => radius * angle,
        }
    }

    /// The angle (rad) the rest shape turns through over arc length
    /// `[s0, s1]` of a rod of length `total`: the overlap of that span with
    /// the bent part, over the radius.
    pub fn turn_between(&self, s0: Real, s1: Real, total: Real) -> Real {
        match *self {
            PreShape::Straight => 0.0,
            PreShape::Arc { radius, .. } => {
                let start = total - self.length();
                let overlap = (s1.min(total) - s0.max(start)).max(0.0);
                overlap / radius
            }
        }
    }
}
