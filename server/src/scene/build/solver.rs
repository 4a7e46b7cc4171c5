//! `[solver]` → the integrator for the assembled system: implicit Euler
//! with its linear solve, preconditioner and fill ordering, or explicit
//! Euler. The settings were checked by `check::scene`.

use crate::mesh::Mesh;
use crate::physics::integrate::{ExplicitEuler, ImplicitEuler, Integrator, LinearSolve};
use crate::physics::linalg::{CgSettings, FillOrdering, Preconditioner, TubeGrid};
use crate::physics::system::MechanicalSystem;
use crate::scene::config::{
    Generate, IntegratorKind, LinearSolverKind, OrderingKind, PreconditionerKind, SceneConfig,
};

pub(super) fn integrator(cfg: &SceneConfig, system: &MechanicalSystem, mesh: &Mesh) -> Integrator {
    let s = &cfg.solver;
    if s.integrator == IntegratorKind::ExplicitEuler {
        return Integrator::Explicit(ExplicitEuler::new(system, s.dt));
    }
    let mut ie = ImplicitEuler::new(
        system,
        CgSettings {
            max_iterations: s.max_iterations,
            tolerance: s.tolerance,
        },
        s.newton_iterations,
        s.dt,
    );
    ie.preconditioner = match s.preconditioner {
        PreconditionerKind::Auto => None,
        PreconditionerKind::BlockJacobi => Some(Preconditioner::BlockJacobi),
        PreconditionerKind::Ic0 => Some(Preconditioner::IncompleteCholesky),
        PreconditionerKind::Cholesky => Some(Preconditioner::Cholesky),
        PreconditionerKind::Multigrid => Some(Preconditioner::Multigrid),
    };
    // A generated tube's structured grid lets the multigrid coarsen it.
    if let (Some(Generate::TubeTet(t)), Mesh::Tet(m)) = (&cfg.mesh.generate, mesh) {
        if m.order() != 1 {
            return Integrator::Implicit(finish(ie, cfg));
        }
        ie.set_tube_grid(
            TubeGrid {
                around: t.around,
                along: t.along,
                through: t.through,
            },
            &m.nodes,
        );
    }
    Integrator::Implicit(finish(ie, cfg))
}

/// The fill ordering and the linear solve, for every mesh.
fn finish(mut ie: ImplicitEuler, cfg: &SceneConfig) -> ImplicitEuler {
    let s = &cfg.solver;
    ie.set_ordering(match s.ordering {
        OrderingKind::Auto => FillOrdering::Auto,
        OrderingKind::Amd => FillOrdering::Amd,
        OrderingKind::NestedDissection => FillOrdering::NestedDissection,
    });
    ie.linear = match s.linear {
        LinearSolverKind::Cg => LinearSolve::Cg,
        LinearSolverKind::Cholesky => LinearSolve::Cholesky,
    };
    ie
}

/// The linear solve's name, as reported in the scene's info.
pub(super) fn linear_solver_name(cfg: &SceneConfig) -> &'static str {
    match (cfg.solver.integrator, cfg.solver.linear) {
        (IntegratorKind::ExplicitEuler, _) => "none",
        (_, LinearSolverKind::Cg) => "cg",
        (_, LinearSolverKind::Cholesky) => "cholesky",
    }
}
