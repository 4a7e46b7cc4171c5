//! The batch runner's error checks: the fine model run every `interval`
//! of simulated time (so a run's checks are the same on every machine),
//! and what `vesseld run --json` reports of them under `error_estimate`.

use super::{ErrorEstimate, EstimateInput, FineShadow, FINE_STATIC, NO_ESTIMATE};

/// A reduced model's run without checks.
const NOT_CHECKED: &str = "this reduced model was not checked against its fine model in this run";
use crate::sim::Simulation;
use crate::Real;
use serde::Serialize;
use std::time::Instant;

/// `error_estimate` in a run's report.
#[derive(Debug, Clone, Serialize)]
pub struct EstimateReport {
    /// `fine-static` (checked against the fine model) or `none`.
    pub method: &'static str,
    /// What the figures measure, or why there are none.
    pub note: &'static str,
    pub fine_nodes: Option<usize>,
    /// Simulated seconds between checks.
    pub interval_s: Option<Real>,
    pub checks: u64,
    /// Checks whose fine step was refused, and the last one's reason.
    pub failures: u64,
    pub last_failure: Option<String>,
    /// The last check, and the worst of all of them.
    pub last: Option<ErrorEstimate>,
    pub worst_displacement_m: Option<Real>,
    pub worst_force_n: Option<Real>,
    pub worst_force_relative: Option<Real>,
    /// Wall seconds the checks took (not in the run's step times).
    pub check_s: Real,
}

impl EstimateReport {
    /// The report of a model that approximates nothing finer.
    pub fn none() -> Self {
        EstimateReport {
            method: "none",
            note: NO_ESTIMATE,
            fine_nodes: None,
            interval_s: None,
            checks: 0,
            failures: 0,
            last_failure: None,
            last: None,
            worst_displacement_m: None,
            worst_force_n: None,
            worst_force_relative: None,
            check_s: 0.0,
        }
    }

    /// The report of a reduced model this run did not check.
    pub fn unchecked() -> Self {
        EstimateReport {
            note: NOT_CHECKED,
            ..Self::none()
        }
    }

    /// Every number it states is finite.
    pub fn numbers_finite(&self) -> bool {
        self.last
            .iter()
            .flat_map(|e| e.numbers())
            .chain(self.worst_displacement_m)
            .chain(self.worst_force_n)
            .chain(self.worst_force_relative)
            .chain([self.check_s])
            .all(Real::is_finite)
    }

    fn record(&mut self, e: ErrorEstimate) {
        let max = |a: Option<Real>, b: Real| Some(a.map_or(b, |a| a.max(b)));
        self.worst_displacement_m = max(self.worst_displacement_m, e.displacement);
        if let (Some(f), Some(r)) = (e.force, e.force_relative) {
            self.worst_force_n = max(self.worst_force_n, f.abs());
            self.worst_force_relative = max(self.worst_force_relative, r);
        }
        self.last = Some(e);
    }
}

/// A reduced scene's checks over a batch run.
pub struct BatchEstimate {
    shadow: FineShadow,
    input: EstimateInput,
    interval: Real,
    next: Real,
    report: EstimateReport,
}

impl BatchEstimate {
    /// Checks of `sim` by `shadow` every `interval` simulated seconds.
    pub fn new(shadow: FineShadow, sim: &Simulation, interval: Real) -> Self {
        let mut report = EstimateReport::none();
        report.method = "fine-static";
        report.note = FINE_STATIC;
        report.fine_nodes = Some(shadow.fine_nodes());
        report.interval_s = Some(interval);
        BatchEstimate {
            input: EstimateInput::for_sim(sim),
            shadow,
            interval,
            next: sim.time + interval,
            report,
        }
    }

    /// After an accepted step: a check when its time has come. Returns
    /// the wall seconds it took.
    pub fn after_step(&mut self, sim: &Simulation) -> Real {
        // A step's end lands on the interval to round-off.
        if sim.time < self.next - 1e-9 * self.interval {
            return 0.0;
        }
        while self.next <= sim.time + 1e-9 * self.interval {
            self.next += self.interval;
        }
        let t0 = Instant::now();
        self.input.fill(sim, sim.steps);
        self.report.checks += 1;
        match self.shadow.estimate(&self.input) {
            Ok(e) => self.report.record(e),
            Err(why) => {
                self.report.failures += 1;
                self.report.last_failure = Some(why);
            }
        }
        let took = t0.elapsed().as_secs_f64();
        self.report.check_s += took;
        took
    }

    /// What the checks found so far.
    pub fn report_so_far(&self) -> EstimateReport {
        self.report.clone()
    }
}
