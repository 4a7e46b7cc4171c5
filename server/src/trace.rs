//! `ToolTrace`: a recorded tool trajectory, read from CSV with the header
//! `t,x,y,z,qw,qx,qy,qz` (time in s, position in m, orientation as a
//! quaternion), and sampled at any time by linear interpolation of the
//! position and normalised linear interpolation of the orientation (on the
//! shorter arc). Blank lines and `#` comments are skipped; anything else
//! that is not eight finite numbers with increasing time is refused with
//! the file, line, column and value.

use crate::{Real, Vec3};
use nalgebra::{Quaternion, UnitQuaternion};
use std::path::{Path, PathBuf};

/// The expected header's columns.
pub const TRACE_COLUMNS: [&str; 8] = ["t", "x", "y", "z", "qw", "qx", "qy", "qz"];

#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    #[error("{path}: cannot read trace: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Invalid {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceSample {
    pub t: Real,
    pub position: Vec3,
    pub orientation: UnitQuaternion<Real>,
}

#[derive(Debug, Clone)]
pub struct ToolTrace {
    pub samples: Vec<TraceSample>,
}

impl ToolTrace {
    pub fn read(path: &Path) -> Result<Self, TraceError> {
        let text = std::fs::read_to_string(path).map_err(|source| TraceError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(path, &text)
    }

    /// Parses CSV text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Self, TraceError> {
        let err = |line: usize, message: String| TraceError::Invalid {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hl, header) = lines
            .next()
            .ok_or_else(|| err(1, "empty; expected the header `t,x,y,z,qw,qx,qy,qz`".into()))?;
        let cols: Vec<&str> = header.split(',').map(str::trim).collect();
        if cols != TRACE_COLUMNS {
            return Err(err(
                hl,
                format!("header `{header}`; expected `t,x,y,z,qw,qx,qy,qz`"),
            ));
        }
        let mut samples: Vec<TraceSample> = Vec::new();
        for (ln, line) in lines {
            let fields: Vec<&str> = line.split(',').map(str::trim).collect();
            if fields.len() != 8 {
                return Err(err(
                    ln,
                    format!("{} fields; expected 8 (t,x,y,z,qw,qx,qy,qz)", fields.len()),
                ));
            }
            let mut v = [0.0; 8];
            for (k, f) in fields.iter().enumerate() {
                v[k] = f
                    .parse::<Real>()
                    .ok()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| {
                        err(
                            ln,
                            format!(
                                "column `{}`: `{f}`; expected a finite number",
                                TRACE_COLUMNS[k]
                            ),
                        )
                    })?;
            }
            if let Some(last) = samples.last() {
                if !(v[0] > last.t) {
                    return Err(err(
                        ln,
                        format!(
                            "column `t`: {} after {}; expected increasing time",
                            v[0], last.t
                        ),
                    ));
                }
            }
            let q = Quaternion::new(v[4], v[5], v[6], v[7]);
            if !(q.norm() > 1e-9) {
                return Err(err(
                    ln,
                    "columns `qw..qz`: a zero quaternion; expected an orientation".into(),
                ));
            }
            samples.push(TraceSample {
                t: v[0],
                position: Vec3::new(v[1], v[2], v[3]),
                orientation: UnitQuaternion::from_quaternion(q),
            });
        }
        if samples.is_empty() {
            return Err(err(hl, "no samples after the header".into()));
        }
        Ok(ToolTrace { samples })
    }

    /// First and last sample times (s).
    pub fn span(&self) -> (Real, Real) {
        (self.samples[0].t, self.samples[self.samples.len() - 1].t)
    }

    /// The pose at time `t` (held at the ends). `hint` is the index found
    /// last time (replay walks forward, so the search is amortised O(1)).
    pub fn pose_at(&self, t: Real, hint: &mut usize) -> (Vec3, UnitQuaternion<Real>) {
        let s = &self.samples;
        if t <= s[0].t {
            *hint = 0;
            return (s[0].position, s[0].orientation);
        }
        let last = s.len() - 1;
        if t >= s[last].t {
            *hint = last;
            return (s[last].position, s[last].orientation);
        }
        let mut i = (*hint).min(last - 1);
        if s[i].t > t {
            i = 0;
        }
        while s[i + 1].t < t {
            i += 1;
        }
        *hint = i;
        let (a, b) = (&s[i], &s[i + 1]);
        let w = (t - a.t) / (b.t - a.t);
        let pos = a.position + (b.position - a.position) * w;
        let (qa, mut qb) = (a.orientation.into_inner(), b.orientation.into_inner());
        if qa.dot(&qb) < 0.0 {
            qb = -qb;
        }
        let q = UnitQuaternion::from_quaternion(qa * (1.0 - w) + qb * w);
        (pos, q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_interpolates_and_refuses_with_line_and_column() {
        let p = Path::new("t.csv");
        let tr = ToolTrace::parse(
            p,
            "# a comment\nt,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n\n0.01,0.001,0,0,0,0,0,1\n",
        )
        .unwrap();
        let mut h = 0;
        let (x, q) = tr.pose_at(0.005, &mut h);
        assert!((x - Vec3::new(0.0005, 0.0, 0.0)).norm() < 1e-15);
        // Halfway between identity and a half turn about z: a quarter turn.
        let angle = q.angle();
        assert!(
            (angle - std::f64::consts::FRAC_PI_2).abs() < 1e-12,
            "{angle}"
        );
        assert_eq!(tr.pose_at(1.0, &mut h).0, Vec3::new(0.001, 0.0, 0.0));
        for (text, needle) in [
            ("t,x,y\n", "header"),
            ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0\n", "7 fields"),
            (
                "t,x,y,z,qw,qx,qy,qz\n0,0,abc,0,1,0,0,0\n",
                "column `y`: `abc`",
            ),
            (
                "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0,0,0,0,1,0,0,0\n",
                "increasing",
            ),
            ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,0,0,0,0\n", "zero quaternion"),
            ("t,x,y,z,qw,qx,qy,qz\n0,0,NaN,0,1,0,0,0\n", "finite"),
        ] {
            let e = ToolTrace::parse(p, text).unwrap_err().to_string();
            assert!(e.contains(needle) && e.starts_with("t.csv:"), "{e}");
        }
    }
}
