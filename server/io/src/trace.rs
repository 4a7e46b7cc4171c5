//! The CSV format of a recorded tool trajectory ([`ToolTrace`]), read the
//! way real recordings need:
//!
//! - comment lines start with `#` or `%` (blank lines are skipped); a
//!   comment `# units: mm` (or `length=mm`, `time=ms`) sets the units;
//! - the first other line is the header: column names, each optionally
//!   with a unit in brackets (`t[ms]`, `x [mm]`, `x(mm)`), in any order —
//!   `t` (or `time`), `x`, `y`, `z` required; `qw, qx, qy, qz` together or
//!   not at all (identity orientation); optional `fx, fy, fz` (a force on
//!   the tool tip, N) and `grip` (gripper opening, as recorded); other
//!   columns are ignored and listed in the report;
//! - units: time `s`, `ms`, `us`; length `m`, `cm`, `mm`; force `N`;
//! - a row repeating the previous row's time (a stale sample re-sent) or
//!   going back in time (clock jitter) is dropped and counted; a row with an
//!   empty or `nan` field (a dropout) is skipped and counted; irregular
//!   sample spacing is fine (the trace is interpolated);
//! - anything else that does not parse — a word in a number column, a row
//!   with too few or too many fields, a zero quaternion, an unknown unit — is
//!   refused with the file, line, column and value.
//!
//! Times are shifted so the first sample is at 0; [`ToolTrace::pose_at`]
//! interpolates position linearly and orientation by normalised linear
//! interpolation on the shorter arc, holding the ends.

use nalgebra::{Quaternion, UnitQuaternion};
use std::path::{Path, PathBuf};
use vesselsim_core::trace::{ToolTrace, TraceReadReport, TraceSample};
use vesselsim_core::{Real, Vec3};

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

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
enum Col {
    T,
    X,
    Y,
    Z,
    Qw,
    Qx,
    Qy,
    Qz,
    Fx,
    Fy,
    Fz,
    Grip,
}

fn column(name: &str) -> Option<Col> {
    Some(match name {
        "t" | "time" => Col::T,
        "x" => Col::X,
        "y" => Col::Y,
        "z" => Col::Z,
        "qw" => Col::Qw,
        "qx" => Col::Qx,
        "qy" => Col::Qy,
        "qz" => Col::Qz,
        "fx" => Col::Fx,
        "fy" => Col::Fy,
        "fz" => Col::Fz,
        "grip" | "gripper" => Col::Grip,
        _ => return None,
    })
}

fn time_unit(u: &str) -> Option<Real> {
    Some(match u {
        "s" => 1.0,
        "ms" => 1e-3,
        "us" | "µs" => 1e-6,
        _ => return None,
    })
}

fn length_unit(u: &str) -> Option<Real> {
    Some(match u {
        "m" => 1.0,
        "cm" => 1e-2,
        "mm" => 1e-3,
        _ => return None,
    })
}

/// `name[unit]`, `name (unit)` or `name` → (lower-case name, unit).
fn split_unit(h: &str) -> (String, Option<String>) {
    let h = h.trim();
    for (open, close) in [('[', ']'), ('(', ')')] {
        if let (Some(a), Some(b)) = (h.find(open), h.rfind(close)) {
            if a < b {
                return (
                    h[..a].trim().to_lowercase(),
                    Some(h[a + 1..b].trim().to_string()),
                );
            }
        }
    }
    (h.to_lowercase(), None)
}

