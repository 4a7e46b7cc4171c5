//! Step statistics kept on the simulation thread without allocating: the
//! last second's step times in an HdrHistogram
//! ([`vesselsim::batch::step_times`], the field's crate for latency
//! percentiles, the one the clients' haptic report uses), summarised once a
//! second.

use vesselsim::batch::Histogram;
use vesselsim_proto::messages::StepStats;

pub struct StepTimes {
    /// Since the last summary, in ns (fixed bounds: recording never
    /// allocates).
    hist: Histogram<u64>,
    cg_sum: u64,
    cg_count: u64,
}

impl StepTimes {
    pub fn new() -> Self {
        StepTimes {
            hist: vesselsim::batch::step_times(),
            cg_sum: 0,
            cg_count: 0,
        }
    }

    pub fn record(&mut self, step_us: f64, cg_iterations: usize) {
        let ns = (step_us * 1e3).round().max(1.0) as u64;
        self.hist.saturating_record(ns);
        self.cg_sum += cg_iterations as u64;
        self.cg_count += 1;
    }

    /// Percentiles of what was recorded since the last summary (a second
    /// of ticks: the loop summarises once a second), which starts anew.
    pub fn summary(
        &mut self,
        tick: u64,
        overruns: u64,
        clients: u32,
        commands_applied: u64,
    ) -> StepStats {
        let p = vesselsim::batch::percentiles(&self.hist);
        let stats = StepStats {
            tick,
            step_us_p50: p.p50,
            step_us_p99: p.p99,
            step_us_max: p.max,
            overruns,
            wake_late_us_p50: 0.0,
            wake_late_us_p99: 0.0,
            step_cpu_us_p50: 0.0,
            step_cpu_us_p99: 0.0,
            cg_iterations_mean: if self.cg_count > 0 {
                self.cg_sum as f64 / self.cg_count as f64
            } else {
                0.0
            },
            clients,
            commands_applied,
            // The loop sets its latest check's.
            error_estimate: Default::default(),
        };
        self.hist.reset();
        self.cg_sum = 0;
        self.cg_count = 0;
        stats
    }
}

impl Default for StepTimes {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within HdrHistogram's three significant digits of `want`.
    fn near(got: f64, want: f64) -> bool {
        (got - want).abs() <= 1e-3 * want
    }

    #[test]
    fn percentiles_since_the_last_summary() {
        let mut t = StepTimes::new();
        for i in 1..=200 {
            t.record(i as f64, 2);
        }
        let s = t.summary(200, 3, 1, 0);
        assert!(near(s.step_us_max, 200.0), "{s:?}");
        assert!(near(s.step_us_p50, 100.0), "{s:?}");
        assert!(near(s.step_us_p99, 198.0), "{s:?}");
        assert_eq!(s.cg_iterations_mean, 2.0);
        assert_eq!(s.overruns, 3);
        // The next second starts anew: the first's steps are not in it.
        for _ in 0..10 {
            t.record(1000.0, 4);
        }
        let s = t.summary(210, 0, 1, 0);
        assert!(
            near(s.step_us_p50, 1000.0) && near(s.step_us_max, 1000.0),
            "{s:?}"
        );
        assert_eq!(s.cg_iterations_mean, 4.0);
        let empty = t.summary(211, 0, 1, 0);
        assert_eq!((empty.step_us_p50, empty.step_us_max), (0.0, 0.0));
    }
}
