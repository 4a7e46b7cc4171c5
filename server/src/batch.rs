//! The batch runner behind `vesseld run`: steps a simulation as fast as it
//! can (no real-time pacing), times every step, and reports one JSON
//! object. A step the guard refuses (non-finite, too fast, inverted, a
//! failed solve, an implausible contact) stops the run, which says at
//! which step and why; `finite` is true only for a run that did not stop
//! so and whose every reported number is finite.

pub use crate::estimate::BatchEstimate;
use crate::estimate::EstimateReport;
use crate::instrument::{JointCommand, Joints};
use crate::joint_trace::JointTrace;
use crate::physics::integrate::Integrator;
use crate::sim::Simulation;
use crate::trace::ToolTrace;
use crate::Real;
pub use hdrhistogram::Histogram;
use serde::Serialize;
use std::collections::BTreeMap;
use std::time::Instant;

/// When to stop.
#[derive(Debug, Clone, Copy)]
pub struct RunLimits {
    /// Maximum number of steps.
    pub steps: u64,
    /// Stop once the largest node speed (m/s) falls below this.
    pub until_static: Option<Real>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Percentiles {
    pub p50: Real,
    pub p99: Real,
    pub max: Real,
}

#[derive(Debug, Clone, Serialize)]
pub struct CgIterations {
    pub mean: Real,
    pub max: usize,
}

/// The JSON report of a batch run.
#[derive(Debug, Clone, Serialize)]
pub struct BatchReport {
    pub scene: String,
    pub model: String,
    pub element_kind: String,
    pub integrator: String,
    pub linear_solver: String,
    /// The CG preconditioner in use at the end of the run.
    pub preconditioner: String,
    /// Last numeric Cholesky factorisation time (s), when there is one.
    pub factor_s: Option<Real>,
    /// Symbolic analysis time (s), once per run.
    pub analyse_s: Option<Real>,
    /// Non-zeros of the Cholesky factor L and of A's lower triangle.
    pub factor_nnz_l: Option<usize>,
    pub matrix_nnz_lower: Option<usize>,
    /// The factor's fill-reducing ordering (`amd` or `nested-dissection`).
    pub factor_ordering: Option<String>,
    /// With the multigrid preconditioner: its grids (around, along,
    /// through), fine first, the stored blocks of all levels over the fine
    /// matrix's, and the time of its last build or refresh (s).
    pub multigrid_levels: Option<Vec<[usize; 3]>>,
    pub multigrid_operator_complexity: Option<Real>,
    pub multigrid_setup_s: Option<Real>,
    pub nodes: usize,
    pub elements: usize,
    pub dofs: usize,
    pub steps: u64,
    pub dt: Real,
    pub sim_time_s: Real,
    pub wall_s: Real,
    pub steps_per_s: Real,
    pub step_us: Percentiles,
    pub cg_iterations: CgIterations,
    pub max_displacement_m: Real,
    pub max_speed_m_s: Real,
    pub probes: BTreeMap<String, [Real; 3]>,
    pub kinetic_energy: Real,
    pub elastic_energy: Real,
    /// The run reached its end without a refused step, and every number in
    /// this report is finite.
    pub finite: bool,
    /// The step the guard refused, if one was (the run stops there; the
    /// values above are those of the last good step).
    pub failed_at_step: Option<u64>,
    /// Why that step was refused.
    pub failure: Option<String>,
    /// True when `--until-static` was given and reached.
    pub reached_static: Option<bool>,
    pub warnings: Vec<String>,
    /// Contact statistics, for scenes with a tool.
    pub contact: Option<ContactReport>,
    /// What each instrument met and ended at, for scenes with
    /// `[[instrument]]`s.
    pub instruments: Option<Vec<InstrumentReport>>,
    /// How far off the model was, checked as it ran
    /// ([`crate::estimate`]), or why it was not.
    pub error_estimate: EstimateReport,
}

/// One instrument over a run: where its joints ended, what the drive
/// applied there (`measured_jf`), and the extremes on the way.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct InstrumentReport {
    pub name: String,
    pub kind: String,
    /// The rod's nodes at the end (the inserted part).
    pub nodes: usize,
    pub insertion_m: Real,
    pub rotation_rad: Real,
    /// The drive's axial force (N, > 0 pushing) and torque (N·m) at the
    /// end.
    pub axial_force_n: Real,
    pub torque_n_m: Real,
    pub max_axial_force_n: Real,
    pub max_torque_n_m: Real,
    pub tip_m: [Real; 3],
    pub max_tip_force_n: Real,
    /// Most nodes on the wall at once.
    pub max_contacts: usize,
    /// Steps whose tip force was above the scene's `perforation_force_n`.
    pub steps_over_perforation_force: u64,
}