/// Reads a trace file.
pub fn read(path: &Path) -> Result<ToolTrace, TraceError> {
    let text = std::fs::read_to_string(path).map_err(|source| TraceError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(path, &text)
}

/// Parses CSV text; `path` names it in errors.
pub fn parse(path: &Path, text: &str) -> Result<ToolTrace, TraceError> {
    let err = |line: usize, message: String| TraceError::Invalid {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut units = Units {
        length: 1.0,
        time: 1.0,
    };
    let mut header: Option<Header> = None;
    let mut report = TraceReadReport::default();
    let mut samples: Vec<TraceSample> = Vec::new();
    for row in records(text) {
        let (ln, fields) = row.map_err(|(ln, m)| err(ln, m))?;
        let fields: Vec<&str> = fields.iter().map(String::as_str).collect();
        let line = fields.join(",");
        if let Some(c) = line.strip_prefix('#').or_else(|| line.strip_prefix('%')) {
            units.directive(c.trim()).map_err(|m| err(ln, m))?;
            continue;
        }
        let Some(h) = &header else {
            header = Some(
                Header::parse(ln, &line, &fields, &units, &mut report).map_err(|m| err(ln, m))?,
            );
            continue;
        };
        report.rows += 1;
        let Some(v) = h.values(&fields).map_err(|m| err(ln, m))? else {
            report.skipped_dropouts += 1;
            continue;
        };
        let t = v[Col::T as usize];
        match samples.last().map(|s| s.t) {
            Some(last) if t == last => report.dropped_repeats += 1,
            Some(last) if t < last => report.dropped_backwards += 1,
            _ => samples.push(h.sample(&v).map_err(|m| err(ln, m))?),
        }
    }
    let Some(h) = header else {
        return Err(err(
            1,
            "no header; expected a line of column names such as `t,x,y,z,qw,qx,qy,qz`".into(),
        ));
    };
    if samples.is_empty() {
        return Err(err(h.line, "no samples after the header".into()));
    }
    let t0 = samples[0].t;
    for s in &mut samples {
        s.t -= t0;
    }
    report.t0 = t0;
    Ok(ToolTrace { samples, report })
}

/// The file's records, read by the csv crate (quoted fields, CRLF and a
/// byte-order mark as CSV has them): each with its line and its fields
/// trimmed, trailing empty fields (a trailing comma) dropped, blank
/// records skipped. A comment line comes as a record too, its text split
/// at its commas: the caller joins it back.
fn records(text: &str) -> impl Iterator<Item = Result<(usize, Vec<String>), (usize, String)>> + '_ {
    csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes())
        .into_records()
        .filter_map(|r| {
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    let ln = e.position().map_or(0, |p| p.line() as usize);
                    return Some(Err((ln, format!("not CSV: {e}"))));
                }
            };
            let ln = r.position().map_or(0, |p| p.line() as usize);
            let mut fields: Vec<String> = r
                .iter()
                .map(|f| f.trim_start_matches('\u{feff}').trim().to_string())
                .collect();
            while fields.last().is_some_and(|f| f.is_empty()) {
                fields.pop();
            }
            (!fields.is_empty()).then_some(Ok((ln, fields)))
        })
}

/// The units columns without one of their own are in: `# units: mm`, or
/// `# units: length=mm, time=ms` (metres and seconds until told).
struct Units {
    length: Real,
    time: Real,
}

impl Units {
    /// A comment line's text: a units directive is applied, anything else
    /// is a comment.
    fn directive(&mut self, comment: &str) -> Result<(), String> {
        let Some(rest) = comment
            .strip_prefix("units:")
            .or_else(|| comment.strip_prefix("units "))
        else {
            return Ok(());
        };
        for item in rest.split([',', ' ']).filter(|s| !s.is_empty()) {
            let (key, val) = item.split_once('=').unwrap_or(("length", item));
            let val = val.trim();
            match key.trim() {
                "length" | "position" => {
                    self.length = length_unit(val)
                        .ok_or_else(|| format!("units: length `{val}`; expected m, cm or mm"))?
                }
                "time" => {
                    self.time = time_unit(val)
                        .ok_or_else(|| format!("units: time `{val}`; expected s, ms or us"))?
                }
                "force" if val == "N" => {}
                "force" => return Err(format!("units: force `{val}`; expected N")),
                other => return Err(format!("units: `{other}`; expected length, time or force")),
            }
        }
        Ok(())
    }
}

/// The header line: which column is what, and each column's scale to
/// metres and seconds.
struct Header {
    line: usize,
    cols: Vec<Option<Col>>,
    scale: Vec<Real>,
    /// The header's own text of each column (for errors).
    names: Vec<String>,
}

