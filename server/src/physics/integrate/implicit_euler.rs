//! Implicit (backward) Euler in the Baraff–Witkin form: one linearised
//! step per tick,
//!
//! ```text
//! A Δv = b,  A = (1 + h α) M + h (h + β) K,  b = h ( f(x, v) − h K v )
//! ```
//!
//! with `f(x, v) = f_elastic(x) − D v + f_ext(x)`, then `v ← v + Δv`,
//! `x ← x + h v`. Optional extra Newton iterations re-linearise the exact
//! backward-Euler residual `g(v₁) = M (v₁ − v₀) − h f(x₀ + h v₁, v₁)` at the
//! current iterate; they buy accuracy at large `h` for non-linear models
//! (for linear ones the first step is already exact, up to CG's tolerance).
//!
//! For linear models at a fixed `h` the matrix `A` never changes: it is
//! built once (and rebuilt only when `h` changes), so a step is two
//! matrix–vector products plus CG. Everything is preallocated.

use super::StepReport;
use crate::physics::linalg::{BlockCsr, Cg, CgSettings, Preconditioner};
use crate::physics::system::{MechanicalSystem, State};
use crate::{Mat3, Real, Vec3};

pub struct ImplicitEuler {
    pub settings: CgSettings,
    pub newton_iterations: usize,
    /// The CG preconditioner; `None` picks IC(0) where the matrix is kept
    /// (linear models: factored once) and block-Jacobi where it changes
    /// every step.
    pub preconditioner: Option<Preconditioner>,
    k: BlockCsr,
    a: BlockCsr,
    cg: Cg,
    f: Vec<Vec3>,
    kv: Vec<Vec3>,
    b: Vec<Vec3>,
    dv: Vec<Vec3>,
    delta: Vec<Vec3>,
    x0: Vec<Vec3>,
    v0: Vec<Vec3>,
    /// The `h` the current `A` was built for, when it can be kept.
    kept_for: Option<Real>,
}

impl ImplicitEuler {
    pub fn new(sys: &MechanicalSystem, settings: CgSettings, newton_iterations: usize) -> Self {
        let n = sys.n();
        let z = || vec![Vec3::zeros(); n];
        ImplicitEuler {
            settings,
            newton_iterations,
            preconditioner: None,
            k: sys.pattern.clone(),
            a: sys.pattern.clone(),
            cg: Cg::new(n),
            f: z(),
            kv: z(),
            b: z(),
            dv: z(),
            delta: z(),
            x0: z(),
            v0: z(),
            kept_for: None,
        }
    }

    /// The preconditioner actually in use (IC(0) falls back to block-Jacobi
    /// if it breaks down).
    pub fn preconditioner_in_use(&self) -> Preconditioner {
        self.cg.preconditioner()
    }

    /// The system matrix of the last step (projected), for inspection.
    pub fn system_matrix(&self) -> &BlockCsr {
        &self.a
    }

    /// Assembles `K(x)` and `A` unless a linear system already has them
    /// for this `h`.
    fn prepare_matrix(&mut self, sys: &MechanicalSystem, x: &[Vec3], h: Real) {
        let linear = sys.is_linear();
        if linear && self.kept_for == Some(h) {
            return;
        }
        sys.stiffness(x, &mut self.k);
        let (alpha, beta) = (sys.rayleigh_mass, sys.rayleigh_stiffness);
        let ck = h * (h + beta);
        for (a, k) in self.a.values.iter_mut().zip(&self.k.values) {
            *a = k * ck;
        }
        for i in 0..sys.n() {
            let d = self.a.diag_slot(i);
            self.a.values[d] += Mat3::identity() * ((1.0 + h * alpha) * sys.mass[i]);
        }
        self.a.project(sys.fixed.free(), sys.fixed.constrained());
        let kind = self.preconditioner.unwrap_or(if linear {
            Preconditioner::IncompleteCholesky
        } else {
            Preconditioner::BlockJacobi
        });
        self.cg.set_preconditioner(&self.a, kind);
        self.kept_for = if linear { Some(h) } else { None };
    }

    /// Forgets a kept matrix (material, constraints or model changed).
    pub fn invalidate(&mut self) {
        self.kept_for = None;
    }

    pub fn step(&mut self, sys: &MechanicalSystem, state: &mut State, h: Real) -> StepReport {
        let n = sys.n();
        let (alpha, beta) = (sys.rayleigh_mass, sys.rayleigh_stiffness);
        let mut report = StepReport {
            positive_definite: true,
            ..Default::default()
        };
        self.x0.copy_from_slice(&state.x);
        self.v0.copy_from_slice(&state.v);

        // Linearised step at (x₀, v₀).
        sys.forces(&self.x0, &mut self.f);
        self.prepare_matrix(sys, &state.x, h);
        self.k.mul(&self.v0, &mut self.kv);
        for i in 0..n {
            let m = sys.mass[i];
            self.b[i] = (self.f[i] - self.v0[i] * (alpha * m) - self.kv[i] * (beta + h)) * h;
        }
        sys.fixed.project(&mut self.b);
        sys.fixed.project(&mut self.dv);
        report.absorb(self.cg.solve(&self.a, &self.b, &mut self.dv, self.settings));
        for i in 0..n {
            state.v[i] = self.v0[i] + self.dv[i];
            state.x[i] = self.x0[i] + state.v[i] * h;
        }

        // Extra Newton iterations on g(v₁) = M (v₁ − v₀) − h f(x₀ + h v₁, v₁).
        for _ in 0..self.newton_iterations {
            sys.forces(&state.x, &mut self.f);
            self.prepare_matrix(sys, &state.x, h);
            self.k.mul(&state.v, &mut self.kv);
            for i in 0..n {
                let m = sys.mass[i];
                let g = (state.v[i] - self.v0[i]) * m
                    - (self.f[i] - state.v[i] * (alpha * m) - self.kv[i] * beta) * h;
                self.b[i] = -g;
            }
            sys.fixed.project(&mut self.b);
            self.delta.fill(Vec3::zeros());
            report.absorb(
                self.cg
                    .solve(&self.a, &self.b, &mut self.delta, self.settings),
            );
            for i in 0..n {
                state.v[i] += self.delta[i];
                self.dv[i] += self.delta[i];
                state.x[i] = self.x0[i] + state.v[i] * h;
            }
        }
        report
    }
}