impl InstrumentReport {
    fn numbers(&self) -> [Real; 10] {
        [
            self.insertion_m,
            self.rotation_rad,
            self.axial_force_n,
            self.torque_n_m,
            self.max_axial_force_n,
            self.max_torque_n_m,
            self.tip_m[0],
            self.tip_m[1],
            self.tip_m[2],
            self.max_tip_force_n,
        ]
    }
}

/// A recorded push-and-turn replayed into a scene's instruments: each
/// column of the trace matched to the scene's instrument of its name.
#[derive(Debug, Clone)]
pub struct JointReplay<'a> {
    pub trace: &'a JointTrace,
    /// (the trace's instrument, the scene's instrument).
    columns: Vec<(usize, usize)>,
}

impl<'a> JointReplay<'a> {
    /// Every instrument of the trace must be one of the scene's, and every
    /// insertion within its travel; the message names the first that is
    /// not (and the scene's instruments, or the travel).
    pub fn new(trace: &'a JointTrace, sim: &Simulation) -> Result<JointReplay<'a>, String> {
        let Some(inv) = sim.instruments.as_deref() else {
            return Err("the scene has no [[instrument]] for a joint trace to drive".into());
        };
        let columns = trace
            .instruments
            .iter()
            .enumerate()
            .map(|(c, name)| {
                inv.index_of(name).map(|k| (c, k)).ok_or_else(|| {
                    let names: Vec<&str> = inv.setups.iter().map(|s| s.name.as_str()).collect();
                    format!(
                        "instrument \"{name}\" of the trace is not in the scene; expected one of {}",
                        names.join(", ")
                    )
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        // The served path refuses a servo_jp beyond the travel (the
        // daemon's command check, by the same JointLimits); a replay must
        // not clamp it silently either.
        for &(c, k) in &columns {
            let limits = inv.setups[k].limits;
            for s in &trace.samples {
                limits.check_insertion(s.joints[c].0).map_err(|m| {
                    format!(
                        "instrument \"{}\" at t = {} s: {m}",
                        trace.instruments[c], s.t
                    )
                })?;
            }
        }
        Ok(JointReplay { trace, columns })
    }

    /// Commands each instrument to its joints at time `t` (`hint`: where
    /// the last lookup ended, for a replay that goes forward).
    pub fn command(&self, sim: &mut Simulation, t: Real, hint: &mut usize) {
        for &(c, k) in &self.columns {
            let (insertion, rotation) = self.trace.joints_at(c, t, hint);
            sim.command_instrument(
                k,
                JointCommand::Position(Joints {
                    insertion,
                    rotation,
                }),
            );
        }
    }
}

/// The extremes of each instrument's samples over a run.
fn tally_instruments(sim: &Simulation, tally: &mut [InstrumentReport]) {
    let Some(inv) = sim.instruments.as_deref() else {
        return;
    };
    for (r, s) in tally.iter_mut().zip(inv.samples()) {
        r.max_axial_force_n = r.max_axial_force_n.max(s.effort.force.abs());
        r.max_torque_n_m = r.max_torque_n_m.max(s.effort.torque.abs());
        r.max_tip_force_n = r.max_tip_force_n.max(s.tip_force.norm());
        r.max_contacts = r.max_contacts.max(s.contacts);
        r.steps_over_perforation_force += u64::from(s.perforation);
    }
}

/// Where each instrument ended, with the run's extremes.
fn finish_instruments(sim: &Simulation, tally: &mut [InstrumentReport]) {
    let Some(inv) = sim.instruments.as_deref() else {
        return;
    };
    for (k, (r, s)) in tally.iter_mut().zip(inv.samples()).enumerate() {
        r.nodes = inv.deployed(k).rod().nodes();
        r.insertion_m = s.joints.insertion;
        r.rotation_rad = s.joints.rotation;
        r.axial_force_n = s.effort.force;
        r.torque_n_m = s.effort.torque;
        r.tip_m = [s.tip.x, s.tip.y, s.tip.z];
    }
}

fn instrument_tally(sim: &Simulation) -> Option<Vec<InstrumentReport>> {
    let inv = sim.instruments.as_deref()?;
    Some(
        inv.setups
            .iter()
            .map(|s| InstrumentReport {
                name: s.name.clone(),
                kind: s.kind.to_string(),
                nodes: 0,
                insertion_m: 0.0,
                rotation_rad: 0.0,
                axial_force_n: 0.0,
                torque_n_m: 0.0,
                max_axial_force_n: 0.0,
                max_torque_n_m: 0.0,
                tip_m: [0.0; 3],
                max_tip_force_n: 0.0,
                max_contacts: 0,
                steps_over_perforation_force: 0,
            })
            .collect(),
    )
}

/// What the tool met over a run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ContactReport {
    pub steps_in_contact: u64,
    /// Largest force on the tool (N).
    pub max_force_n: Real,
    /// Mean force magnitude over the steps in contact (N).
    pub mean_force_n: Real,
    /// Deepest penetration (m).
    pub max_depth_m: Real,
}

/// Step times in ns, from 1 ns to an hour, to three significant digits
/// (HdrHistogram: each percentile within 0.1 % of a recorded time; memory
/// fixed however long the run, and recording never allocates). Every
/// percentile of step times the project reports comes from one of these.
pub fn step_times() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 3_600_000_000_000, 3).expect("valid bounds")
}

/// The median, 99th percentile and largest of `h` (ns) in µs; zeros when
/// nothing was recorded.
pub fn percentiles(h: &Histogram<u64>) -> Percentiles {
    let us = |ns: u64| if h.is_empty() { 0.0 } else { ns as Real * 1e-3 };
    Percentiles {
        p50: us(h.value_at_quantile(0.5)),
        p99: us(h.value_at_quantile(0.99)),
        max: us(h.max()),
    }
}

/// Runs `sim` within `limits` and reports. `progress` is called every
/// ~second of wall time with the step count (for long runs).
pub fn run(
    scene: &str,
    sim: &mut Simulation,
    limits: RunLimits,
    progress: impl FnMut(u64),
) -> BatchReport {
    run_with_trace(scene, sim, limits, None, progress)
}

/// As [`run`], the tool following `trace` (its pose at the end time of
/// each step); the trace's time starts at the simulation's zero.
pub fn run_with_trace(
    scene: &str,
    sim: &mut Simulation,
    limits: RunLimits,
    trace: Option<&ToolTrace>,
    progress: impl FnMut(u64),
) -> BatchReport {
    run_replaying(scene, sim, limits, trace, None, None, progress)
}

/// As [`run_with_trace`], the instruments' joints also following `joints`
/// (their joints at the end time of each step), and a reduced model
/// checked by `estimate` as it goes (its checks' time is not the run's).
pub fn run_replaying(
    scene: &str,
    sim: &mut Simulation,
    limits: RunLimits,
    trace: Option<&ToolTrace>,
    joints: Option<&JointReplay>,
    mut estimate: Option<&mut BatchEstimate>,
    mut progress: impl FnMut(u64),
) -> BatchReport {
    let mut check_s = 0.0;
    let mut hint = 0;
    let mut joint_hint = 0;
    let mut instruments = instrument_tally(sim);
    let mut contact = sim.contact.as_ref().map(|_| ContactReport {
        steps_in_contact: 0,
        max_force_n: 0.0,
        mean_force_n: 0.0,
        max_depth_m: 0.0,
    });
    let mut force_sum = 0.0;
    let mut times = step_times();
    let (mut cg_sum, mut cg_max) = (0usize, 0usize);
    let mut failed_at_step = None;
    let mut failure = None;
    let mut reached_static = limits.until_static.map(|_| false);
    let start = Instant::now();
    let mut last_progress = start;
    let mut done = 0u64;
    while done < limits.steps {
        if let Some(tr) = trace {
            let (p, q) = tr.pose_at(sim.time + sim.dt(), &mut hint);
            let q = q.into_inner();
            sim.set_tool_pose([p.x, p.y, p.z], [q.w, q.i, q.j, q.k]);
        }
        if let Some(j) = joints {
            j.command(sim, sim.time + sim.dt(), &mut joint_hint);
        }
        let t0 = Instant::now();
        let stepped = sim.step();
        times.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
        let r = match stepped {
            Ok(r) => r,
            Err(d) => {
                failed_at_step = Some(sim.steps + 1);
                failure = Some(d.to_string());
                break;
            }
        };
        if let Some(c) = contact.as_mut() {
            let s = sim.tool_sample();
            if s.in_contact {
                let f = s.force.norm();
                c.steps_in_contact += 1;
                c.max_force_n = c.max_force_n.max(f);
                c.max_depth_m = c.max_depth_m.max(s.depth);
                force_sum += f;
            }
        }
        if let Some(tally) = instruments.as_mut() {
            tally_instruments(sim, tally);
        }
        if let Some(e) = estimate.as_deref_mut() {
            check_s += e.after_step(sim);
        }
        done += 1;
        cg_sum += r.cg_iterations;
        cg_max = cg_max.max(r.cg_iterations);
        if let Some(tol) = limits.until_static {
            if sim.max_speed() < tol {
                reached_static = Some(true);
                break;
            }
        }
        if last_progress.elapsed().as_secs_f64() >= 1.0 {
            progress(done);
            last_progress = Instant::now();
        }
    }
    let wall_s = start.elapsed().as_secs_f64() - check_s;
    if let Some(tally) = instruments.as_mut() {
        finish_instruments(sim, tally);
    }
    let probes = sim
        .probes
        .iter()
        .map(|p| {
            let v = sim.probe_value(p);
            (p.name.clone(), [v.x, v.y, v.z])
        })
        .collect();
    let solver = sim.integrator.solver_stats();
    let mut report = BatchReport {
        scene: scene.to_string(),
        preconditioner: solver.preconditioner.to_string(),
        factor_s: solver.factor_s,
        analyse_s: solver.analyse_s,
        factor_nnz_l: solver.factor_nnz_l,
        matrix_nnz_lower: solver.matrix_nnz_lower,
        factor_ordering: solver.ordering.map(str::to_string),
        multigrid_levels: solver.multigrid_levels,
        multigrid_operator_complexity: solver.multigrid_operator_complexity,
        multigrid_setup_s: solver.multigrid_setup_s,
        model: sim.info.model.to_string(),
        element_kind: sim.info.element_kind.name().to_string(),
        integrator: sim.info.integrator.to_string(),
        linear_solver: sim.info.linear_solver.to_string(),
        nodes: sim.mesh.nodes().len(),
        elements: sim.mesh.num_elements(),
        dofs: sim.dofs(),
        steps: done,
        dt: sim.dt(),
        sim_time_s: sim.time,
        wall_s,
        // A rate to 0.1 step/s: its noise on a shared machine is far larger,
        // and 1987.6717442801466 says nothing 1987.7 does not.
        steps_per_s: if wall_s > 0.0 {
            (10.0 * done as Real / wall_s).round() / 10.0
        } else {
            0.0
        },
        step_us: percentiles(&times),
        cg_iterations: CgIterations {
            mean: if done > 0 {
                cg_sum as Real / done as Real
            } else {
                0.0
            },
            max: cg_max,
        },
        max_displacement_m: sim.max_displacement(),
        max_speed_m_s: sim.max_speed(),
        probes,
        kinetic_energy: sim.kinetic_energy(),
        elastic_energy: sim.elastic_energy(),
        finite: false,
        failed_at_step,
        failure,
        reached_static,
        warnings: sim.info.warnings.clone(),
        contact: contact.map(|mut c| {
            if c.steps_in_contact > 0 {
                c.mean_force_n = force_sum / c.steps_in_contact as Real;
            }
            c
        }),
        instruments,
        error_estimate: match estimate {
            Some(e) => e.report_so_far(),
            None if matches!(sim.integrator, Integrator::Modal(_)) => EstimateReport::unchecked(),
            None => EstimateReport::none(),
        },
    };
    report.finite = report.failed_at_step.is_none() && report.numbers_finite();
    report
}

impl BatchReport {
    /// Every number the report states is finite (serde_json would write a
    /// non-finite one as `null`, which reads as "absent", not "infinite").
    pub fn numbers_finite(&self) -> bool {
        let mut values = vec![
            self.dt,
            self.sim_time_s,
            self.wall_s,
            self.steps_per_s,
            self.step_us.p50,
            self.step_us.p99,
            self.step_us.max,
            self.cg_iterations.mean,
            self.max_displacement_m,
            self.max_speed_m_s,
            self.kinetic_energy,
            self.elastic_energy,
        ];
        values.extend(self.probes.values().flatten());
        if let Some(c) = &self.contact {
            values.extend([c.max_force_n, c.mean_force_n, c.max_depth_m]);
        }
        for i in self.instruments.iter().flatten() {
            values.extend(i.numbers());
        }
        values.iter().all(|v| v.is_finite()) && self.error_estimate.numbers_finite()
    }
}
