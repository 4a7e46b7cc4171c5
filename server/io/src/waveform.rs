//! A load's waveform as a CSV of `t, factor` rows ([`Waveform::Samples`]).

use std::path::{Path, PathBuf};
use vesselsim_core::waveform::Waveform;
use vesselsim_core::Real;

/// Reads a `t, factor` CSV: `#` comments and blank lines skipped, an
/// optional header line of words, then rows of two numbers with times
/// strictly increasing.
pub fn read(path: &Path) -> Result<Waveform, WaveformError> {
    let text = std::fs::read_to_string(path).map_err(|e| WaveformError {
        path: path.to_path_buf(),
        line: 0,
        message: format!("cannot read: {e}"),
    })?;
    parse(path, &text)
}

/// Parses CSV text; `path` names it in errors.
pub fn parse(path: &Path, text: &str) -> Result<Waveform, WaveformError> {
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
        let w = parse(Path::new("w.csv"), "# ramp\nt,factor\n0,0\n1,2\n3,2\n").unwrap();
        assert_eq!(w.at(-1.0), 0.0);
        assert!((w.at(0.25) - 0.5).abs() < 1e-15);
        assert_eq!(w.at(2.0), 2.0);
        assert_eq!(w.at(9.0), 2.0);
        let e = parse(Path::new("w.csv"), "0,1\n0,2\n").unwrap_err();
        assert_eq!(e.line, 2);
    }
}
