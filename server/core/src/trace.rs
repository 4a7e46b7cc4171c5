//! `ToolTrace`: a recorded tool trajectory — samples of time, position,
//! orientation and, when recorded, force and grip — and its interpolation.
//! Times start at 0; [`ToolTrace::pose_at`] interpolates position linearly
//! and orientation by normalised linear interpolation on the shorter arc,
//! holding the ends. The CSV format and its reader are in `vesselsim-io`
//! (`vesselsim_io::trace`).

use crate::{Real, Vec3};
use nalgebra::UnitQuaternion;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    /// s since the first sample.
    pub t: Real,
    /// m.
    pub position: Vec3,
    pub orientation: UnitQuaternion<Real>,
    /// N, when the trace records one.
    pub force: Option<Vec3>,
    pub grip: Option<Real>,
}

/// What reading tolerated.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TraceReadReport {
    pub rows: usize,
    /// Rows repeating the previous row's time.
    pub dropped_repeats: usize,
    /// Rows going back in time.
    pub dropped_backwards: usize,
    /// Rows with an empty or `nan` field.
    pub skipped_dropouts: usize,
    /// Header columns that are not part of the format.
    pub ignored_columns: Vec<String>,
    /// Time of the first sample in the file's clock (s).
    pub t0: Real,
}

#[derive(Debug, Clone)]
pub struct ToolTrace {
    pub samples: Vec<TraceSample>,
    pub report: TraceReadReport,
}

impl ToolTrace {
    /// First and last sample times (s; the first is 0).
    pub fn span(&self) -> (Real, Real) {
        (self.samples[0].t, self.samples[self.samples.len() - 1].t)
    }

    /// The pose at time `t` (held at the ends). `hint` is the index found
    /// last time (replay walks forward, so the search is amortised O(1)).
    pub fn pose_at(&self, t: Real, hint: &mut usize) -> (Vec3, UnitQuaternion<Real>) {
        let (a, b, w) = self.bracket(t, hint);
        let pos = a.position + (b.position - a.position) * w;
        let (qa, mut qb) = (a.orientation.into_inner(), b.orientation.into_inner());
        if qa.dot(&qb) < 0.0 {
            qb = -qb;
        }
        (
            pos,
            UnitQuaternion::from_quaternion(qa * (1.0 - w) + qb * w),
        )
    }

    /// The recorded force at time `t` (linear), when the trace has one.
    pub fn force_at(&self, t: Real, hint: &mut usize) -> Option<Vec3> {
        let (a, b, w) = self.bracket(t, hint);
        Some(a.force? * (1.0 - w) + b.force? * w)
    }

    fn bracket(&self, t: Real, hint: &mut usize) -> (&TraceSample, &TraceSample, Real) {
        let s = &self.samples;
        let (a, b, w) = bracket(s.len(), |i| s[i].t, t, hint);
        (&s[a], &s[b], w)
    }
}

/// The samples around time `t` of `len` samples at increasing times
/// `time(i)`: their indices and the weight of the second, held at the
/// ends. `hint` is the index found last time (a replay walks forward, so
/// the search is amortised O(1); a step back restarts it).
pub(crate) fn bracket(
    len: usize,
    time: impl Fn(usize) -> Real,
    t: Real,
    hint: &mut usize,
) -> (usize, usize, Real) {
    let last = len - 1;
    if t <= time(0) || last == 0 {
        *hint = 0;
        return (0, 0, 0.0);
    }
    if t >= time(last) {
        *hint = last;
        return (last, last, 0.0);
    }
    let mut i = (*hint).min(last - 1);
    if time(i) > t {
        i = 0;
    }
    while time(i + 1) < t {
        i += 1;
    }
    *hint = i;
    (i, i + 1, (t - time(i)) / (time(i + 1) - time(i)))
}
