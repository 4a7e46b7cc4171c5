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
//! matrix–vector products plus the solve. The solve is CG (preconditioned;
//! see [`Preconditioner`]) or a sparse Cholesky factorisation
//! ([`LinearSolve::Cholesky`]), factored once for linear models and every
//! step for non-linear ones. An expensive preconditioner (IC(0), Cholesky,
//! multigrid) of a non-linear model is frozen and refreshed only when CG
//! starts to need more than [`REFRESH_ITERATIONS`] iterations (multigrid:
//! or twice what the first solve after its last refresh needed, if that
//! is more; a fresh V-cycle already takes ~10–20). Everything is
//! preallocated, and a refresh refills the existing storage.

use super::StepReport;
use crate::physics::compliance::NodeCompliance;
use crate::physics::contact::{ContactSet, LowRankUpdate};
use crate::physics::exact_contact::ExactContactUpdate;
use crate::physics::linalg::{BlockCsr, Cg, CgResult, CgSettings, Preconditioner, SparseCholesky};
use crate::physics::system::{MechanicalSystem, State};
use crate::{Mat3, Real, Vec3};

/// How the linear system of a step is solved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinearSolve {
    Cg,
    Cholesky,
}

/// A frozen preconditioner is refreshed when a solve needs more than this.
pub const REFRESH_ITERATIONS: usize = 20;

/// Up to this many scalar unknowns the default preconditioner is a full
/// sparse Cholesky factor (its fill and factor time stay small on vessel
/// meshes); above it, multigrid on a generated tube (whose memory stays
/// linear: 2.4 GB at 296k nodes against the factor's 5.6 GB, and 20× IC(0)'s
/// speed at 74k–148k), else IC(0) for linear models and block-Jacobi
/// otherwise.
pub const AUTO_CHOLESKY_MAX_DOFS: usize = 400_000;

/// The preconditioner `preconditioner = "auto"` picks for `dofs` scalar
/// unknowns.
pub fn auto_preconditioner(dofs: usize, linear: bool, tube_grid: bool) -> Preconditioner {
    if dofs <= AUTO_CHOLESKY_MAX_DOFS {
        Preconditioner::Cholesky
    } else if tube_grid {
        Preconditioner::Multigrid
    } else if linear {
        Preconditioner::IncompleteCholesky
    } else {
        Preconditioner::BlockJacobi
    }
}

pub struct ImplicitEuler {
    pub linear: LinearSolve,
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
    /// The step size (s), owned here so that the kept matrix, factor and
    /// preconditioner are always those of the size stepped with: it
    /// changes only through [`ImplicitEuler::set_step_size`], which drops
    /// them.
    h: Real,
    /// The current `A` can be kept (a linear system, built for `h`).
    matrix_kept: bool,
    /// The current (expensive) preconditioner was built for `h`.
    precond_kept: bool,
    refresh_precond: bool,
    /// CG iterations of the first solve after the last preconditioner
    /// build (what "fresh" costs, against which a frozen one is judged).
    fresh_iterations: Option<usize>,
    direct: Option<SparseCholesky>,
    direct_ok: bool,
    /// Made when the scene has a tool ([`ImplicitEuler::enable_contact`]).
    low_rank: Option<LowRankUpdate>,
    /// The kept columns of `A⁻¹` at the nodes the tool can touch, and the
    /// exact contact update built from them (linear models with a complete
    /// factor: the matrix never changes, so neither do the columns).
    compliance: Option<NodeCompliance>,
    exact: ExactContactUpdate,
    /// The last contact solve used [`ExactContactUpdate`].
    exact_used: bool,
    /// The model is linear (its matrix is kept).
    model_linear: bool,
    /// Counts rebuilds of the matrix and its preconditioner or factor (the
    /// contact update keeps work done against one generation).
    generation: u64,
}

impl ImplicitEuler {
    /// An integrator stepping `sys` by `h` seconds.
    pub fn new(
        sys: &MechanicalSystem,
        settings: CgSettings,
        newton_iterations: usize,
        h: Real,
    ) -> Self {
        let n = sys.n();
        let z = || vec![Vec3::zeros(); n];
        ImplicitEuler {
            linear: LinearSolve::Cg,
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
            h,
            matrix_kept: false,
            precond_kept: false,
            refresh_precond: false,
            fresh_iterations: None,
            direct: None,
            direct_ok: false,
            low_rank: None,
            compliance: None,
            exact: ExactContactUpdate::new(),
            exact_used: false,
            model_linear: false,
            generation: 0,
        }
    }

