//! `Simulation`: the state of one vessel scene and its `step()`, the one
//! entry point of the engine. Built by [`crate::scene::build`]; owned by
//! whoever drives it (the batch runner, later the real-time thread).

use crate::mesh::{ElementKind, Mesh};
use crate::physics::integrate::{Integrator, StepReport};
use crate::physics::system::{MechanicalSystem, State};
use crate::{Real, Vec3};

/// A named node set whose mean displacement is reported.
#[derive(Debug, Clone)]
pub struct Probe {
    pub name: String,
    pub nodes: Vec<usize>,
}

/// What the scene built, for reports.
#[derive(Debug, Clone)]
pub struct SceneInfo {
    pub model: &'static str,
    pub element_kind: ElementKind,
    pub integrator: &'static str,
    pub linear_solver: &'static str,
    pub warnings: Vec<String>,
}

pub struct Simulation {
    /// Rest mesh, in metres.
    pub mesh: Mesh,
    pub system: MechanicalSystem,
    pub state: State,
    pub integrator: Integrator,
    pub dt: Real,
    pub time: Real,
    pub steps: u64,
    pub probes: Vec<Probe>,
    pub info: SceneInfo,
}

impl Simulation {
    /// Builds the solver's matrices and factorisations for the current
    /// state, so that `step()` allocates nothing afterwards.
    pub fn prepare(&mut self) {
        self.integrator.prepare(&self.system, &self.state, self.dt);
    }

    /// Advances one time step of `self.dt`.
    pub fn step(&mut self) -> StepReport {
        let r = self.integrator.step(&self.system, &mut self.state, self.dt);
        self.time += self.dt;
        self.steps += 1;
        r
    }

    /// Back to the rest shape at rest, time zero; applied forces cleared.
    /// Allocates nothing.
    pub fn reset(&mut self) {
        self.state.x.copy_from_slice(self.mesh.nodes());
        self.state.v.fill(Vec3::zeros());
        self.system.applied.fill(Vec3::zeros());
        self.time = 0.0;
        self.steps = 0;
    }

    /// Node displacements `x − X` (allocates; for reports and output).
    pub fn displacements(&self) -> Vec<Vec3> {
        self.state
            .x
            .iter()
            .zip(self.mesh.nodes())
            .map(|(x, r)| x - r)
            .collect()
    }

    pub fn max_displacement(&self) -> Real {
        self.state
            .x
            .iter()
            .zip(self.mesh.nodes())
            .map(|(x, r)| (x - r).norm())
            .fold(0.0, Real::max)
    }

    /// Largest node speed (m/s).
    pub fn max_speed(&self) -> Real {
        self.state.v.iter().map(|v| v.norm()).fold(0.0, Real::max)
    }

    /// Mean displacement of a probe's nodes.
    pub fn probe_value(&self, p: &Probe) -> Vec3 {
        let rest = self.mesh.nodes();
        let sum: Vec3 = p.nodes.iter().map(|&i| self.state.x[i] - rest[i]).sum();
        sum / p.nodes.len().max(1) as Real
    }

    pub fn kinetic_energy(&self) -> Real {
        self.system.kinetic_energy(&self.state.v)
    }

    pub fn elastic_energy(&self) -> Real {
        self.system.elastic_energy(&self.state.x)
    }

    /// False once any position or velocity is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.state
            .x
            .iter()
            .chain(&self.state.v)
            .all(|p| p.iter().all(|c| c.is_finite()))
    }

    /// Free scalar degrees of freedom.
    pub fn dofs(&self) -> usize {
        3 * self.system.n() - self.system.fixed.fixed_dofs()
    }
}
