//! `EstimateInput`: what the check needs of one step of the reduced
//! model, copied out of the simulation into buffers kept between checks
//! (the simulation thread allocates nothing to hand it over).

use crate::collision::Pose;
use crate::sim::Simulation;
use crate::{Real, Vec3};

#[derive(Debug, Clone)]
pub struct EstimateInput {
    pub tick: u64,
    pub sim_time: Real,
    /// The tool's pose at the step, when it was in the scene.
    pub tool: Option<Pose>,
    /// The force the tool felt at the step (N).
    pub tool_force: Vec3,
    pub tool_in_contact: bool,
    /// Each of the scene's loads' scale at the step.
    pub load_scale: Vec<Real>,
    /// Forces on the coarse nodes besides the tool's (N): a console's, and
    /// the instruments' contacts and friction on the wall.
    pub forces: Vec<Vec3>,
    /// The coarse nodes' displacements `x − X` (m).
    pub displacement: Vec<Vec3>,
}

impl EstimateInput {
    /// Buffers sized for `sim`.
    pub fn for_sim(sim: &Simulation) -> Self {
        let n = sim.mesh.nodes().len();
        EstimateInput {
            tick: 0,
            sim_time: 0.0,
            tool: None,
            tool_force: Vec3::zeros(),
            tool_in_contact: false,
            load_scale: sim.system.load_scale.clone(),
            forces: vec![Vec3::zeros(); n],
            displacement: vec![Vec3::zeros(); n],
        }
    }

    /// Copies the last accepted step of `sim` (`tick` names it). Allocates
    /// nothing when `self` was made for `sim`.
    pub fn fill(&mut self, sim: &Simulation, tick: u64) {
        self.tick = tick;
        self.sim_time = sim.time;
        let sample = sim.tool_sample();
        self.tool = sim
            .contact
            .as_ref()
            .filter(|c| c.tool.present)
            .map(|c| c.tool.pose);
        self.tool_force = sample.force;
        self.tool_in_contact = sample.in_contact;
        self.load_scale.clear();
        self.load_scale.extend_from_slice(&sim.system.load_scale);
        self.forces.copy_from_slice(&sim.system.applied);
        if let Some(inv) = sim.instruments.as_ref() {
            for (f, w) in self.forces.iter_mut().zip(inv.wall_friction()) {
                *f += w;
            }
            inv.wall_contacts()
                .add_evaluated_forces(&sim.state.v, &mut self.forces);
        }
        for ((d, x), rest) in self
            .displacement
            .iter_mut()
            .zip(&sim.state.x)
            .zip(sim.mesh.nodes())
        {
            *d = x - rest;
        }
    }
}
