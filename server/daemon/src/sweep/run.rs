//! Running the grid: each point stepped single-threaded and timed, its
//! error against the mesh-converged reference.

use super::problem::*;
use super::scene::*;
use anyhow::{Context, Result};
use std::time::Instant;
use vesselsim::collision::BarycentricMapping;
use vesselsim::estimate::{EstimateInput, FineShadow};
use vesselsim::mesh::Mesh;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

/// The nodes whose mean displacement the pressure history follows (the
/// felt problem follows the tool's force; its probe only has to exist).
pub(super) fn probe_nodes(p: Problem, sim: &Simulation) -> Vec<usize> {
    let rest = sim.mesh.nodes();
    let pick = |f: &dyn Fn(&Vec3) -> bool| -> Vec<usize> {
        (0..rest.len()).filter(|&i| f(&rest[i])).collect()
    };
    match p {
        Problem::Pressure => {
            let n = pick(&|q| {
                ((q.x * q.x + q.y * q.y).sqrt() - 0.003).abs() < 1e-9 && (q.z - 0.03).abs() < 1e-9
            });
            if n.is_empty() {
                // Odd cell counts along: the ring nearest mid-length.
                let zc = rest
                    .iter()
                    .map(|q| q.z)
                    .min_by(|a, b| (a - 0.03).abs().total_cmp(&(b - 0.03).abs()))
                    .unwrap_or(0.03);
                pick(&|q| {
                    ((q.x * q.x + q.y * q.y).sqrt() - 0.003).abs() < 1e-9 && (q.z - zc).abs() < 1e-9
                })
            } else {
                n
            }
        }
        Problem::Felt | Problem::Indent | Problem::Drag => {
            pick(&|q| (q - Vec3::new(0.003, 0.0, 0.015)).norm() < 0.0012)
        }
    }
}

pub(super) struct Run {
    pub(super) steps_per_s: Real,
    /// (t, mean probe displacement, or the felt force) every millisecond
    /// of simulated time.
    pub(super) history: Vec<(Real, Vec3)>,
    /// Pressure: mean radial displacement of the probe at the end.
    pub(super) radial: Real,
    pub(super) nodes: usize,
    pub(super) finite: bool,
    /// A reduced model's error estimate at the run's end (its check
    /// against its fine model): the felt force's relative error for the
    /// felt problem (the shape's if nothing touches), the shape's
    /// elsewhere. None for a full model.
    pub(super) error_estimate: Option<Real>,
}

pub(super) fn run(spec: PointSpec) -> Result<Run> {
    let PointSpec {
        problem: p,
        model,
        mesh,
        solver,
        dt,
        ..
    } = spec;
    let text = scene_text(spec);
    let mut sim = scene::build(
        &format!("sweep {} {model}", p.name()),
        &text,
        &vesselsim_io::SceneDir::new("."),
    )
    .with_context(|| format!("sweep scene {} {model} {mesh:?}", p.name()))?;
    let probe = probe_nodes(p, &sim);
    anyhow::ensure!(
        !probe.is_empty(),
        "sweep {}: no probe nodes on mesh {mesh:?}",
        p.name()
    );
    sim.prepare();
    let steps = (p.duration() / dt).round() as u64;
    let every = ((1e-3 / dt).round() as u64).max(1);
    let points = probe_points(p);
    let map = match &sim.mesh {
        Mesh::Tet(t) if !points.is_empty() => Some(BarycentricMapping::onto_tets(&points, t)),
        _ => None,
    };
    if let Some(m) = &map {
        // A point is inside every mesh of the family (mid-wall); one read
        // from outside would be extrapolated, not measured.
        anyhow::ensure!(
            m.max_outside < 1e-9,
            "sweep {}: a probe point lies {:e} m outside mesh {mesh:?}",
            p.name(),
            m.max_outside
        );
    }
    let mean = |sim: &Simulation| -> Vec3 {
        match &map {
            Some(m) => {
                (0..m.len())
                    .map(|i| m.point(i, &sim.state.x) - m.point(i, sim.mesh.nodes()))
                    .sum::<Vec3>()
                    / m.len() as Real
            }
            None => {
                probe
                    .iter()
                    .map(|&i| sim.state.x[i] - sim.mesh.nodes()[i])
                    .sum::<Vec3>()
                    / probe.len() as Real
            }
        }
    };
    let mut history = vec![(0.0, Vec3::zeros())];
    // Each step timed on its own: the rate reported is one over the median
    // step, which a burst of noise on this shared machine does not move.
    let mut times = vesselsim::batch::step_times();
    let mut finite = true;
    let felt = p == Problem::Felt;
    let follow = |sim: &Simulation| {
        if felt {
            sim.tool_sample().force
        } else {
            mean(sim)
        }
    };
    for k in 1..=steps {
        if felt {
            sim.set_tool_pose(felt_tool_at(sim.time + dt), [1.0, 0.0, 0.0, 0.0]);
        }
        let t0 = Instant::now();
        let stepped = sim.step();
        times.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
        if let Err(d) = stepped {
            // The guard refused a step: the point diverged (its error is
            // infinite), and the reason goes to the log.
            eprintln!(
                "… {model} {mesh:?} {} dt {dt:e} on {}: step {k} refused: {d}",
                solver.name(),
                p.name()
            );
            finite = false;
            break;
        }
        if k % every == 0 {
            history.push((sim.time, follow(&sim)));
        }
    }
    let median = vesselsim::batch::percentiles(&times).p50 * 1e-6;
    let error_estimate = match finite {
        true => end_estimate(&text, &sim, felt)?,
        false => None,
    };
    let radial = probe
        .iter()
        .map(|&i| {
            let q = sim.mesh.nodes()[i];
            let rd = Vec3::new(q.x, q.y, 0.0).normalize();
            (sim.state.x[i] - q).dot(&rd)
        })
        .sum::<Real>()
        / probe.len() as Real;
    Ok(Run {
        steps_per_s: 1.0 / median.max(1e-9),
        history,
        radial,
        nodes: sim.mesh.nodes().len(),
        finite: finite && sim.is_finite(),
        error_estimate,
    })
}

