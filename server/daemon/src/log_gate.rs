//! Warnings a peer can cause (a refused token, a foreign page, a refused
//! command) are written at most [`PER_SOURCE_PER_S`] a second per source
//! address and [`TOTAL_PER_S`] a second in all, each a one-second burst:
//! 500 bad-token connections in 0.3 s used to write 500 WARN lines, and a
//! per-caller cap does not hold when every connection is a new caller.
//! What is held back is counted, and the next line written says how many
//! (`held_back`), so the log still tells that a flood happened.

use crate::rate::TokenBucket;
use std::collections::HashMap;
use std::net::IpAddr;
use std::sync::{LazyLock, Mutex};

/// Lines a second one source address may cause.
pub const PER_SOURCE_PER_S: f64 = 5.0;
/// Lines a second every source together may cause.
pub const TOTAL_PER_S: f64 = 20.0;

/// The server's one gate: every transport's peer-caused warnings share it.
pub static WARNINGS: LazyLock<WarnGate> = LazyLock::new(WarnGate::new);

pub struct WarnGate {
    state: Mutex<GateState>,
}

struct GateState {
    total: TokenBucket,
    sources: HashMap<IpAddr, TokenBucket>,
    held_back: u64,
}

impl WarnGate {
    pub fn new() -> WarnGate {
        WarnGate {
            state: Mutex::new(GateState {
                total: TokenBucket::new(TOTAL_PER_S),
                sources: HashMap::new(),
                held_back: 0,
            }),
        }
    }

    /// Whether a warning caused by `source` (when known) may be written
    /// now: `Some(n)`, with the `n` held back since the last line written,
    /// or `None`, when it is counted instead.
    pub fn admit(&self, source: Option<IpAddr>) -> Option<u64> {
        let mut state = self.state.lock().unwrap_or_else(|p| p.into_inner());
        let GateState {
            total,
            sources,
            held_back,
        } = &mut *state;
        if sources.len() > 4096 {
            // Sources quiet for a second have nothing to remember.
            sources.retain(|_, b| !b.full());
        }
        let per_source = match source {
            Some(ip) => sources
                .entry(ip)
                .or_insert_with(|| TokenBucket::new(PER_SOURCE_PER_S))
                .take(),
            None => true,
        };
        if per_source && total.take() {
            Some(std::mem::take(held_back))
        } else {
            *held_back += 1;
            None
        }
    }
}

impl Default for WarnGate {
    fn default() -> Self {
        WarnGate::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_source_gets_its_burst_and_the_rest_is_counted() {
        let gate = WarnGate::new();
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        let written = (0..100).filter(|_| gate.admit(Some(a)).is_some()).count();
        // A one-second burst of 5 (plus what refills while the loop runs).
        assert!((5..=6).contains(&written), "{written}");
        // Another source still gets its lines, and the first of them says
        // how many were held back.
        let b: IpAddr = "10.0.0.2".parse().unwrap();
        let n = gate
            .admit(Some(b))
            .expect("a second source is not silenced");
        assert!(n >= 94, "{n} held back");
    }

    #[test]
    fn many_sources_together_are_capped_in_total() {
        let gate = WarnGate::new();
        let written = (0..1000u32)
            .filter(|i| gate.admit(Some(IpAddr::from(i.to_be_bytes()))).is_some())
            .count();
        assert!((20..=21).contains(&written), "{written}");
    }
}
