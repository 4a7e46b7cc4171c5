//! The robot's drive of one instrument: what the console commanded —
//! joint positions (CRTK's `servo_jp`) or joint rates (`servo_jv`) — and
//! the bounds the scene sets, turned into the joints each step moves to.
//!
//! A command beyond the travel is the command path's to refuse; here the
//! joints are only ever moved within the travel and at most at the
//! scene's speed and turn rate, so a position command far from where the
//! instrument is (a console's first sample, a dropped stream) is followed
//! over the coming steps instead of jumped to in one.

use super::deployment::Joints;
use crate::Real;

/// The insertion joint's travel (m) and the joints' fastest rates (m/s,
/// rad/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    pub travel: [Real; 2],
    pub max_speed: Real,
    pub max_turn_rate: Real,
}

impl JointLimits {
    /// Whether a commanded insertion lies in the travel; the message names
    /// the value and the travel.
    pub fn check_insertion(&self, insertion: Real) -> Result<(), String> {
        let [lo, hi] = self.travel;
        if insertion >= lo && insertion <= hi {
            Ok(())
        } else {
            Err(format!(
                "insertion {insertion} m: expected {lo} to {hi} m (the joint's travel)"
            ))
        }
    }

    /// Whether commanded rates lie within the bounds.
    pub fn check_rates(&self, rates: Joints) -> Result<(), String> {
        if !(rates.insertion.abs() <= self.max_speed) {
            return Err(format!(
                "insertion rate {} m/s: expected at most {} m/s in magnitude",
                rates.insertion, self.max_speed
            ));
        }
        if !(rates.rotation.abs() <= self.max_turn_rate) {
            return Err(format!(
                "rotation rate {} rad/s: expected at most {} rad/s in magnitude",
                rates.rotation, self.max_turn_rate
            ));
        }
        Ok(())
    }
}

/// What the console last commanded.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointCommand {
    /// Go to these joints (followed at the bounded rates).
    Position(Joints),
    /// Move at these rates (m/s, rad/s) until told otherwise.
    Velocity(Joints),
}

/// One instrument's drive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    pub limits: JointLimits,
    pub command: JointCommand,
}

impl Drive {
    /// A drive holding the joints where they are.
    pub fn holding(limits: JointLimits, joints: Joints) -> Drive {
        Drive {
            limits,
            command: JointCommand::Position(joints),
        }
    }

    /// The joints one step of `dt` moves to from `now`: towards the
    /// commanded position, or along the commanded rates, each joint at
    /// most its rate times `dt`, the insertion kept in the travel.
    pub fn next(&self, now: Joints, dt: Real) -> Joints {
        let l = &self.limits;
        let (si, sr) = (l.max_speed * dt, l.max_turn_rate * dt);
        // Within a step of the commanded position, the position itself
        // (`now + (target − now)` is not always `target` in floating point).
        let towards = |now: Real, target: Real, step: Real| {
            if (target - now).abs() <= step {
                target
            } else {
                now + (target - now).clamp(-step, step)
            }
        };
        let (insertion, rotation) = match self.command {
            JointCommand::Position(j) => (
                towards(now.insertion, j.insertion, si),
                towards(now.rotation, j.rotation, sr),
            ),
            JointCommand::Velocity(v) => (
                now.insertion + (v.insertion * dt).clamp(-si, si),
                now.rotation + (v.rotation * dt).clamp(-sr, sr),
            ),
        };
        Joints {
            insertion: insertion.clamp(l.travel[0], l.travel[1]),
            rotation,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn limits() -> JointLimits {
        JointLimits {
            travel: [0.001, 0.3],
            max_speed: 0.2,
            max_turn_rate: 6.0,
        }
    }

    #[test]
    fn a_far_command_is_followed_at_the_bounded_rate_and_stops_on_it() {
        let mut d = Drive::holding(limits(), Joints::default());
        d.command = JointCommand::Position(Joints {
            insertion: 0.0105,
            rotation: -1.0,
        });
        let now = Joints {
            insertion: 0.01,
            rotation: 0.0,
        };
        let j = d.next(now, 1e-3);
        // 0.2 m/s × 1 ms = 0.2 mm, but only 0.5 mm asked: 0.2 mm; 6 mrad.
        assert!((j.insertion - 0.0102).abs() < 1e-15);
        assert!((j.rotation + 0.006).abs() < 1e-15);
        let mut j = now;
        for _ in 0..200 {
            j = d.next(j, 1e-3);
        }
        assert_eq!(j.insertion, 0.0105);
        assert_eq!(j.rotation, -1.0);
    }

    #[test]
    fn rates_move_the_joints_and_the_travel_stops_them() {
        let mut d = Drive::holding(limits(), Joints::default());
        d.command = JointCommand::Velocity(Joints {
            insertion: -0.1,
            rotation: 2.0,
        });
        let mut j = Joints {
            insertion: 0.002,
            rotation: 0.0,
        };
        for _ in 0..100 {
            j = d.next(j, 1e-3);
        }
        assert_eq!(j.insertion, 0.001);
        assert!((j.rotation - 0.2).abs() < 1e-12);
        assert!(limits().check_insertion(0.31).is_err());
        assert!(limits()
            .check_rates(Joints {
                insertion: 0.0,
                rotation: 7.0
            })
            .is_err());
        assert!(limits()
            .check_rates(Joints {
                insertion: Real::NAN,
                rotation: 0.0
            })
            .is_err());
    }
}
