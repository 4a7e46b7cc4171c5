//! `Simulation`: the state of one vessel scene and its `step()`, the one
//! entry point of the engine. Built by [`crate::scene::build`]; owned by
//! whoever drives it (the batch runner, later the real-time thread).

use crate::collision::{CollisionSurface, Pose, ToolContact, ToolSample, VisualModel};
use crate::guard::{Divergence, Guard, GuardSettings};
use crate::instrument::{InVessel, JointCommand};
use crate::mesh::{ElementKind, Mesh};
use crate::physics::contact::ContactPoint;
use crate::physics::integrate::{Integrator, StepReport};
use crate::physics::schedule::Schedule;
use crate::physics::system::{MechanicalSystem, State};
use crate::{Real, Vec3};

/// Solves of one step with contacts found at its end before those still
/// unsettled fall back to the clamped law (each pass drops at least one
/// contact; two settle every release seen in the tests).
const MAX_ACTIVE_SET_PASSES: usize = 4;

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
    /// The scene's loads as built (a reduced scene's act on its fine
    /// model, so its coarse system holds none).
    pub loads: usize,
    pub warnings: Vec<String>,
}

pub struct Simulation {
    /// Rest mesh, in metres.
    pub mesh: Mesh,
    pub system: MechanicalSystem,
    pub state: State,
    pub integrator: Integrator,
    pub time: Real,
    pub steps: u64,
    pub probes: Vec<Probe>,
    pub info: SceneInfo,
    /// The tool and its contacts, when the scene has a `[tool]`.
    pub contact: Option<ToolContact>,
    /// The guidewires and catheters, when the scene has `[[instrument]]`s.
    pub instruments: Option<Box<InVessel>>,
    /// The applied forces before the instruments' friction joined them
    /// for a step (put back after it).
    pub(crate) applied_before: Vec<Vec3>,
    /// The renderer's mapped surface, when the scene has a `[visual]`.
    pub visual: Option<VisualModel>,
    /// The rest surface used to place `servo_cf` forces in scenes without a
    /// tool ([`Simulation::enable_surface_forces`]).
    pub surface_locator: Option<(CollisionSurface, Vec<u32>)>,
    /// Judges every step and keeps the state to go back to.
    pub(crate) guard: Guard,
    /// Moving clamps and load waveforms.
    pub schedule: Schedule,
    /// The time and step count at the last change of step size: `time` is
    /// counted from them as `steps × dt`, not summed step by step, so a
    /// report says 0.2 s after 200 steps of 1 ms, not 0.19999999999999998.
    pub(crate) clock: (Real, u64),
}

impl Simulation {
    /// Builds the solver's matrices and factorisations for the current
    /// state, so that `step()` allocates nothing afterwards.
    pub fn prepare(&mut self) {
        self.integrator.prepare(&self.system, &self.state);
    }