    /// Makes the storage a step with contacts needs (the scene has a tool
    /// that can touch the nodes `touchable`), so that such a step
    /// allocates nothing.
    pub fn enable_contact(&mut self, n: usize, touchable: &[usize]) {
        if self.low_rank.is_none() {
            self.low_rank = Some(LowRankUpdate::new(n));
        }
        if self.compliance.is_none() {
            self.compliance = Some(NodeCompliance::new(n, touchable));
        }
    }

    /// The kept columns of `A⁻¹` at the touchable nodes, when the scene
    /// has a tool (for statistics and tests).
    pub fn compliance(&self) -> Option<&NodeCompliance> {
        self.compliance.as_ref()
    }

    /// Whether the last step in contact was preconditioned by the exact
    /// inverse ([`ExactContactUpdate`]) rather than the per-contact update.
    pub fn exact_contact_used(&self) -> bool {
        self.exact_used
    }

    /// Whether contacts can use the kept columns: the matrix is kept (a
    /// linear model) and solved by a complete factor of it.
    fn exact_base(&self) -> bool {
        self.model_linear
            && self.matrix_kept
            && if self.linear == LinearSolve::Cholesky {
                self.direct_ok
            } else {
                self.cg.is_complete_factor()
            }
    }

    /// The 3×3 stiffness the tool felt in the last step's contacts
    /// (`∂F_tool/∂x_tool`, negative semi-definite), through the vessel's
    /// compliance as the step's factor sees it (solved to 1e-4 per contact
    /// with multigrid, whose single V-cycle would feel ~13 % too stiff).
    pub fn felt_stiffness(&self, contacts: &ContactSet) -> Mat3 {
        let h = self.h;
        match &self.low_rank {
            _ if self.exact_used && !contacts.is_empty() => self.exact.felt_stiffness(contacts, h),
            Some(lr) if !contacts.is_empty() => lr.felt_stiffness(contacts, h),
            _ => -contacts.rigid_stiffness(),
        }
    }

    /// The direct factorisation, when `linear = cholesky` made one.
    pub fn direct(&self) -> Option<&SparseCholesky> {
        self.direct.as_ref()
    }

    /// The CG solver (for its preconditioner's statistics).
    /// The fill-reducing ordering of the Cholesky factor (direct solve
    /// and preconditioner); set before the first step.
    pub fn set_ordering(&mut self, ordering: crate::physics::linalg::FillOrdering) {
        self.cg.ordering = ordering;
    }

    /// The mesh is a generated tube on `grid` (for multigrid).
    pub fn set_tube_grid(&mut self, grid: crate::physics::linalg::TubeGrid, points: &[Vec3]) {
        self.cg.set_tube_grid(grid, points);
    }

