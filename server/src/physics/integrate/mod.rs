//! Time integrators: implicit (backward) Euler, one linearised step with
//! optional extra Newton iterations and a CG solve, and symplectic
//! (explicit) Euler for comparison and stability tests.

mod explicit_euler;
mod implicit_euler;

pub use explicit_euler::ExplicitEuler;
pub use implicit_euler::ImplicitEuler;

use super::linalg::CgResult;
use super::system::{MechanicalSystem, State};
use crate::Real;

/// What one step did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StepReport {
    /// CG iterations summed over the step's Newton iterations.
    pub cg_iterations: usize,
    /// Relative residual of the last solve.
    pub relative_residual: Real,
    /// False when a tangent showed non-positive curvature.
    pub positive_definite: bool,
}

impl StepReport {
    fn absorb(&mut self, r: CgResult) {
        self.cg_iterations += r.iterations;
        self.relative_residual = r.relative_residual;
        self.positive_definite &= r.positive_definite;
    }
}

/// An integrator advances a state by one step of size `h`. Built once per
/// scene, so the size difference of the variants costs nothing.
#[allow(clippy::large_enum_variant)]
pub enum Integrator {
    Implicit(ImplicitEuler),
    Explicit(ExplicitEuler),
}

impl Integrator {
    pub fn step(&mut self, sys: &MechanicalSystem, state: &mut State, h: Real) -> StepReport {
        match self {
            Integrator::Implicit(i) => i.step(sys, state, h),
            Integrator::Explicit(e) => e.step(sys, state, h),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Implicit(_) => "implicit-euler",
            Integrator::Explicit(_) => "explicit-euler",
        }
    }
}
