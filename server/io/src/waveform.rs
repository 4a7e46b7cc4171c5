//! A load's waveform as a CSV of `t, factor` rows ([`Waveform::Samples`]),
//! read by the csv crate.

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

/// The separator of the file's first data line: a comma, else a
/// semicolon (a comma-decimal locale's spreadsheet), a tab, or spaces.
fn delimiter(text: &str) -> u8 {
    let line = text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap_or("");
    [b',', b';', b'\t']
        .into_iter()
        .find(|&d| line.as_bytes().contains(&d))
        .unwrap_or(b' ')
}

/// Parses CSV text (read by the csv crate); `path` names it in errors.
pub fn parse(path: &Path, text: &str) -> Result<Waveform, WaveformError> {
    let err = |line: usize, message: String| WaveformError {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut samples: Vec<(Real, Real)> = Vec::new();
    let mut rows = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .delimiter(delimiter(text))
        .from_reader(text.as_bytes());
    for row in rows.records() {
        let row = row.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line() as usize);
            err(line, format!("not CSV: {e}"))
        })?;
        let k = row.position().map_or(1, |p| p.line() as usize) - 1;
        let fields: Vec<&str> = row.iter().filter(|f| !f.is_empty()).collect();
        if fields.is_empty() {
            continue;
        }
        let line = fields.join(", ");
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

    #[test]
    fn reads_each_separator_and_a_quoted_header() {
        for text in [
            "\"t\",\"factor\"\r\n0,0\r\n1,2\r\n",
            "# ramp\nt;factor\n0;0\n1;2\n",
            "t\tfactor\n0\t0\n1\t2\n",
            "t   factor\n0   0\n  1 2\n",
        ] {
            let w = parse(Path::new("w.csv"), text).unwrap_or_else(|e| panic!("{text:?}: {e}"));
            assert!((w.at(0.5) - 1.0).abs() < 1e-15, "{text:?}");
        }
        let e = parse(Path::new("w.csv"), "t;factor\n0;0\n1;x\n").unwrap_err();
        assert_eq!(e.line, 3, "{e}");
    }
}
