//! What changes in time besides the state: clamps that move
//! ([`MovingClamp`]: a rigid plate compressing tissue, a clamp following
//! anatomy) and loads with a waveform ([`Waveform`]: the cardiac pressure
//! cycle, a recorded profile).
//!
//! A moving clamp's fixed components are prescribed, not solved for: before
//! a step from `t` to `t + h` their velocity is set to reach the clamp's
//! pose at `t + h`, `v = (x(t + h) − x) / h`. Implicit Euler keeps the
//! fixed components' velocity (their `Δv` is projected out) and carries
//! its coupling to the free nodes through the `−h² K v₀` term of its
//! right-hand side, so the free nodes see the boundary move within the
//! step, and the clamp ends the step exactly where it should. The explicit
//! integrator zeroes fixed velocities, so after every step the clamp's
//! nodes are put at the pose and given the velocity.
//!
//! A load's waveform scales it: `MechanicalSystem::load_scale` is set to
//! the waveform at the end of the step (where backward Euler evaluates).

mod motion;

pub use crate::waveform::{Pulse, Waveform};
pub use motion::{Motion, MovingClamp};

use super::system::{MechanicalSystem, State};
use crate::Real;

/// The scene's moving clamps and load waveforms.
#[derive(Debug, Clone, Default)]
pub struct Schedule {
    pub clamps: Vec<MovingClamp>,
    /// `(load index, its waveform)`.
    pub waveforms: Vec<(usize, Waveform)>,
}

impl Schedule {
    pub fn is_empty(&self) -> bool {
        self.clamps.is_empty() && self.waveforms.is_empty()
    }

    /// Before the step that ends at `t_end`: the loads' scales and the
    /// clamps' velocities. Allocates nothing.
    pub fn before_step(
        &mut self,
        t_end: Real,
        h: Real,
        sys: &mut MechanicalSystem,
        state: &mut State,
    ) {
        for (k, w) in &mut self.waveforms {
            if let Some(s) = sys.load_scale.get_mut(*k) {
                *s = w.at(t_end);
            }
        }
        for c in &mut self.clamps {
            c.prescribe_velocity(t_end, h, state);
        }
    }

    /// After the step: the clamps' nodes exactly at their pose (a no-op
    /// after an implicit step, the clamp's motion after an explicit one).
    pub fn after_step(&mut self, t_end: Real, h: Real, state: &mut State) {
        for c in &mut self.clamps {
            c.place(t_end, h, state);
        }
    }
}
