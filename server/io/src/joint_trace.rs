//! The CSV format of a recorded push-and-turn of instruments
//! ([`JointTrace`]): what a vascular robot's console logs at its joints.
//!
//! - comment lines start with `#`; blank lines are skipped;
//! - the first other line is the header: `t` and, for each instrument,
//!   `NAME.insertion` and `NAME.rotation`, each optionally with a unit in
//!   brackets — time `s` or `ms`, insertion `m` or `mm`, rotation `rad` or
//!   `deg` (SI when absent): `t[ms],wire.insertion[mm],wire.rotation[deg]`;
//! - every row has a number in every column, times strictly increasing.
//!
//! Anything else — an unknown column, an instrument with one joint of the
//! two, a unit not listed, a word or `nan` in a number column, a row of the
//! wrong length, a time not after the last — is refused with the file,
//! line, column and value. Times are shifted so the first sample is at 0.

use std::path::{Path, PathBuf};
use vesselsim_core::joint_trace::{JointSample, JointTrace};
use vesselsim_core::Real;

#[derive(Debug, thiserror::Error)]
pub enum JointTraceError {
    #[error("{path}: cannot read joint trace: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}:{line}: {message}")]
    Invalid {
        path: PathBuf,
        line: u64,
        message: String,
    },
}

/// Reads a joint trace from a file.
pub fn read(path: &Path) -> Result<JointTrace, JointTraceError> {
    let text = std::fs::read_to_string(path).map_err(|source| JointTraceError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    parse(path, &text)
}

/// What a header column is: the time, or instrument `k`'s insertion or
/// rotation, with the factor to SI.
#[derive(Debug, Clone, Copy)]
enum Column {
    Time(Real),
    Insertion(usize, Real),
    Rotation(usize, Real),
}

fn split_unit(h: &str) -> (&str, Option<&str>) {
    match h.split_once('[') {
        Some((name, rest)) => (name.trim(), Some(rest.trim_end_matches(']').trim())),
        None => (h.trim(), None),
    }
}

fn factor(column: &str, unit: Option<&str>, units: &[(&str, Real)]) -> Result<Real, String> {
    let Some(u) = unit else { return Ok(1.0) };
    units
        .iter()
        .find(|(n, _)| *n == u)
        .map(|(_, f)| *f)
        .ok_or_else(|| {
            let known: Vec<&str> = units.iter().map(|(n, _)| *n).collect();
            format!(
                "column `{column}`: unit `{u}`; expected one of {}",
                known.join(", ")
            )
        })
}

/// The header's columns and the instruments' names.
fn header(fields: &[&str]) -> Result<(Vec<Column>, Vec<String>), String> {
    let mut names: Vec<String> = Vec::new();
    let mut seen: Vec<[bool; 2]> = Vec::new();
    let mut columns = Vec::new();
    for f in fields {
        let (name, unit) = split_unit(f);
        if name == "t" {
            columns.push(Column::Time(factor(f, unit, &[("s", 1.0), ("ms", 1e-3)])?));
            continue;
        }
        let Some((instrument, joint)) = name.rsplit_once('.') else {
            return Err(format!(
                "column `{f}`: expected `t`, `NAME.insertion` or `NAME.rotation`"
            ));
        };
        let k = match names.iter().position(|n| n == instrument) {
            Some(k) => k,
            None => {
                names.push(instrument.to_string());
                seen.push([false; 2]);
                names.len() - 1
            }
        };
        let (slot, column) = match joint {
            "insertion" => (
                0,
                Column::Insertion(k, factor(f, unit, &[("m", 1.0), ("mm", 1e-3)])?),
            ),
            "rotation" => {
                let units = [("rad", 1.0), ("deg", std::f64::consts::PI / 180.0)];
                (1, Column::Rotation(k, factor(f, unit, &units)?))
            }
            other => {
                return Err(format!(
                    "column `{f}`: joint `{other}`; expected `insertion` or `rotation`"
                ))
            }
        };
        if seen[k][slot] {
            return Err(format!("column `{f}` appears twice"));
        }
        seen[k][slot] = true;
        columns.push(column);
    }
    if !columns.iter().any(|c| matches!(c, Column::Time(_))) {
        return Err(
            "no `t` column; expected `t` and `NAME.insertion`, `NAME.rotation` per instrument"
                .into(),
        );
    }
    if let Some(k) = seen.iter().position(|s| !(s[0] && s[1])) {
        let missing = if seen[k][0] { "rotation" } else { "insertion" };
        return Err(format!(
            "instrument `{}` has no `{}.{missing}` column; expected both its insertion and its rotation",
            names[k], names[k]
        ));
    }
    if names.is_empty() {
        return Err("no instrument columns; expected `NAME.insertion` and `NAME.rotation`".into());
    }
    Ok((columns, names))
}

/// Parses CSV text; `path` names it in errors.
pub fn parse(path: &Path, text: &str) -> Result<JointTrace, JointTraceError> {
    let err = |line: u64, message: String| JointTraceError::Invalid {
        path: path.to_path_buf(),
        line,
        message,
    };
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut layout: Option<(Vec<Column>, Vec<String>)> = None;
    let mut samples: Vec<JointSample> = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            err(line, format!("not CSV: {e}"))
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let fields: Vec<&str> = record.iter().collect();
        if fields.iter().all(|f| f.is_empty()) {
            continue;
        }
        let Some((columns, names)) = &layout else {
            layout = Some(header(&fields).map_err(|m| err(line, m))?);
            continue;
        };
        if fields.len() != columns.len() {
            return Err(err(
                line,
                format!(
                    "{} fields; expected {}, one per column",
                    fields.len(),
                    columns.len()
                ),
            ));
        }
        let mut sample = JointSample {
            t: 0.0,
            joints: vec![(0.0, 0.0); names.len()],
        };
        for (c, (column, field)) in columns.iter().zip(&fields).enumerate() {
            let value: Real = field
                .parse()
                .ok()
                .filter(|v: &Real| v.is_finite())
                .ok_or_else(|| {
                    err(
                        line,
                        format!("column {}: `{field}`; expected a finite number", c + 1),
                    )
                })?;
            match *column {
                Column::Time(f) => sample.t = value * f,
                Column::Insertion(k, f) => sample.joints[k].0 = value * f,
                Column::Rotation(k, f) => sample.joints[k].1 = value * f,
            }
        }
        if let Some(last) = samples.last() {
            if !(sample.t > last.t) {
                return Err(err(
                    line,
                    format!(
                        "time {} s; expected after the last row's {} s",
                        sample.t, last.t
                    ),
                ));
            }
        }
        samples.push(sample);
    }
    let Some((_, instruments)) = layout else {
        return Err(err(
            1,
            "no header; expected `t,NAME.insertion,NAME.rotation`".into(),
        ));
    };
    if samples.is_empty() {
        return Err(err(1, "no samples after the header".into()));
    }
    let t0 = samples[0].t;
    for s in &mut samples {
        s.t -= t0;
    }
    Ok(JointTrace {
        instruments,
        samples,
        t0,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parsed(text: &str) -> Result<JointTrace, String> {
        parse(Path::new("push.csv"), text).map_err(|e| e.to_string())
    }

    #[test]
    fn a_console_log_reads_in_si_with_its_units() {
        let t = parsed(
            "# a push and a turn\n\
             t[ms],wire.insertion[mm],wire.rotation[deg],catheter.rotation,catheter.insertion\n\
             1000,10,0,0,0.02\n\
             1500,12.5,90,0.1,0.021\n",
        )
        .unwrap();
        assert_eq!(t.instruments, ["wire", "catheter"]);
        assert_eq!(t.t0, 1.0);
        let s = &t.samples[1];
        assert!((s.t - 0.5).abs() < 1e-12);
        assert!((s.joints[0].0 - 0.0125).abs() < 1e-15);
        assert!((s.joints[0].1 - std::f64::consts::FRAC_PI_2).abs() < 1e-15);
        assert_eq!(s.joints[1], (0.021, 0.1));
    }

    #[test]
    fn bad_logs_are_refused_naming_the_file_line_and_value() {
        for (text, says) in [
            ("t,wire.insertion\n0,0\n", "no `wire.rotation` column"),
            ("t,wire.push,wire.rotation\n0,0,0\n", "joint `push`"),
            ("t[h],w.insertion,w.rotation\n0,0,0\n", "unit `h`"),
            (
                "t,w.insertion,w.rotation\n0,0,0\n0.1,x,0\n",
                "push.csv:3: column 2: `x`",
            ),
            (
                "t,w.insertion,w.rotation\n0,0,0\n0.1,nan,0\n",
                "`nan`; expected a finite number",
            ),
            (
                "t,w.insertion,w.rotation\n0,0,0\n0,1,0\n",
                "expected after the last row's",
            ),
            ("t,w.insertion,w.rotation\n0,0\n", "2 fields; expected 3"),
            ("w.insertion,w.rotation\n0,0\n", "no `t` column"),
            ("t,w.insertion,w.rotation\n", "no samples"),
            ("# nothing\n", "no header"),
        ] {
            let e = parsed(text).unwrap_err();
            assert!(
                e.contains(says) && e.starts_with("push.csv:"),
                "{text:?}: {e}"
            );
        }
    }
}