/// A reduced scene's check against its fine model at the run's end (not
/// timed: it is no part of the step), as `vesseld run` reports it.
fn end_estimate(text: &str, sim: &Simulation, felt: bool) -> Result<Option<Real>> {
    let cfg = scene::build::parse("sweep", text)?;
    let files = vesselsim_io::SceneDir::new(".");
    let Some(mut shadow) = FineShadow::build("sweep", &cfg, &files, &sim.mesh)? else {
        return Ok(None);
    };
    let mut input = EstimateInput::for_sim(sim);
    input.fill(sim, sim.steps);
    let e = shadow
        .estimate(&input)
        .map_err(|why| anyhow::anyhow!("sweep: the error estimate: {why}"))?;
    // With nothing touching at the end there is no felt force to judge:
    // the shape's error, not a 0 that would read as exact.
    Ok(Some(match (felt, e.force_relative) {
        (true, Some(f)) => f,
        _ => e.displacement_relative,
    }))
}

/// RMS over time of the history's distance from the reference, relative to
/// the reference's largest displacement.
pub(super) fn history_error(h: &[(Real, Vec3)], reference: &[(Real, Vec3)]) -> Real {
    let scale = reference
        .iter()
        .map(|(_, u)| u.norm())
        .fold(0.0, Real::max)
        .max(1e-30);
    let at = |t: Real| -> Vec3 {
        let k = reference.partition_point(|(s, _)| *s < t);
        if k == 0 {
            return reference[0].1;
        }
        if k >= reference.len() {
            return reference[reference.len() - 1].1;
        }
        let (a, b) = (&reference[k - 1], &reference[k]);
        let w = (t - a.0) / (b.0 - a.0);
        a.1 * (1.0 - w) + b.1 * w
    };
    let sum: Real = h.iter().map(|(t, u)| (u - at(*t)).norm_squared()).sum();
    (sum / h.len().max(1) as Real).sqrt() / scale
}

pub struct Point {
    pub problem: Problem,
    pub model: &'static str,
    pub mesh: [usize; 3],
    pub nodes: usize,
    pub solver: Solver,
    pub dt: Real,
    pub steps_per_s: Real,
    /// Against the reference at the point's dt (or Lamé's answer).
    pub error: Real,
    /// Against the reference at the family's fine time step (or Lamé's
    /// answer).
    pub error_fine_dt: Real,
    /// The model's own estimate of its error at the end (reduced models:
    /// [`vesselsim::estimate`]); none for a model with no estimate.
    pub error_estimate: Option<Real>,
}

/// The reference's time step for `error_fine_dt` (s).
pub const FINE_DT: Real = 2.5e-4;

/// The reference model's own error from its time step: its history at
/// `dt` against its history at [`FINE_DT`].
pub struct TimeStepError {
    pub problem: Problem,
    pub dt: Real,
    pub error: Real,
}

/// A sweep's points and what the time step alone costs the reference.
pub struct Sweep {
    pub points: Vec<Point>,
    pub time_steps: Vec<TimeStepError>,
    /// The reference's fine time step (s).
    pub fine_dt: Real,
}

/// A problem's reference histories: at the family's fine time step, and
/// at each of its dts.
pub(super) struct References {
    pub(super) fine: Vec<(Real, Vec3)>,
    pub(super) at: Vec<(Real, Vec<(Real, Vec3)>)>,
}

