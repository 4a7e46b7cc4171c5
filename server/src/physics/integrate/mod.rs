//! Time integrators: implicit (backward) Euler, one linearised step with
//! optional extra Newton iterations and a CG solve, and symplectic
//! (explicit) Euler for comparison and stability tests.

mod explicit_euler;
mod implicit_euler;

pub use explicit_euler::ExplicitEuler;
pub use implicit_euler::{ImplicitEuler, LinearSolve};

use super::contact::ContactSet;
use super::linalg::CgResult;
use super::reduced::ModalEuler;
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
    /// The largest relative residual of the step's solves (infinite when
    /// one was not finite): what the guard judges the solve by.
    pub worst_residual: Real,
    /// An element whose tangent could not be formed in the step (it is
    /// inverted or flat at a point): the guard refuses the step naming it.
    pub inverted_element: Option<usize>,
}

impl StepReport {
    fn absorb(&mut self, r: CgResult) {
        self.cg_iterations += r.iterations;
        self.relative_residual = r.relative_residual;
        self.positive_definite &= r.positive_definite;
        self.worst_residual = if r.relative_residual.is_finite() {
            self.worst_residual.max(r.relative_residual)
        } else {
            Real::INFINITY
        };
    }
}

/// An integrator advances a state by one step of its step size, which it
/// owns so that what it keeps (matrices, factors) always matches it.
/// Built once per scene, so the size difference of the variants costs
/// nothing.
#[allow(clippy::large_enum_variant)]
pub enum Integrator {
    Implicit(ImplicitEuler),
    Explicit(ExplicitEuler),
    /// Implicit Euler in a fine model's reduced basis
    /// ([`crate::physics::reduced`]).
    Modal(Box<ModalEuler>),
}

impl Integrator {
    /// One step; `contacts`, when the scene has a tool, are the ones
    /// detected for this step.
    pub fn step(
        &mut self,
        sys: &MechanicalSystem,
        state: &mut State,
        contacts: Option<&mut ContactSet>,
    ) -> StepReport {
        let mut report = match self {
            Integrator::Implicit(i) => i.step(sys, state, contacts),
            Integrator::Explicit(e) => e.step(sys, state, contacts),
            Integrator::Modal(m) => m.step(sys, state, contacts),
        };
        report.inverted_element = sys.inverted_element();
        report
    }

    /// The step size (s).
    pub fn step_size(&self) -> Real {
        match self {
            Integrator::Implicit(i) => i.step_size(),
            Integrator::Explicit(e) => e.step_size(),
            Integrator::Modal(m) => m.step_size(),
        }
    }

    /// Steps by `h` from now on, dropping whatever was kept for the old
    /// size.
    pub fn set_step_size(&mut self, h: Real) {
        match self {
            Integrator::Implicit(i) => i.set_step_size(h),
            Integrator::Explicit(e) => e.set_step_size(h),
            Integrator::Modal(m) => m.set_step_size(h),
        }
    }

    /// The stiffness the tool felt in `contacts` during the last step.
    pub fn felt_stiffness(&self, contacts: &ContactSet) -> crate::Mat3 {
        match self {
            Integrator::Implicit(i) => i.felt_stiffness(contacts),
            Integrator::Explicit(_) => -contacts.rigid_stiffness(),
            Integrator::Modal(m) => m.felt_stiffness(contacts),
        }
    }

    /// Builds what the first step would otherwise build (matrices,
    /// factorisations), so that stepping allocates nothing.
    pub fn prepare(&mut self, sys: &MechanicalSystem, state: &State) {
        if let Integrator::Implicit(i) = self {
            i.prepare(sys, &state.x);
        }
    }

    /// Forgets kept matrices and factorisations (damping or constraints
    /// changed; a change of step size goes through
    /// [`Self::set_step_size`]).
    pub fn invalidate(&mut self) {
        if let Integrator::Implicit(i) = self {
            i.invalidate();
        }
    }

    /// Forgets what a rejected step left behind: its warm start and any
    /// preconditioner rebuilt at its (bad) state.
    pub fn discard_step(&mut self) {
        match self {
            Integrator::Implicit(i) => i.discard_step(),
            Integrator::Modal(m) => m.discard_step(),
            Integrator::Explicit(_) => {}
        }
    }

    /// True when the step solves a system linearised about its start (so
    /// contacts found at its end can be given their force at the end).
    pub fn is_implicit(&self) -> bool {
        matches!(self, Integrator::Implicit(_) | Integrator::Modal(_))
    }

    pub fn name(&self) -> &'static str {
        match self {
            Integrator::Implicit(_) => "implicit-euler",
            Integrator::Explicit(_) => "explicit-euler",
            Integrator::Modal(_) => "modal-euler",
        }
    }

    /// What the linear solver is doing, for reports.
    pub fn solver_stats(&self) -> SolverStats {
        use crate::physics::linalg::Preconditioner;
        match self {
            Integrator::Explicit(_) => SolverStats::default(),
            Integrator::Modal(_) => SolverStats {
                preconditioner: "none (reduced)",
                ..SolverStats::default()
            },
            Integrator::Implicit(ie) => {
                let chol = ie.direct().or(ie.cg().cholesky());
                let mg = ie.cg().multigrid().filter(|_| ie.direct().is_none());
                SolverStats {
                    preconditioner: if ie.direct().is_some() {
                        "none (direct)"
                    } else {
                        match ie.cg().preconditioner() {
                            Preconditioner::BlockJacobi => "block-jacobi",
                            Preconditioner::IncompleteCholesky => "ic0",
                            Preconditioner::Cholesky => "cholesky",
                            Preconditioner::Multigrid => "multigrid",
                        }
                    },
                    factor_s: chol.map(|c| c.factor_seconds),
                    analyse_s: chol.map(|c| c.analyse_seconds),
                    factor_nnz_l: chol.map(|c| c.nnz_l()),
                    ordering: chol.map(|c| c.ordering),
                    matrix_nnz_lower: chol.map(|c| c.nnz_lower()),
                    multigrid_levels: mg.map(|m| {
                        m.grids()
                            .iter()
                            .map(|g| [g.around, g.along, g.through])
                            .collect()
                    }),
                    multigrid_operator_complexity: mg.map(|m| m.operator_complexity()),
                    multigrid_setup_s: mg.map(|m| m.setup_seconds),
                }
            }
        }
    }
}

/// The linear solver's state: which preconditioner ended up in use, and
/// for a Cholesky factor its last factor time and fill.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SolverStats {
    pub preconditioner: &'static str,
    pub factor_s: Option<Real>,
    pub analyse_s: Option<Real>,
    /// Non-zeros of L.
    pub factor_nnz_l: Option<usize>,
    /// Non-zeros of A's lower triangle (fill = factor_nnz_l / this).
    pub matrix_nnz_lower: Option<usize>,
    /// The factor's fill-reducing ordering (`amd` or `nested-dissection`).
    pub ordering: Option<&'static str>,
    /// The multigrid hierarchy's grids (around, along, through), fine
    /// first, and its operator complexity, when multigrid is in use.
    pub multigrid_levels: Option<Vec<[usize; 3]>>,
    pub multigrid_operator_complexity: Option<Real>,
    /// Wall time of the hierarchy's last build or refresh (s).
    pub multigrid_setup_s: Option<Real>,
}