    pub fn cg(&self) -> &Cg {
        &self.cg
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

    /// Assembles `K(x)` and `A` unless a linear system already has them.
    fn prepare_matrix(&mut self, sys: &MechanicalSystem, x: &[Vec3]) {
        let linear = sys.is_linear();
        if linear && self.matrix_kept {
            return;
        }
        let h = self.h;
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
        if self.linear == LinearSolve::Cholesky {
            self.generation += 1;
            if self.direct.is_none() {
                self.direct = SparseCholesky::analyse_with(&self.a, self.cg.ordering).ok();
            }
            self.direct_ok = match self.direct.as_mut() {
                Some(d) => d.factor(&self.a).is_ok(),
                None => false,
            };
            if !self.direct_ok {
                // Not positive definite (an inverted StVK tangent): this
                // step falls back to CG, which stops at the first
                // non-positive curvature and reports it.
                self.cg.update_preconditioner(&self.a);
            }
        } else {
            let kind = self.preconditioner.unwrap_or_else(|| {
                auto_preconditioner(3 * sys.n(), linear, self.cg.has_tube_grid())
            });
            let cheap = kind == Preconditioner::BlockJacobi;
            if cheap || linear || self.refresh_precond || !self.precond_kept {
                self.cg.set_preconditioner(&self.a, kind);
                self.generation += 1;
                self.precond_kept = true;
                self.refresh_precond = false;
                self.fresh_iterations = None;
            }
        }
        self.matrix_kept = linear;
        self.model_linear = linear;
    }

    /// Builds the system matrix, the preconditioner and any factorisation
    /// for the current state, so that the first step allocates nothing
    /// (the real-time loop calls this before its first tick).
    pub fn prepare(&mut self, sys: &MechanicalSystem, x: &[Vec3]) {
        self.prepare_matrix(sys, x);
        self.fill_compliance();
    }

    /// Solves for the columns of every touchable node when the contacts
    /// can use them and they fit: no contact then waits for a solve.
    fn fill_compliance(&mut self) {
        if !self.exact_base() {
            return;
        }
        let Some(cache) = self.compliance.as_mut() else {
            return;
        };
        let generation = self.generation;
        match self
            .direct
            .as_mut()
            .filter(|_| self.linear == LinearSolve::Cholesky)
        {
            Some(d) => cache.fill(generation, |r, z| d.solve(r, z)),
            None => {
                let (cg, a) = (&mut self.cg, &self.a);
                cache.fill(generation, |r, z| cg.precondition(a, r, z));
            }
        }
    }

    /// The step size (s).
    pub fn step_size(&self) -> Real {
        self.h
    }

    /// Steps by `h` from now on; the kept matrix, factor and
    /// preconditioner are dropped so that the next step builds them for
    /// it.
    pub fn set_step_size(&mut self, h: Real) {
        self.h = h;
        self.invalidate();
    }

    /// Forgets a kept matrix and preconditioner (material, constraints or
    /// model changed).
    pub fn invalidate(&mut self) {
        self.matrix_kept = false;
        self.precond_kept = false;
    }

    /// After a rejected step: no warm start from its velocities (they may
    /// be NaN), and a non-linear model's frozen preconditioner, possibly
    /// refreshed at the rejected state, is rebuilt at the next one. A
    /// linear model's matrix does not depend on the state and is kept.
    pub fn discard_step(&mut self) {
        self.dv.fill(Vec3::zeros());
        self.delta.fill(Vec3::zeros());
        self.refresh_precond = true;
    }

    /// Solves `A x = rhs` with the configured method (x holds the guess);
    /// with contacts, `A` gains their part and the solve is CG
    /// preconditioned by the factor or preconditioner of `A` updated by
    /// the contact normals.
    fn solve(
        &mut self,
        rhs_is_delta: bool,
        contacts: Option<&ContactSet>,
        free: &[Vec3],
        h: Real,
    ) -> CgResult {
        let exact_base = self.exact_base();
        let (b, x) = if rhs_is_delta {
            (&self.b, &mut self.delta)
        } else {
            (&self.b, &mut self.dv)
        };
        let direct_usable = self.linear == LinearSolve::Cholesky && self.direct_ok;
        self.exact_used = false;
        if let Some(contacts) = contacts.filter(|c| !c.is_empty()) {
            if exact_base {
                if let Some(cache) = self.compliance.as_mut() {
                    let direct = if direct_usable {
                        self.direct.as_mut()
                    } else {
                        None
                    };
                    if let Some(r) = self.cg.solve_with_exact_contacts(
                        &self.a,
                        contacts,
                        free,
                        h,
                        &mut self.exact,
                        cache,
                        self.generation,
                        direct,
                        b,
                        x,
                        self.settings,
                    ) {
                        self.exact_used = true;
                        return r;
                    }
                }
            }
            let lr = self
                .low_rank
                .get_or_insert_with(|| LowRankUpdate::new(free.len()));
            let direct = if direct_usable {
                self.direct.as_mut()
            } else {
                None
            };
            let r = self.cg.solve_with_contacts(
                &self.a,
                contacts,
                free,
                h,
                lr,
                self.generation,
                direct,
                b,
                x,
                self.settings,
            );
            self.judge_preconditioner(r.iterations);
            return r;
        }
        if direct_usable {
            if let Some(d) = self.direct.as_mut() {
                d.solve(b, x);
                return CgResult {
                    iterations: 0,
                    relative_residual: 0.0,
                    positive_definite: true,
                };
            }
        }
        let r = self.cg.solve(&self.a, b, x, self.settings);
        self.judge_preconditioner(r.iterations);
        r
    }

    /// Marks a frozen preconditioner for refreshing when a solve took more
    /// than [`REFRESH_ITERATIONS`] (multigrid: and twice the first solve
    /// after it was built).
    fn judge_preconditioner(&mut self, iterations: usize) {
        let fresh = *self.fresh_iterations.get_or_insert(iterations);
        // Only a V-cycle is judged against its fresh count: the factors
        // converge in one or two when fresh, and IC(0) or a fall-back to
        // block-Jacobi keep the rule they always had.
        let limit = if self.cg.preconditioner() == Preconditioner::Multigrid {
            REFRESH_ITERATIONS.max(2 * fresh)
        } else {
            REFRESH_ITERATIONS
        };
        if iterations > limit {
            self.refresh_precond = true;
        }
    }

    /// One step of [`Self::step_size`]; `contacts` (the tool's, detected for this
    /// step) add their forces and their part of the implicit matrix, and
    /// are left evaluated at the end-of-step state for the tool's reaction.
    pub fn step(
        &mut self,
        sys: &MechanicalSystem,
        state: &mut State,
        mut contacts: Option<&mut ContactSet>,
    ) -> StepReport {
        let n = sys.n();
        let h = self.h;
        let (alpha, beta) = (sys.rayleigh_mass, sys.rayleigh_stiffness);
        let mut report = StepReport {
            positive_definite: true,
            ..Default::default()
        };
        self.x0.copy_from_slice(&state.x);
        self.v0.copy_from_slice(&state.v);
        let free = sys.fixed.free();

        // Linearised step at (x₀, v₀).
        sys.forces(&self.x0, &mut self.f);
        if let Some(c) = contacts.as_deref_mut() {
            c.add_forces(&self.x0, &self.v0, &mut self.f);
        }
        self.prepare_matrix(sys, &state.x);
        self.k.mul(&self.v0, &mut self.kv);
        for i in 0..n {
            let m = sys.mass[i];
            self.b[i] = (self.f[i] - self.v0[i] * (alpha * m) - self.kv[i] * (beta + h)) * h;
        }
        if let Some(c) = contacts.as_deref() {
            // −h² K_c v₀ (the contacts carry no Rayleigh β).
            self.kv.fill(Vec3::zeros());
            c.stiffness_mul_add(&self.v0, &mut self.kv);
            for i in 0..n {
                self.b[i] -= self.kv[i] * (h * h);
            }
        }
        sys.fixed.project(&mut self.b);
        sys.fixed.project(&mut self.dv);
        let r = self.solve(false, contacts.as_deref(), free, h);
        report.absorb(r);
        for i in 0..n {
            state.v[i] = self.v0[i] + self.dv[i];
            state.x[i] = self.x0[i] + state.v[i] * h;
        }

        // Extra Newton iterations on g(v₁) = M (v₁ − v₀) − h f(x₀ + h v₁, v₁).
        for _ in 0..self.newton_iterations {
            sys.forces(&state.x, &mut self.f);
            if let Some(c) = contacts.as_deref_mut() {
                c.add_forces(&state.x, &state.v, &mut self.f);
            }
            self.prepare_matrix(sys, &state.x);
            self.k.mul(&state.v, &mut self.kv);
            for i in 0..n {
                let m = sys.mass[i];
                let g = (state.v[i] - self.v0[i]) * m
                    - (self.f[i] - state.v[i] * (alpha * m) - self.kv[i] * beta) * h;
                self.b[i] = -g;
            }
            sys.fixed.project(&mut self.b);
            self.delta.fill(Vec3::zeros());
            let r = if contacts.as_deref().is_some_and(|c| !c.is_empty()) {
                self.solve(true, contacts.as_deref(), free, h)
            } else {
                self.cg
                    .solve(&self.a, &self.b, &mut self.delta, self.settings)
            };
            report.absorb(r);
            for i in 0..n {
                state.v[i] += self.delta[i];
                self.dv[i] += self.delta[i];
                state.x[i] = self.x0[i] + state.v[i] * h;
            }
        }
        if let Some(c) = contacts {
            c.evaluate(&state.x, &state.v);
        }
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_keeps_the_factor_to_its_limit_then_multigrid_where_there_is_a_grid() {
        let limit = AUTO_CHOLESKY_MAX_DOFS;
        for linear in [true, false] {
            for grid in [true, false] {
                assert_eq!(
                    auto_preconditioner(limit, linear, grid),
                    Preconditioner::Cholesky
                );
            }
            assert_eq!(
                auto_preconditioner(limit + 3, linear, true),
                Preconditioner::Multigrid
            );
        }
        assert_eq!(
            auto_preconditioner(limit + 3, true, false),
            Preconditioner::IncompleteCholesky
        );
        assert_eq!(
            auto_preconditioner(limit + 3, false, false),
            Preconditioner::BlockJacobi
        );
    }
}
