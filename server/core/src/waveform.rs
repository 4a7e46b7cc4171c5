//! A load's value in time, as a factor on the value the scene gives.
//!
//! - [`Waveform::Samples`]: `t, factor` samples (seconds, and the
//!   dimensionless factor), linearly interpolated, held at the ends (read
//!   from a CSV by `vesselsim_io::waveform`);
//! - [`Waveform::Pulse`]: the cardiac pressure cycle between a diastolic
//!   and a systolic pressure at a heart rate. Its shape is a half-sine
//!   systole over the first 35 % of each beat on a diastolic plateau: the
//!   timing of a pulse near 70 beats/min, not a measured waveform (give a
//!   measured one as samples). It starts at the diastolic pressure.

use crate::Real;

/// The fraction of a beat that systole lasts.
pub const SYSTOLE_FRACTION: Real = 0.35;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pulse {
    /// Pa.
    pub diastolic: Real,
    /// Pa.
    pub systolic: Real,
    /// Beats per minute.
    pub heart_rate: Real,
}

impl Pulse {
    /// The pressure at `t` (Pa).
    pub fn pressure(&self, t: Real) -> Real {
        let beat = 60.0 / self.heart_rate;
        let phase = (t / beat).rem_euclid(1.0);
        let rise = if phase < SYSTOLE_FRACTION {
            (std::f64::consts::PI * phase / SYSTOLE_FRACTION).sin()
        } else {
            0.0
        };
        self.diastolic + (self.systolic - self.diastolic) * rise
    }
}

#[derive(Debug, Clone)]
pub enum Waveform {
    /// `(t, factor)`, times increasing.
    Samples(Vec<(Real, Real)>),
    /// The pressure over `reference` (the load's nominal value, the
    /// systolic pressure).
    Pulse { pulse: Pulse, reference: Real },
}

impl Waveform {
    /// The factor at `t`.
    pub fn at(&self, t: Real) -> Real {
        match self {
            Waveform::Pulse { pulse, reference } => pulse.pressure(t) / reference,
            Waveform::Samples(s) => {
                let last = s.len() - 1;
                if t <= s[0].0 {
                    return s[0].1;
                }
                if t >= s[last].0 {
                    return s[last].1;
                }
                // The first sample after t (binary search: no state to keep).
                let j = s.partition_point(|&(ts, _)| ts <= t);
                let ((t0, f0), (t1, f1)) = (s[j - 1], s[j]);
                f0 + (f1 - f0) * (t - t0) / (t1 - t0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pulse_peaks_at_systole_and_rests_at_diastole() {
        let p = Pulse {
            diastolic: 10.0e3,
            systolic: 16.0e3,
            heart_rate: 60.0,
        };
        assert_eq!(p.pressure(0.0), 10.0e3);
        assert!((p.pressure(0.5 * SYSTOLE_FRACTION) - 16.0e3).abs() < 1e-9);
        assert_eq!(p.pressure(0.6), 10.0e3);
        assert!((p.pressure(1.0 + 0.5 * SYSTOLE_FRACTION) - 16.0e3).abs() < 1e-9);
    }
}
