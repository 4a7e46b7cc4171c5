//! `FineShadow`: the fine model of a reduced scene, brought to
//! equilibrium under one step's inputs of the reduced model and compared
//! with it (see the module above). Built once, off the simulation
//! thread; each check is one long implicit step from the last check's
//! equilibrium (a few for a non-linear fine model), so it costs a direct
//! solve or two of the fine model, and the tool's first touch of a place
//! the fine compliance columns there.

use super::{ErrorEstimate, EstimateInput};
use crate::collision::BarycentricMapping;
use crate::mesh::Mesh;
use crate::scene::build::{build_config, shadow_scene, SceneError};
use crate::scene::config::{ModelKind, SceneConfig};
use crate::scene::SceneFiles;
use crate::sim::Simulation;
use crate::{Real, Vec3};

/// Steps of a non-linear (StVK) fine model per check, at least: Newton
/// steps towards the equilibrium, from the last check's.
const NONLINEAR_STEPS: usize = 3;

/// Most steps of one check. A linear fine model is at equilibrium after
/// one step for the contacts that step found at its start; when the tool
/// moved far since the last check, the contacts and their normals change
/// over the step, and further steps follow them (measured: 3 % off after
/// one step where the tool had moved 0.2 mm into a new place, settled
/// after the second).
const MAX_STEPS: usize = 4;

/// Another step changed the felt force and the largest displacement by
/// less than this, relatively: the check has settled.
const SETTLED: Real = 2e-3;

pub struct FineShadow {
    sim: Simulation,
    /// The coarse nodes in the fine elements.
    map: BarycentricMapping,
    steps: usize,
    /// The tool's pose at the last check (none before one, or after the
    /// tool left or a check failed).
    last_pose: Option<crate::collision::Pose>,
}

impl FineShadow {
    /// The fine model of `cfg`'s `[reduced]`, or none when the scene is
    /// not reduced (its model approximates nothing finer).
    pub fn build(
        origin: &str,
        cfg: &SceneConfig,
        files: &dyn SceneFiles,
        coarse: &Mesh,
    ) -> Result<Option<FineShadow>, SceneError> {
        let Some((shadow_origin, shadow_cfg)) = shadow_scene(origin, cfg) else {
            return Ok(None);
        };
        let mut sim = build_config(&shadow_origin, &shadow_cfg, files)?;
        // The check sets the loads' scales from the reduced model's step.
        sim.schedule.waveforms.clear();
        let Mesh::Tet(fine) = &sim.mesh else {
            return Err(SceneError::Invalid {
                origin: shadow_origin,
                field: "reduced.fine".into(),
                message: "a triangle mesh: expected a tetrahedral fine mesh".into(),
            });
        };
        let map = BarycentricMapping::onto_tets(coarse.nodes(), fine);
        sim.prepare();
        let steps = if cfg.model.kind == ModelKind::FemStvk {
            NONLINEAR_STEPS
        } else {
            1
        };
        Ok(Some(FineShadow {
            sim,
            map,
            steps,
            last_pose: None,
        }))
    }

    /// Nodes of the fine model.
    pub fn fine_nodes(&self) -> usize {
        self.sim.mesh.nodes().len()
    }

    /// Brings the fine model to equilibrium under `input` and compares.
    /// A refused fine step is an error with its reason (and the fine model
    /// starts again from rest at the next check).
    pub fn estimate(&mut self, input: &EstimateInput) -> Result<ErrorEstimate, String> {
        if input.displacement.len() != self.map.len()
            || input.load_scale.len() != self.sim.system.load_scale.len()
        {
            return Err(format!(
                "an input of {} nodes and {} loads for a check of {} nodes and {} loads",
                input.displacement.len(),
                input.load_scale.len(),
                self.map.len(),
                self.sim.system.load_scale.len()
            ));
        }
        self.apply(input);
        if let Err(why) = self.walk_tool(input) {
            self.sim.reset();
            self.last_pose = None;
            return Err(format!("the fine model's check was refused: {why}"));
        }
        let mut before = self.measures();
        for k in 0..MAX_STEPS {
            self.sim.state.v.fill(Vec3::zeros());
            if let Err(why) = self.sim.step() {
                self.sim.reset();
                self.last_pose = None;
                return Err(format!("the fine model's check was refused: {why}"));
            }
            let now = self.measures();
            if k + 1 >= self.steps && settled(before, now) {
                break;
            }
            before = now;
        }
        Ok(self.compare(input))
    }

