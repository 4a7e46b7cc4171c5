//! The converter from the real 1 kHz da Vinci instrument recording
//! (`../shared/data/traces/mrdlab_davinci_tool_1khz/`, MRDLab, ODbL) to a
//! tool trace. The recording is a calibration rig turning an instrument's
//! spindle; it has no tool-tip pose, so a fixed, documented mapping turns
//! the spindle angle into a catheter-like motion in the reference tube:
//!
//! - `θ = (counts − counts₀) · 2π / 8192` — the back-end CUI encoder
//!   (column 2, 8192 counts per revolution), zero at the first sample;
//! - roll: the tool turns by `θ` about the vessel axis (+z);
//! - insertion: the tip advances `10 mm/rad · θ` along +z from
//!   `z = 15 mm`;
//! - the tip is held at `x = 2.2 mm`, `y = 0`: a 1 mm sphere there reaches
//!   0.2 mm past the 3 mm lumen, so it slides along the wall in contact.
//!
//! Time is column 1 (seconds, despite the recording's README saying ms).

use std::fmt::Write;

/// Encoder counts per spindle revolution (SOURCE.txt).
pub const COUNTS_PER_REV: f64 = 8192.0;
/// Insertion per radian of spindle angle (m/rad).
pub const INSERTION_M_PER_RAD: f64 = 0.010;
/// The tip's position at θ = 0 (m).
pub const START_M: [f64; 3] = [0.0022, 0.0, 0.015];

/// Converts the recording's text (`origin` names it in errors and in the
/// output's comments), keeping at most `duration_s` seconds.
pub fn convert(text: &str, origin: &str, duration_s: Option<f64>) -> Result<String, String> {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Converted from {origin} by vessel-trace convert-davinci."
    );
    let _ = writeln!(
        out,
        "# Source: MRDLab mis-tool-characterization, da Vinci Si instrument on a calibration rig,"
    );
    let _ = writeln!(
        out,
        "# 1 kHz; data under ODbL 1.0 / DbCL 1.0 (see SOURCE.txt next to the original)."
    );
    let _ = writeln!(
        out,
        "# Mapping: theta = (encoder - encoder0) * 2 pi / 8192; roll theta about +z; tip at"
    );
    let _ = writeln!(
        out,
        "# x = 2.2 mm, y = 0, z = 15 mm + 10 mm/rad * theta. Metres, seconds."
    );
    let _ = writeln!(out, "t,x,y,z,qw,qx,qy,qz");
    let mut c0: Option<f64> = None;
    let mut t_first: Option<f64> = None;
    let mut rows = 0usize;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if line.is_empty() || line.starts_with('%') || line.starts_with('#') {
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        if f.len() < 2 {
            return Err(format!(
                "{origin}:{}: {} fields; expected at least time and encoder counts",
                i + 1,
                f.len()
            ));
        }
        let num = |k: usize, what: &str| -> Result<f64, String> {
            f[k].parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    format!(
                        "{origin}:{}: column {} ({what}): `{}`; expected a number",
                        i + 1,
                        k + 1,
                        f[k]
                    )
                })
        };
        let t = num(0, "time s")?;
        let counts = num(1, "encoder counts")?;
        let t0 = *t_first.get_or_insert(t);
        if let Some(d) = duration_s {
            if t - t0 > d + 1e-9 {
                break;
            }
        }
        let c0 = *c0.get_or_insert(counts);
        let theta = (counts - c0) * 2.0 * std::f64::consts::PI / COUNTS_PER_REV;
        let (s, c) = (0.5 * theta).sin_cos();
        let _ = writeln!(
            out,
            "{:.4},{:.9},{:.9},{:.9},{:.12},0,0,{:.12}",
            t,
            START_M[0],
            START_M[1],
            START_M[2] + INSERTION_M_PER_RAD * theta,
            c,
            s
        );
        rows += 1;
    }
    if rows == 0 {
        return Err(format!(
            "{origin}: no data rows; expected the recording's CSV"
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_the_spindle_angle_to_roll_and_insertion() {
        let text = "%header\n%Back-end Time [ms], Back-end CUI Encoder [counts]\n\
                    0.000,100.00,1224\n0.001,2148.00,1218\n0.002,2148.00,1210\n";
        let csv = convert(text, "rig.TXT", None).unwrap();
        let tr = vesselsim_io::trace::parse(std::path::Path::new("c.csv"), &csv).unwrap();
        assert_eq!(tr.samples.len(), 3);
        // 2048 counts = a quarter turn: roll π/2, insertion 10 mm · π/2.
        let s = &tr.samples[1];
        assert!((s.orientation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
        let dz = s.position.z - START_M[2];
        assert!(
            (dz - INSERTION_M_PER_RAD * std::f64::consts::FRAC_PI_2).abs() < 1e-9,
            "{dz}"
        );
        assert_eq!(tr.samples[0].position.x, START_M[0]);
        let e = convert("0.0,abc\n", "rig.TXT", None).unwrap_err();
        assert!(e.contains("rig.TXT:1") && e.contains("column 2"), "{e}");
    }
}