    /// Advances one time step of [`Self::dt`] — the tool one stretch towards
    /// its commanded pose, its contacts, the implicit step with them and
    /// the contact sample the haptic loop renders — and keeps it only if
    /// the [`Guard`] accepts it. A refused step leaves nothing behind: the
    /// state, time, step count, tool pose, contact memory and sample are
    /// those before it, and the reason is returned. Allocates nothing.
    pub fn step(&mut self) -> Result<StepReport, Divergence> {
        let h = self.dt();
        let t_end = self.clock.0 + (self.steps + 1 - self.clock.1) as Real * h;
        if let Some(inv) = self.instruments.as_mut() {
            // The rods against the wall where the tick found it, before
            // anything else moves (refused, nothing has).
            inv.step_rods(&self.state.x, h)
                .map_err(Divergence::Instrument)?;
        }
        self.guard.save(&self.state);
        self.system.begin_step(h);
        self.schedule
            .before_step(t_end, h, &mut self.system, &mut self.state);
        let r = match (self.contact.as_mut(), self.instruments.as_mut()) {
            (None, Some(inv)) => {
                // The wall against the rods where they now are, their
                // friction held over the step.
                self.applied_before.copy_from_slice(&self.system.applied);
                for (a, f) in self.system.applied.iter_mut().zip(inv.wall_friction()) {
                    *a += f;
                }
                let r = self.integrator.step(
                    &self.system,
                    &mut self.state,
                    Some(inv.wall_contacts_mut()),
                );
                self.system.applied.copy_from_slice(&self.applied_before);
                r
            }
            (None, None) => self.integrator.step(&self.system, &mut self.state, None),
            (Some(tc), _) => {
                tc.save();
                tc.advance(h);
                tc.detect(&self.state.x, h);
                let mut r =
                    self.integrator
                        .step(&self.system, &mut self.state, Some(&mut tc.contacts));
                let predict = self.integrator.is_implicit();
                if tc.ran_into(&self.state.x, h, predict) {
                    // The wall ran into the tool within the step: solve the
                    // step again from its start with those contacts, until
                    // none of them pulls (an active set on the contacts the
                    // end of the step found).
                    let mut passes = 0;
                    loop {
                        self.guard.restore(&mut self.state);
                        self.schedule
                            .before_step(t_end, h, &mut self.system, &mut self.state);
                        r = self.integrator.step(
                            &self.system,
                            &mut self.state,
                            Some(&mut tc.contacts),
                        );
                        passes += 1;
                        if !tc.contacts.drop_pulling() {
                            break;
                        }
                        if passes == MAX_ACTIVE_SET_PASSES {
                            tc.contacts.clamp_predicted();
                        }
                    }
                }
                tc.sample = contact_sample(tc, &self.integrator, &self.state);
                r
            }
        };
        self.schedule.after_step(t_end, h, &mut self.state);
        let verdict = self
            .guard
            .check(&self.mesh, &self.state, &r, self.contact.as_ref());
        match verdict {
            Ok(()) => {
                if let Some(tc) = self.contact.as_mut() {
                    tc.commit();
                }
                if let Some(inv) = self.instruments.as_mut() {
                    inv.commit(h);
                }
                // Only an accepted step moves a viscoelastic wall's memory.
                self.system.commit(&self.state.x);
                self.time = t_end;
                self.steps += 1;
                Ok(r)
            }
            Err(d) => {
                self.guard.restore(&mut self.state);
                if let Some(tc) = self.contact.as_mut() {
                    tc.restore();
                }
                if let Some(inv) = self.instruments.as_mut() {
                    inv.undo();
                }
                self.integrator.discard_step();
                Err(d)
            }
        }
    }

    /// The step size (s).
    pub fn dt(&self) -> Real {
        self.integrator.step_size()
    }

    /// Changes the step size, the one way it changes: checked against the
    /// range a scene may ask for, and the integrator's kept matrices and
    /// factors dropped so that the next step builds them for the new size.
    pub fn set_dt(&mut self, dt: Real) -> Result<(), String> {
        crate::limits::DT.check(dt)?;
        self.integrator.set_step_size(dt);
        self.clock = (self.time, self.steps);
        // A viscoelastic wall's step matrix depends on the step: set it
        // now, so a `prepare` before the next step builds the right one.
        self.system.begin_step(dt);
        Ok(())
    }

    /// What the guard checks after every step (the server's `[recovery]`
    /// sets the speed bound and the inversion check).
    pub fn set_guard(&mut self, settings: GuardSettings) {
        self.guard.settings = settings;
    }

    /// Commands the tool's pose for the next step (position in m,
    /// quaternion `[w, x, y, z]`, already checked finite and non-zero).
    /// Without a `[tool]` this does nothing.
    pub fn set_tool_pose(&mut self, position: [Real; 3], orientation: [Real; 4]) {
        if let Some(tc) = self.contact.as_mut() {
            tc.set_pose(Pose::from_wxyz(position, orientation));
        }
    }

    /// Takes the tool out of contact and clears every applied force: the
    /// vessel is left to itself until the next pose places the tool again;
    /// the instruments' drives hold their joints where they are.
    /// Allocates nothing.
    pub fn release_tool(&mut self) {
        if let Some(tc) = self.contact.as_mut() {
            tc.release();
        }
        if let Some(inv) = self.instruments.as_mut() {
            inv.hold();
        }
        self.system.applied.fill(Vec3::zeros());
    }