impl References {
    pub(super) fn run(p: Problem, mesh: [usize; 3], dts: &[Real], fine_dt: Real) -> Result<Self> {
        let model = reference_model(p);
        let one = |dt: Real| -> Result<Vec<(Real, Vec3)>> {
            let t0 = Instant::now();
            let r = run(PointSpec {
                problem: p,
                model,
                mesh,
                solver: Solver::Cg(1e-10),
                dt,
                reduced_refinement: 1,
            })?;
            // A reference the guard stopped is no reference: the sweep
            // fails with the reason already logged.
            anyhow::ensure!(
                r.finite,
                "sweep {}: the reference run ({model} {mesh:?}, dt {dt:e}) was refused",
                p.name()
            );
            eprintln!(
                "… {} reference ({model} {mesh:?}, {} nodes, dt {dt:e}): {:.0} s",
                p.name(),
                r.nodes,
                t0.elapsed().as_secs_f64()
            );
            Ok(r.history)
        };
        let fine = one(fine_dt)?;
        let mut at = Vec::new();
        for &dt in dts {
            let h = if dt == fine_dt {
                fine.clone()
            } else {
                one(dt)?
            };
            at.push((dt, h));
        }
        Ok(References { fine, at })
    }

    pub(super) fn at(&self, dt: Real) -> &[(Real, Vec3)] {
        self.at
            .iter()
            .find(|(d, _)| *d == dt)
            .map(|(_, h)| h.as_slice())
            .unwrap_or(&self.fine)
    }
}

impl Point {
    /// A short name of the configuration, for a plot's label.
    pub(super) fn label(&self) -> String {
        let [a, l, t] = self.mesh;
        format!(
            "{} {a}×{l}×{t} {} {} ms",
            self.model,
            self.solver.name(),
            self.dt * 1e3
        )
    }
}

/// Runs the family; `progress(done, total)` after each point.
pub fn sweep(family: &Family, mut progress: impl FnMut(usize, usize)) -> Result<Sweep> {
    let problems = &family.problems;
    let total = problems.len()
        * family.models.len()
        * family.meshes.len()
        * family.solvers.len()
        * family.dts.len();
    let mut done = 0;
    let mut out = Vec::new();
    let mut time_steps = Vec::new();
    // Lamé plane strain at r = a for the thick tube.
    let (a, b, pr, e, nu) = (0.003, 0.006, 1.0e3, 5.0e5, 0.3);
    let lame = pr * a * a / (b * b - a * a) * (1.0 + nu) / e * ((1.0 - 2.0 * nu) * a + b * b / a);
    for &p in problems {
        let reference = match p {
            Problem::Pressure => None,
            _ => {
                let r = References::run(p, family.reference, &family.dts, family.fine_dt)?;
                for (dt, h) in &r.at {
                    time_steps.push(TimeStepError {
                        problem: p,
                        dt: *dt,
                        error: history_error(h, &r.fine),
                    });
                }
                Some(r)
            }
        };
        for &model in &family.models {
            for &mesh in &family.meshes {
                for &solver in &family.solvers {
                    for &dt in &family.dts {
                        if let Some(n) =
                            too_fine_to_reduce(p, model, mesh, family.reduced_refinement)
                        {
                            eprintln!(
                                "… {model} {mesh:?} on {}: skipped (its fine model would have {n} nodes; the sweep reduces at most {MAX_FINE_NODES})",
                                p.name()
                            );
                            done += 1;
                            progress(done, total);
                            continue;
                        }
                        let r = run(PointSpec {
                            problem: p,
                            model,
                            mesh,
                            solver,
                            dt,
                            reduced_refinement: family.reduced_refinement,
                        })?;
                        let (error, error_fine_dt) = if !r.finite {
                            (Real::INFINITY, Real::INFINITY)
                        } else {
                            match &reference {
                                None => {
                                    let e = (r.radial - lame).abs() / lame;
                                    (e, e)
                                }
                                Some(refs) => (
                                    history_error(&r.history, refs.at(dt)),
                                    history_error(&r.history, &refs.fine),
                                ),
                            }
                        };
                        out.push(Point {
                            problem: p,
                            model,
                            mesh,
                            nodes: r.nodes,
                            solver,
                            dt,
                            steps_per_s: r.steps_per_s,
                            error,
                            error_fine_dt,
                            error_estimate: r.error_estimate,
                        });
                        done += 1;
                        progress(done, total);
                    }
                }
            }
        }
    }
    Ok(Sweep {
        points: out,
        time_steps,
        fine_dt: family.fine_dt,
    })
}
