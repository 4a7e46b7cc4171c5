//! `JointTrace`: a recorded push-and-turn of instruments at a robot's
//! joints — for each named instrument its insertion (m) and rotation
//! (rad) in time — and its interpolation. Times start at 0;
//! [`JointTrace::joints_at`] interpolates linearly and holds the ends. The
//! CSV format and its reader are in `vesselsim-io`
//! (`vesselsim_io::joint_trace`).

use crate::trace::bracket;
use crate::Real;

/// One row: the time and every instrument's `(insertion, rotation)`, in
/// the order of [`JointTrace::instruments`].
#[derive(Debug, Clone, PartialEq)]
pub struct JointSample {
    pub t: Real,
    pub joints: Vec<(Real, Real)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct JointTrace {
    /// The instruments' names, as the file's columns give them.
    pub instruments: Vec<String>,
    /// At least one, times strictly increasing from 0.
    pub samples: Vec<JointSample>,
    /// Time of the first sample in the file's clock (s).
    pub t0: Real,
}

impl JointTrace {
    /// The trace's duration (s).
    pub fn duration(&self) -> Real {
        self.samples[self.samples.len() - 1].t
    }

    /// Instrument `k`'s `(insertion, rotation)` at time `t`. `hint` is the
    /// index found last time (a replay walks forward: amortised O(1)).
    pub fn joints_at(&self, k: usize, t: Real, hint: &mut usize) -> (Real, Real) {
        let s = &self.samples;
        let (a, b, w) = bracket(s.len(), |i| s[i].t, t, hint);
        let ((ia, ra), (ib, rb)) = (s[a].joints[k], s[b].joints[k]);
        (ia + (ib - ia) * w, ra + (rb - ra) * w)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joints_are_interpolated_between_samples_and_held_at_the_ends() {
        let trace = JointTrace {
            instruments: vec!["wire".into()],
            samples: vec![
                JointSample {
                    t: 0.0,
                    joints: vec![(0.01, 0.0)],
                },
                JointSample {
                    t: 1.0,
                    joints: vec![(0.03, 1.0)],
                },
                JointSample {
                    t: 3.0,
                    joints: vec![(0.03, -1.0)],
                },
            ],
            t0: 0.0,
        };
        let mut hint = 0;
        assert_eq!(trace.joints_at(0, -1.0, &mut hint), (0.01, 0.0));
        let (i, r) = trace.joints_at(0, 0.25, &mut hint);
        assert!((i - 0.015).abs() < 1e-15 && (r - 0.25).abs() < 1e-15);
        let (i, r) = trace.joints_at(0, 2.0, &mut hint);
        assert!((i - 0.03).abs() < 1e-15 && r.abs() < 1e-15);
        // Backwards after forwards: the hint is not trusted.
        let (i, _) = trace.joints_at(0, 0.5, &mut hint);
        assert!((i - 0.02).abs() < 1e-15);
        assert_eq!(trace.joints_at(0, 9.0, &mut hint), (0.03, -1.0));
    }
}
