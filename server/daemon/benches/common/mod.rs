//! What the daemon's benches measure with: wall-clock stamps comparable
//! with the server's `step_end_unix_ns`, and percentiles of samples.

use std::time::{SystemTime, UNIX_EPOCH};

/// Now, in ns since the Unix epoch (the clock the server stamps frames with).
pub fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// The `q` quantile (0..=1) of `v`, nearest rank; sorts `v`.
pub fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}