    /// Commands instrument `k`'s joints (position or rates; the command
    /// path has checked them against the drive's limits). Returns false
    /// when the scene has no instrument `k`.
    pub fn command_instrument(&mut self, k: usize, command: JointCommand) -> bool {
        match self.instruments.as_mut() {
            Some(inv) if k < inv.len() => {
                inv.command(k, command);
                true
            }
            _ => false,
        }
    }

    /// The last step's contact sample (no contact without a tool).
    pub fn tool_sample(&self) -> ToolSample {
        self.contact
            .as_ref()
            .map(|c| c.sample)
            .unwrap_or_else(ToolSample::none)
    }

    /// Builds the rest-shape surface that places `servo_cf` surface-point
    /// forces in a scene without a tool (with a tool, its collision surface
    /// at the current shape does).
    pub fn enable_surface_forces(&mut self) {
        if self.contact.is_none() && self.surface_locator.is_none() {
            let thickness = 0.0;
            let s = CollisionSurface::of_mesh(&self.mesh, thickness);
            let scratch = Vec::with_capacity(s.triangles.len());
            self.surface_locator = Some((s, scratch));
        }
    }

    /// Adds a force (N) at the collision surface's point nearest to `p`
    /// (m), spread barycentrically onto the nodes; kept until forces are
    /// cleared. Returns the point it was applied at, or `None` when the
    /// scene has no surface to place it on. Allocates nothing.
    pub fn apply_force_at(&mut self, p: Vec3, force: Vec3) -> Option<Vec3> {
        let at: ContactPoint = match (self.contact.as_mut(), self.surface_locator.as_mut()) {
            (Some(tc), _) => tc.nearest_surface_point(p)?,
            (None, Some((s, scratch))) => s.nearest(p, scratch)?,
            (None, None) => return None,
        };
        for k in 0..at.count {
            self.system.applied[at.nodes[k] as usize] += force * at.weights[k];
        }
        Some(at.point)
    }

    /// Back to the rest shape at rest, time zero; applied forces cleared.
    /// Allocates nothing.
    pub fn reset(&mut self) {
        self.state.x.copy_from_slice(self.mesh.nodes());
        self.state.v.fill(Vec3::zeros());
        self.system.applied.fill(Vec3::zeros());
        self.system.reset_memory();
        if let Integrator::Modal(m) = &mut self.integrator {
            m.reset();
        }
        self.time = 0.0;
        self.clock = (0.0, 0);
        self.steps = 0;
        if let Some(tc) = self.contact.as_mut() {
            tc.reset();
        }
        if let Some(inv) = self.instruments.as_mut() {
            inv.reset();
        }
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
        match &self.integrator {
            // The elasticity lives in the fine model the basis reduces.
            Integrator::Modal(m) => m.elastic_energy(),
            _ => self.system.elastic_energy(&self.state.x),
        }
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

/// The haptic sample of a finished step: the contacts evaluated at the
/// end-of-step state (what the vessel actually received), their reaction
/// on the tool and the stiffness the tool felt.
fn contact_sample(tc: &ToolContact, integrator: &Integrator, state: &State) -> ToolSample {
    let set = &tc.contacts;
    if set.is_empty() {
        return ToolSample::none();
    }
    let reaction = set.reaction(&state.v, tc.tool.pose.position, tc.tool.radius);
    let mut weight = 0.0;
    let mut point = Vec3::zeros();
    let mut depth: Real = 0.0;
    for (i, c) in set.contacts().iter().enumerate() {
        let l = set.normal_force(i);
        weight += l;
        point += c.gather(&state.x) * l;
        depth = depth.max(set.penetration_now(i, &state.x));
    }
    let in_contact = weight > 0.0;
    if !in_contact {
        // Touching geometry but separating: no force, exactly.
        return ToolSample {
            contacts: set.len(),
            ..ToolSample::none()
        };
    }
    let f = reaction.force;
    let fnorm = f.norm();
    ToolSample {
        in_contact,
        force: f,
        torque: reaction.torque,
        point: point / weight,
        normal: if fnorm > 0.0 {
            f / fnorm
        } else {
            Vec3::zeros()
        },
        depth: depth.max(0.0),
        stiffness: integrator.felt_stiffness(set),
        contacts: set.len(),
    }
}
