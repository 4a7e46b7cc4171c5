//! A clamp that moves rigidly: each of its nodes follows
//! `x(t) = c + R(t) (X − c) + d(t)` from its rest position `X`, with `c`
//! the pivot, on the clamp's fixed axes only (a plate fixed in z slides
//! freely in x and y: a frictionless plate).

use crate::trace::ToolTrace;
use crate::{Real, Vec3};
use nalgebra::UnitQuaternion;

/// How a clamp moves.
#[derive(Debug, Clone)]
pub enum Motion {
    /// Translation at a constant velocity (m/s) from t = 0.
    Velocity(Vec3),
    /// A recorded pose, relative to its first sample (so the clamp starts
    /// at rest), interpolated and held at the ends as a tool trace is.
    Trace(ToolTrace),
}

#[derive(Debug, Clone)]
pub struct MovingClamp {
    pub nodes: Vec<usize>,
    /// The components the clamp holds.
    pub axes: [bool; 3],
    /// The nodes' rest positions (m).
    pub rest: Vec<Vec3>,
    /// The centre of rotation (m).
    pub pivot: Vec3,
    pub motion: Motion,
    hint: usize,
}

impl MovingClamp {
    pub fn new(
        nodes: Vec<usize>,
        axes: [bool; 3],
        rest_mesh: &[Vec3],
        pivot: Vec3,
        motion: Motion,
    ) -> Self {
        let rest = nodes.iter().map(|&i| rest_mesh[i]).collect();
        MovingClamp {
            nodes,
            axes,
            rest,
            pivot,
            motion,
            hint: 0,
        }
    }

    /// The rigid motion at `t`: rotation and translation from rest.
    pub fn pose(&mut self, t: Real) -> (UnitQuaternion<Real>, Vec3) {
        match &self.motion {
            Motion::Velocity(v) => (UnitQuaternion::identity(), v * t),
            Motion::Trace(tr) => {
                // Relative to the first sample (the trace starts at t = 0).
                let first = &tr.samples[0];
                let (p, q) = tr.pose_at(t, &mut self.hint);
                (q * first.orientation.inverse(), p - first.position)
            }
        }
    }

    /// The position of the clamp's `k`-th node at the pose.
    fn target(&self, k: usize, pose: &(UnitQuaternion<Real>, Vec3)) -> Vec3 {
        self.pivot + pose.0 * (self.rest[k] - self.pivot) + pose.1
    }

    /// Sets the held components' velocity to reach the pose at `t_end`.
    pub fn prescribe_velocity(
        &mut self,
        t_end: Real,
        h: Real,
        state: &mut crate::physics::system::State,
    ) {
        let pose = self.pose(t_end);
        for k in 0..self.nodes.len() {
            let i = self.nodes[k];
            let target = self.target(k, &pose);
            for c in 0..3 {
                if self.axes[c] {
                    state.v[i][c] = (target[c] - state.x[i][c]) / h;
                }
            }
        }
    }

    /// Puts the held components at the pose at `t_end`, moving at the
    /// velocity that took them there from the pose at `t_end − h`.
    pub fn place(&mut self, t_end: Real, h: Real, state: &mut crate::physics::system::State) {
        let before = self.pose(t_end - h);
        let pose = self.pose(t_end);
        for k in 0..self.nodes.len() {
            let i = self.nodes[k];
            let (a, b) = (self.target(k, &before), self.target(k, &pose));
            for c in 0..3 {
                if self.axes[c] {
                    state.x[i][c] = b[c];
                    state.v[i][c] = (b[c] - a[c]) / h;
                }
            }
        }
    }
}