impl Header {
    fn parse(
        line: usize,
        text: &str,
        fields: &[&str],
        units: &Units,
        report: &mut TraceReadReport,
    ) -> Result<Header, String> {
        let mut h = Header {
            line,
            cols: Vec::new(),
            scale: Vec::new(),
            names: Vec::new(),
        };
        for f in fields {
            let (name, unit) = split_unit(f);
            let col = column(&name);
            if col.is_none() {
                report.ignored_columns.push(f.to_string());
            }
            if col.is_some() && h.cols.contains(&col) {
                return Err(format!("column `{f}` given twice"));
            }
            h.scale.push(Self::scale(f, col, unit.as_deref(), units)?);
            h.cols.push(col);
            h.names.push(name);
        }
        for need in [Col::T, Col::X, Col::Y, Col::Z] {
            if !h.cols.contains(&Some(need)) {
                return Err(format!(
                    "header `{text}`: no `{}` column; expected at least t,x,y,z (then qw,qx,qy,qz, fx,fy,fz, grip)",
                    format!("{need:?}").to_lowercase()
                ));
            }
        }
        let q = [Col::Qw, Col::Qx, Col::Qy, Col::Qz]
            .iter()
            .filter(|c| h.cols.contains(&Some(**c)))
            .count();
        if q != 0 && q != 4 {
            return Err(format!(
                "header `{text}`: {q} of qw,qx,qy,qz; expected all four or none"
            ));
        }
        Ok(h)
    }

    /// Column `f`'s scale: its own unit, or the directive's.
    fn scale(f: &str, col: Option<Col>, unit: Option<&str>, units: &Units) -> Result<Real, String> {
        Ok(match (col, unit) {
            (Some(Col::T), Some(u)) => time_unit(u)
                .ok_or_else(|| format!("column `{f}`: unit `{u}`; expected s, ms or us"))?,
            (Some(Col::T), None) => units.time,
            (Some(Col::X | Col::Y | Col::Z), Some(u)) => length_unit(u)
                .ok_or_else(|| format!("column `{f}`: unit `{u}`; expected m, cm or mm"))?,
            (Some(Col::X | Col::Y | Col::Z), None) => units.length,
            (Some(Col::Fx | Col::Fy | Col::Fz), Some(u)) if u != "N" => {
                return Err(format!("column `{f}`: unit `{u}`; expected N"))
            }
            _ => 1.0,
        })
    }

    fn has(&self, c: Col) -> bool {
        self.cols.contains(&Some(c))
    }