    /// The felt force's size and the largest displacement, to tell when
    /// another step would not move them.
    fn measures(&self) -> (Real, Real) {
        let (x, rest) = (&self.sim.state.x, self.sim.mesh.nodes());
        let largest = x
            .iter()
            .zip(rest)
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, Real::max);
        (self.sim.tool_sample().force.norm(), largest)
    }

    /// The reduced step's loads, forces and tool on the fine model.
    fn apply(&mut self, input: &EstimateInput) {
        let sys = &mut self.sim.system;
        sys.load_scale.copy_from_slice(&input.load_scale);
        sys.applied.fill(Vec3::zeros());
        for (i, f) in input.forces.iter().enumerate() {
            if *f != Vec3::zeros() {
                for (n, w) in self.map.entries(i) {
                    sys.applied[n as usize] += f * w;
                }
            }
        }
        if let (Some(tc), None) = (self.sim.contact.as_mut(), input.tool) {
            tc.release();
            self.last_pose = None;
        }
    }

    /// Brings the tool to the input's pose through equilibria a quarter of
    /// its radius apart, from the last check's pose (or, touching for the
    /// first time, from a radius back along the felt force: out of the
    /// wall for any press shallower than the tool is wide). Why: placed
    /// at once deep in the wall, the contacts found at the rest shape are
    /// not those a press reaches, and the equilibrium from them is
    /// another one (measured: 1.2 mm deep at once, 110 mN against the
    /// press's 44 mN); walked there, it is the press's.
    fn walk_tool(&mut self, input: &EstimateInput) -> Result<(), crate::guard::Divergence> {
        let (Some(tc), Some(to)) = (self.sim.contact.as_mut(), input.tool) else {
            return Ok(());
        };
        let step = 0.25 * tc.tool.radius;
        let from = match self.last_pose {
            Some(p) => p.position,
            None => {
                let back = input.tool_force.try_normalize(0.0).unwrap_or(Vec3::zeros());
                to.position + back * tc.tool.radius
            }
        };
        let way = to.position - from;
        let legs = (way.norm() / step).ceil().max(1.0) as usize;
        for k in 1..legs {
            let mut at = to;
            at.position = from + way * (k as Real / legs as Real);
            self.sim.contact.as_mut().expect("checked above").place(at);
            self.sim.state.v.fill(Vec3::zeros());
            self.sim.step()?;
        }
        self.sim.contact.as_mut().expect("checked above").place(to);
        self.last_pose = Some(to);
        Ok(())
    }

    fn compare(&self, input: &EstimateInput) -> ErrorEstimate {
        let (x, rest) = (&self.sim.state.x, self.sim.mesh.nodes());
        let (mut worst, mut largest) = (0.0 as Real, 0.0 as Real);
        for (i, shown) in input.displacement.iter().enumerate() {
            let fine: Vec3 = self
                .map
                .entries(i)
                .map(|(n, w)| (x[n as usize] - rest[n as usize]) * w)
                .sum();
            worst = worst.max((shown - fine).norm());
            largest = largest.max(fine.norm());
        }
        let sample = self.sim.tool_sample();
        let felt = (sample.in_contact || input.tool_in_contact).then(|| {
            // Along the fine contact's normal (the reduced force's
            // direction when only it touches): the shadow has no friction.
            let n = if sample.in_contact {
                sample.normal
            } else {
                input.tool_force.try_normalize(0.0).unwrap_or(sample.normal)
            };
            (input.tool_force.dot(&n), sample.force.dot(&n))
        });
        ErrorEstimate {
            tick: input.tick,
            sim_time: input.sim_time,
            displacement: worst,
            // Over the larger of the two, as the force's: a wall the fine
            // model leaves at rest and the reduced one moves is 100 % off.
            displacement_relative: ratio(worst, largest.max(worst)),
            force: felt.map(|(r, f)| r - f),
            force_relative: felt.map(|(r, f)| ratio((r - f).abs(), r.abs().max(f.abs()))),
            fine_force: felt.map(|(_, f)| f),
        }
    }
}

fn settled(before: (Real, Real), now: (Real, Real)) -> bool {
    let close = |a: Real, b: Real| (a - b).abs() <= SETTLED * a.abs().max(b.abs());
    close(before.0, now.0) && close(before.1, now.1)
}

/// `a / b`, 0 when both are 0 (nothing moved, nothing is off).
fn ratio(a: Real, b: Real) -> Real {
    if a == 0.0 {
        0.0
    } else {
        a / b
    }
}
