//! A token bucket: the one rate limit of the command path, the refusal
//! log and the log gate (a one-second burst, refilled continuously). Kept
//! hand-written rather than taken from `governor`: thirty lines, and its
//! `full` (a bucket a quiet caller has refilled) is what lets the per-caller
//! maps forget their quiet callers.

use std::time::Instant;

/// A one-second burst of `rate` commands, refilled continuously.
pub struct TokenBucket {
    pub rate: f64,
    level: f64,
    at: Instant,
}

impl TokenBucket {
    pub fn new(rate: f64) -> Self {
        TokenBucket {
            rate,
            level: rate,
            at: Instant::now(),
        }
    }

    /// Whether a second has refilled it (the caller has been quiet).
    pub fn full(&mut self) -> bool {
        self.take_none();
        self.level >= self.rate
    }

    fn take_none(&mut self) {
        let now = Instant::now();
        self.level = (self.level + (now - self.at).as_secs_f64() * self.rate).min(self.rate);
        self.at = now;
    }

    /// Takes one command's token; false when over the rate.
    pub fn take(&mut self) -> bool {
        self.take_none();
        if self.level < 1.0 {
            return false;
        }
        self.level -= 1.0;
        true
    }
}