    /// A row's values in metres and seconds, by column; none when a field
    /// is empty or `nan` (a dropout).
    fn values(&self, fields: &[&str]) -> Result<Option<[Real; 12]>, String> {
        if fields.len() != self.cols.len() {
            return Err(format!(
                "{} fields; expected {} as in the header",
                fields.len(),
                self.cols.len()
            ));
        }
        let mut v = [Real::NAN; 12];
        let mut dropout = false;
        for (k, f) in fields.iter().enumerate() {
            let Some(col) = self.cols[k] else { continue };
            if f.is_empty() || f.eq_ignore_ascii_case("nan") {
                dropout = true;
                continue;
            }
            let x: Real = f
                .parse()
                .ok()
                .filter(|x: &Real| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "column `{}`: `{f}`; expected a finite number",
                        self.names[k]
                    )
                })?;
            v[col as usize] = x * self.scale[k];
        }
        Ok((!dropout).then_some(v))
    }

    /// The sample a row's values make.
    fn sample(&self, v: &[Real; 12]) -> Result<TraceSample, String> {
        let orientation = if !self.has(Col::Qw) {
            UnitQuaternion::identity()
        } else {
            let q = Quaternion::new(
                v[Col::Qw as usize],
                v[Col::Qx as usize],
                v[Col::Qy as usize],
                v[Col::Qz as usize],
            );
            if !(q.norm() > 1e-9) {
                return Err("columns `qw..qz`: a zero quaternion; expected an orientation".into());
            }
            UnitQuaternion::from_quaternion(q)
        };
        let force = self.has(Col::Fx).then(|| {
            Vec3::new(
                v[Col::Fx as usize],
                v[Col::Fy as usize],
                v[Col::Fz as usize],
            )
            .map(|c| if c.is_nan() { 0.0 } else { c })
        });
        Ok(TraceSample {
            t: v[Col::T as usize],
            position: Vec3::new(v[Col::X as usize], v[Col::Y as usize], v[Col::Z as usize]),
            orientation,
            force,
            grip: self.has(Col::Grip).then(|| v[Col::Grip as usize]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_interpolates_and_refuses_with_line_and_column() {
        let p = Path::new("t.csv");
        let tr = parse(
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
            ("t,x,y\n", "no `z` column"),
            ("t,x,y,z,qw,qx\n", "2 of qw,qx,qy,qz"),
            ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0\n", "7 fields"),
            (
                "t,x,y,z,qw,qx,qy,qz\n0,0,abc,0,1,0,0,0\n",
                "column `y`: `abc`",
            ),
            ("t,x,y,z,qw,qx,qy,qz\n0,0,0,0,0,0,0,0\n", "zero quaternion"),
            ("t[h],x,y,z\n0,0,0,0\n", "unit `h`"),
            ("# units: furlong\nt,x,y,z\n", "length `furlong`"),
            ("# only comments\n", "no header"),
            ("t,x,y,z\n", "no samples"),
        ] {
            let e = parse(p, text).unwrap_err().to_string();
            assert!(e.contains(needle) && e.starts_with("t.csv:"), "{e}");
        }
    }

    #[test]
    fn tolerates_what_real_recordings_contain() {
        // '%' comments, a units directive, units in the header, columns in
        // another order, an extra column, a re-sent stale sample, a
        // backwards jitter, a dropout, trailing commas, no orientation.
        let text = "% recorded on the rig\n# units: mm\n\
                    time[ms], z, x, y, temperature, fx, fy, fz, grip,\n\
                    1000, 10, 1, 2, 36.6, 0.1, 0, 0, 0.5,\n\
                    1000, 10, 1, 2, 36.6, 0.1, 0, 0, 0.5,\n\
                    1001, 11, 1, 2, 36.6, 0.2, 0, 0, 0.5,\n\
                    1000.5, 99, 9, 9, 36.6, 0.2, 0, 0, 0.5,\n\
                    1002, , 1, 2, 36.6, 0.2, 0, 0, 0.5,\n\
                    1003, 13, 1, 2, 36.6, 0.4, 0, 0, 0.5,\n";
        let tr = parse(Path::new("rig.csv"), text).unwrap();
        let r = &tr.report;
        assert_eq!(
            (
                r.rows,
                r.dropped_repeats,
                r.dropped_backwards,
                r.skipped_dropouts
            ),
            (6, 1, 1, 1)
        );
        assert_eq!(r.ignored_columns, vec!["temperature".to_string()]);
        assert!((r.t0 - 1.0).abs() < 1e-12);
        assert_eq!(tr.samples.len(), 3);
        let mut h = 0;
        // t = 2 ms after the start: between 1001 ms (z 11 mm) and 1003 ms
        // (z 13 mm): 12 mm; x, y in mm too.
        let (p, q) = tr.pose_at(0.002, &mut h);
        assert!((p - Vec3::new(0.001, 0.002, 0.012)).norm() < 1e-12, "{p}");
        assert_eq!(q, UnitQuaternion::identity());
        let f = tr.force_at(0.002, &mut h).unwrap();
        assert!((f.x - 0.3).abs() < 1e-12);
        assert_eq!(tr.samples[0].grip, Some(0.5));
    }

    #[test]
    fn reads_what_spreadsheets_and_dataframes_write() {
        // pandas' `to_csv(quoting=QUOTE_NONNUMERIC)` and Excel: quoted
        // header names (one with a comma in its unit label), CRLF line
        // ends and a byte-order mark. Split at commas by hand, the quoted
        // header had no `t` column.
        let text = "\u{feff}\"t [s]\",\"x\",\"y\",\"z\",\"note, free text\"\r\n\
                    0.0,0.001,0,0,\"start, slow\"\r\n\
                    0.5,0.002,0,0,\"end\"\r\n";
        let tr = parse(Path::new("pandas.csv"), text).unwrap();
        assert_eq!(tr.samples.len(), 2);
        assert_eq!(
            tr.report.ignored_columns,
            vec!["note, free text".to_string()]
        );
        let (p, _) = tr.pose_at(0.25, &mut 0);
        assert!((p.x - 0.0015).abs() < 1e-15, "{p}");
    }
}
