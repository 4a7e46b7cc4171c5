//! Symplectic (semi-implicit) Euler: `v ← v + h M⁻¹ f(x, v)`, `x ← x + h v`.
//! Conditionally stable (h below ~ 2/ω_max); kept for comparison and for
//! the stability tests, not for the real-time loop.

use super::StepReport;
use crate::physics::contact::ContactSet;
use crate::physics::linalg::BlockCsr;
use crate::physics::system::{MechanicalSystem, State};
use crate::{Real, Vec3};

pub struct ExplicitEuler {
    f: Vec<Vec3>,
    kv: Vec<Vec3>,
    k: BlockCsr,
    k_valid: bool,
    /// The step size (s).
    h: Real,
}

impl ExplicitEuler {
    /// An integrator stepping `sys` by `h` seconds.
    pub fn new(sys: &MechanicalSystem, h: Real) -> Self {
        ExplicitEuler {
            f: vec![Vec3::zeros(); sys.n()],
            kv: vec![Vec3::zeros(); sys.n()],
            k: sys.pattern.clone(),
            k_valid: false,
            h,
        }
    }

    pub fn step_size(&self) -> Real {
        self.h
    }

    pub fn set_step_size(&mut self, h: Real) {
        self.h = h;
    }

    pub fn step(
        &mut self,
        sys: &MechanicalSystem,
        state: &mut State,
        contacts: Option<&mut ContactSet>,
    ) -> StepReport {
        let h = self.h;
        sys.forces(&state.x, &mut self.f);
        let mut contacts = contacts;
        if let Some(c) = contacts.as_deref_mut() {
            c.add_forces(&state.x, &state.v, &mut self.f);
        }
        let (alpha, beta) = (sys.rayleigh_mass, sys.rayleigh_stiffness);
        if beta != 0.0 {
            if !(self.k_valid && sys.is_linear()) {
                sys.stiffness(&state.x, &mut self.k);
                self.k_valid = true;
            }
            self.k.mul(&state.v, &mut self.kv);
        }
        for i in 0..sys.n() {
            let m = sys.mass[i];
            if m <= 0.0 {
                continue;
            }
            let mut fi = self.f[i] - state.v[i] * (alpha * m);
            if beta != 0.0 {
                fi -= self.kv[i] * beta;
            }
            state.v[i] += fi * (h / m);
        }
        sys.fixed.project(&mut state.v);
        for (x, v) in state.x.iter_mut().zip(&state.v) {
            *x += v * h;
        }
        if let Some(c) = contacts {
            c.evaluate(&state.x, &state.v);
        }
        StepReport {
            cg_iterations: 0,
            relative_residual: 0.0,
            positive_definite: true,
            worst_residual: 0.0,
            inverted_element: None,
        }
    }
}
