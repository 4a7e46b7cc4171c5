//! Step statistics kept on the simulation thread without allocating: a
//! ring of the last second's step times, summarised once a second.

use vesselsim_proto::messages::StepStats;

pub struct StepTimes {
    ring: Vec<f64>,
    scratch: Vec<f64>,
    len: usize,
    next: usize,
    cg_sum: u64,
    cg_count: u64,
}

impl StepTimes {
    pub fn new(capacity: usize) -> Self {
        StepTimes {
            ring: vec![0.0; capacity.max(1)],
            scratch: vec![0.0; capacity.max(1)],
            len: 0,
            next: 0,
            cg_sum: 0,
            cg_count: 0,
        }
    }

    pub fn record(&mut self, step_us: f64, cg_iterations: usize) {
        self.ring[self.next] = step_us;
        self.next = (self.next + 1) % self.ring.len();
        self.len = (self.len + 1).min(self.ring.len());
        self.cg_sum += cg_iterations as u64;
        self.cg_count += 1;
    }

    /// Percentiles of the window (sorted in preallocated scratch).
    pub fn summary(
        &mut self,
        tick: u64,
        overruns: u64,
        clients: u32,
        commands_applied: u64,
    ) -> StepStats {
        let s = &mut self.scratch[..self.len];
        s.copy_from_slice(&self.ring[..self.len]);
        s.sort_unstable_by(|a, b| a.total_cmp(b));
        let pick = |q: f64| {
            if s.is_empty() {
                0.0
            } else {
                s[((s.len() - 1) as f64 * q).round() as usize]
            }
        };
        let stats = StepStats {
            tick,
            step_us_p50: pick(0.5),
            step_us_p99: pick(0.99),
            step_us_max: s.last().copied().unwrap_or(0.0),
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
        };
        self.cg_sum = 0;
        self.cg_count = 0;
        stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_of_the_window() {
        let mut t = StepTimes::new(100);
        for i in 0..250 {
            t.record(i as f64, 2);
        }
        // The window holds the last 100: 150..249.
        let s = t.summary(250, 3, 1, 0);
        assert_eq!(s.step_us_max, 249.0);
        assert_eq!(s.step_us_p50, 200.0);
        assert_eq!(s.cg_iterations_mean, 2.0);
        assert_eq!(s.overruns, 3);
    }
}
