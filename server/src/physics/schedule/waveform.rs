//! A load's value in time, as a factor on the value the scene gives.
//!
//! - [`Waveform::Samples`]: a CSV of `t, factor` rows (seconds, and the
//!   dimensionless factor), linearly interpolated, held at the ends;
//! - [`Waveform::Pulse`]: the cardiac pressure cycle between a diastolic
//!   and a systolic pressure at a heart rate. Its shape is a half-sine
//!   systole over the first 35 % of each beat on a diastolic plateau: the
//!   timing of a pulse near 70 beats/min, not a measured waveform (give a
//!   measured one as samples). It starts at the diastolic pressure.

use crate::Real;
use std::path::{Path, PathBuf};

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

    /// Reads a `t, factor` CSV: `#` comments and blank lines skipped, an
    /// optional header line of words, then rows of two numbers with times
    /// strictly increasing.
    pub fn read(path: &Path) -> Result<Self, WaveformError> {
        let text = std::fs::read_to_string(path).map_err(|e| WaveformError {
            path: path.to_path_buf(),
            line: 0,
            message: format!("cannot read: {e}"),
        })?;
        Self::parse(path, &text)
    }

    pub fn parse(path: &Path, text: &str) -> Result<Self, WaveformError> {
        let err = |line: usize, message: String| WaveformError {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut samples: Vec<(Real, Real)> = Vec::new();
        for (k, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let fields: Vec<&str> = line
                .split([',', ';', '\t', ' '])
                .filter(|f| !f.is_empty())
                .collect();
            let numbers: Option<Vec<Real>> = fields.iter().map(|f| f.parse().ok()).collect();
            let Some(numbers) = numbers else {
                if samples.is_empty() && fields.iter().all(|f| f.parse::<Real>().is_err()) {
                    continue; // the header
                }
                return Err(err(
                    k + 1,
                    format!("'{line}': expected two numbers, time (s) and factor"),
                ));
            };
            if numbers.len() != 2 {
                return Err(err(
                    k + 1,
                    format!("{} fields; expected 2: time (s), factor", numbers.len()),
                ));
            }
            let (t, f) = (numbers[0], numbers[1]);
            if !(t.is_finite() && f.is_finite()) {
                return Err(err(
                    k + 1,
                    format!("t = {t}, factor = {f}: expected finite numbers"),
                ));
            }
            if let Some(&(prev, _)) = samples.last() {
                if !(t > prev) {
                    return Err(err(
                        k + 1,
                        format!("t = {t} after t = {prev}: expected increasing times"),
                    ));
                }
            }
            samples.push((t, f));
        }
        if samples.is_empty() {
            return Err(err(
                0,
                "no samples; expected rows of time (s), factor".into(),
            ));
        }
        Ok(Waveform::Samples(samples))
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}:{line}: {message}", path.display())]
pub struct WaveformError {
    pub path: PathBuf,
    pub line: usize,
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_interpolate_and_hold() {
        let w = Waveform::parse(Path::new("w.csv"), "# ramp\nt,factor\n0,0\n1,2\n3,2\n").unwrap();
        assert_eq!(w.at(-1.0), 0.0);
        assert!((w.at(0.25) - 0.5).abs() < 1e-15);
        assert_eq!(w.at(2.0), 2.0);
        assert_eq!(w.at(9.0), 2.0);
        let e = Waveform::parse(Path::new("w.csv"), "0,1\n0,2\n").unwrap_err();
        assert_eq!(e.line, 2);
    }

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
