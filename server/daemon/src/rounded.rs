//! Numbers as a person reads them in the log and on the console: three
//! significant digits, whole numbers from 100 up, no float noise
//! (`p99_us=474.86899999999997` was the step statistics' before). The
//! exact values travel on the wire and in `--json`; the log is for people.

use std::fmt;

/// `v` shown to three significant digits (see the module's doc).
#[derive(Debug, Clone, Copy)]
pub struct Rounded(pub f64);

pub fn rounded(v: f64) -> Rounded {
    Rounded(v)
}

impl fmt::Display for Rounded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let v = self.0;
        if !v.is_finite() || v == 0.0 {
            return write!(f, "{v}");
        }
        let magnitude = v.abs().log10().floor() as i32;
        if magnitude >= 2 {
            return write!(f, "{v:.0}");
        }
        if magnitude < -3 {
            return write!(f, "{v:.2e}");
        }
        let decimals = (2 - magnitude) as usize;
        let text = format!("{v:.decimals$}");
        let text = text.trim_end_matches('0').trim_end_matches('.');
        f.write_str(text)
    }
}

#[cfg(test)]
mod tests {
    use super::rounded;

    #[test]
    fn three_significant_digits_and_no_noise() {
        for (v, shown) in [
            (474.86899999999997, "475"),
            (284.784, "285"),
            (4710.623, "4711"),
            (1000.0, "1000"),
            (47.25, "47.2"),
            (1.0, "1"),
            (3.25, "3.25"),
            (0.123456, "0.123"),
            (0.001234, "0.00123"),
            (0.00001234, "1.23e-5"),
            (-2.5, "-2.5"),
            (0.0, "0"),
        ] {
            assert_eq!(rounded(v).to_string(), shown, "{v}");
        }
        assert_eq!(rounded(f64::NAN).to_string(), "NaN");
    }
}
