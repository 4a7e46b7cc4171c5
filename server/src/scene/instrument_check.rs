//! The checks of `[[instrument]]` tables that need no mesh: every number
//! of a datasheet against what a rod can be built and stepped with, the
//! entry, the drive's bounds, and a guidewire `inside` a catheter it
//! fits. Each error names the table by its index, the field, the value
//! and what was expected.

use super::build::{invalid, SceneError};
use super::config::{
    InstrumentConfig, InstrumentKind, SceneConfig, ShapeConfig, TipConfig, MAX_CONTACT_STIFFNESS,
};
use crate::limits::{self, Range};
use crate::Real;

/// Instruments from 1 cm (a test's stub) to 5 m (a peripheral wire is
/// 3 m).
const LENGTH: Range = Range {
    lo: 0.01,
    hi: 5.0,
    unit: "m",
};
/// Sections from 0.1 mm (under the 0.014 in coronary wire) to 1 cm (a
/// 30 F sheath).
const DIAMETER: Range = Range {
    lo: 1e-4,
    hi: 1e-2,
    unit: "m",
};
/// Elements from 0.2 mm to 5 cm.
const ELEMENT_LENGTH: Range = Range {
    lo: 2e-4,
    hi: 0.05,
    unit: "m",
};
/// A robot drive's insertion speed: up to 2 m/s (the stability grid
/// runs 0.2 m/s; faster is a throw, not a push).
const SPEED: Range = Range {
    lo: 1e-6,
    hi: 2.0,
    unit: "m/s",
};
const TURN_RATE: Range = Range {
    lo: 1e-6,
    hi: 100.0,
    unit: "rad/s",
};
const DAMPING: Range = Range {
    lo: 0.0,
    hi: 1e6,
    unit: "1/s",
};

/// Every `[[instrument]]` table, and their names, entries and pairs
/// together.
pub fn instruments(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    if cfg.instrument.is_empty() {
        return Ok(());
    }
    if cfg.tool.is_some() {
        return Err(invalid(
            origin,
            "instrument",
            "given with [tool]: a scene has either the rigid tool or instruments, not both yet; expected one of them",
        ));
    }
    for (k, t) in cfg.instrument.iter().enumerate() {
        instrument(origin, k, t)?;
        if cfg.instrument[..k].iter().any(|o| o.name == t.name) {
            return Err(invalid(
                origin,
                format!("instrument[{k}].name"),
                format!(
                    "\"{}\": given twice; expected each instrument's own name",
                    t.name
                ),
            ));
        }
        inside(origin, k, t, &cfg.instrument)?;
    }
    Ok(())
}

fn range(origin: &str, field: String, v: Real, r: Range) -> Result<(), SceneError> {
    r.check(v).map_err(|m| invalid(origin, field, m))
}

fn instrument(origin: &str, k: usize, t: &InstrumentConfig) -> Result<(), SceneError> {
    let f = |name: &str| format!("instrument[{k}].{name}");
    if t.name.trim().is_empty() || t.name.len() > 64 {
        return Err(invalid(
            origin,
            f("name"),
            format!("\"{}\": expected a name of 1 to 64 characters", t.name),
        ));
    }
    range(origin, f("length"), t.length, LENGTH)?;
    range(origin, f("outer_diameter"), t.outer_diameter, DIAMETER)?;
    if !(t.inner_diameter >= 0.0 && t.inner_diameter < t.outer_diameter) {
        return Err(invalid(
            origin,
            f("inner_diameter"),
            format!(
                "{}: expected 0 (a solid wire) up to less than outer_diameter {} m",
                t.inner_diameter, t.outer_diameter
            ),
        ));
    }
    material(
        origin,
        &f(""),
        t.young_modulus,
        t.shear_modulus,
        t.poisson_ratio,
        true,
    )?;
    range(origin, f("density"), t.density, limits::DENSITY)?;
    friction(origin, f("friction"), t.friction)?;
    let h = t.element_length.unwrap_or(2e-3);
    if let Some(h) = t.element_length {
        range(origin, f("element_length"), h, ELEMENT_LENGTH)?;
    }
    if !(2.0 * h <= t.length) {
        return Err(invalid(
            origin,
            f("element_length"),
            format!(
                "{h}: expected at most half the instrument's length {} m",
                t.length
            ),
        ));
    }
    if let Some(tip) = &t.tip {
        self::tip(origin, k, t, tip)?;
    }
    if let Some(s) = &t.shape {
        shape(origin, k, t, s)?;
    }
    entry(origin, k, t)?;
    drive(origin, k, t, h)?;
    if let Some(c) = t.contact_stiffness {
        if !(c > 0.0 && c <= MAX_CONTACT_STIFFNESS) {
            return Err(invalid(
                origin,
                f("contact_stiffness"),
                format!("{c}: expected a stiffness in (0, {MAX_CONTACT_STIFFNESS:e}] N/m"),
            ));
        }
    }
    if let Some(d) = t.damping {
        range(origin, f("damping"), d, DAMPING)?;
    }
    if let Some(p) = t.perforation_force_n {
        if !(p > 0.0 && p.is_finite()) {
            return Err(invalid(
                origin,
                f("perforation_force_n"),
                format!("{p}: expected a force > 0 in newtons"),
            ));
        }
    }
    Ok(())
}

/// Young's modulus, and (for the body) exactly one of the shear modulus
/// and Poisson's ratio; `prefix` is the table's field path with its dot.
fn material(
    origin: &str,
    prefix: &str,
    young: Real,
    shear: Option<Real>,
    poisson: Option<Real>,
    body: bool,
) -> Result<(), SceneError> {
    let f = |name: &str| format!("{prefix}{name}");
    range(origin, f("young_modulus"), young, limits::YOUNG_MODULUS)?;
    match (shear, poisson) {
        (Some(_), Some(_)) => Err(invalid(
            origin,
            f("shear_modulus"),
            "given with poisson_ratio; expected one of them (G = E / 2(1 + ν))",
        )),
        (None, None) if body => Err(invalid(
            origin,
            f("poisson_ratio"),
            "missing: expected poisson_ratio or shear_modulus",
        )),
        (Some(g), None) => {
            // G = E / 2(1 + ν) > E/3 for every ν < 0.5.
            if !(g > young / 3.0) || !(g.is_finite()) {
                return Err(invalid(
                    origin,
                    f("shear_modulus"),
                    format!(
                        "{g}: expected more than a third of young_modulus ({} Pa; ν < 0.5)",
                        young / 3.0
                    ),
                ));
            }
            Ok(())
        }
        (None, Some(nu)) if !(nu > -1.0 && nu < 0.5) => Err(invalid(
            origin,
            f("poisson_ratio"),
            format!("{nu}: expected a number in (-1, 0.5)"),
        )),
        _ => Ok(()),
    }
}

fn friction(origin: &str, field: String, mu: Real) -> Result<(), SceneError> {
    if !(0.0..=10.0).contains(&mu) {
        return Err(invalid(
            origin,
            field,
            format!("{mu}: expected a Coulomb coefficient in [0, 10]"),
        ));
    }
    Ok(())
}

fn tip(origin: &str, k: usize, t: &InstrumentConfig, tip: &TipConfig) -> Result<(), SceneError> {
    let prefix = format!("instrument[{k}].tip.");
    if !(tip.length > 0.0 && tip.length < t.length) {
        return Err(invalid(
            origin,
            format!("{prefix}length"),
            format!(
                "{}: expected more than 0 and less than the instrument's length {} m",
                tip.length, t.length
            ),
        ));
    }
    material(
        origin,
        &prefix,
        tip.young_modulus,
        tip.shear_modulus,
        tip.poisson_ratio,
        false,
    )?;
    if let Some(d) = tip.density {
        range(origin, format!("{prefix}density"), d, limits::DENSITY)?;
    }
    if let Some(mu) = tip.friction {
        friction(origin, format!("{prefix}friction"), mu)?;
    }
    Ok(())
}

fn shape(origin: &str, k: usize, t: &InstrumentConfig, s: &ShapeConfig) -> Result<(), SceneError> {
    let f = |name: &str| format!("instrument[{k}].shape.{name}");
    let bent = match *s {
        ShapeConfig::Straight => return Ok(()),
        ShapeConfig::Angled { angle_deg, length } => {
            if !(angle_deg > 0.0 && angle_deg <= 180.0) {
                return Err(invalid(
                    origin,
                    f("angle_deg"),
                    format!("{angle_deg}: expected an angle in (0, 180] degrees"),
                ));
            }
            (f("length"), length)
        }
        ShapeConfig::J { radius } => {
            if !(radius > 0.0 && radius.is_finite()) {
                return Err(invalid(
                    origin,
                    f("radius"),
                    format!("{radius}: expected a radius > 0 in metres"),
                ));
            }
            (f("radius"), std::f64::consts::PI * radius)
        }
    };
    if !(bent.1 > 0.0 && bent.1 < t.length) {
        return Err(invalid(
            origin,
            bent.0,
            format!(
                "bends {} m of the tip: expected more than 0 and less than the instrument's length {} m",
                bent.1, t.length
            ),
        ));
    }
    Ok(())
}

fn entry(origin: &str, k: usize, t: &InstrumentConfig) -> Result<(), SceneError> {
    let f = |name: &str| format!("instrument[{k}].entry{name}");
    let Some(e) = &t.entry else {
        if t.inside.is_some() {
            return Ok(());
        }
        return Err(invalid(
            origin,
            f(""),
            "missing: expected entry = { group = \"rim_0\" } or { point = [x, y, z], direction = [dx, dy, dz] }",
        ));
    };
    if t.inside.is_some() {
        return Err(invalid(
            origin,
            f(""),
            "given with inside: an instrument in a catheter enters through the catheter's introducer; expected no entry",
        ));
    }
    match (&e.group, e.point, e.direction) {
        (Some(g), None, None) if !g.trim().is_empty() => Ok(()),
        (None, Some(p), Some(d)) => {
            if !p.iter().all(|c| c.is_finite()) {
                return Err(invalid(
                    origin,
                    f(".point"),
                    format!("{p:?}: expected finite coordinates in the mesh's unit"),
                ));
            }
            let norm = d.iter().map(|c| c * c).sum::<Real>().sqrt();
            if !(norm > 0.0 && norm.is_finite()) {
                return Err(invalid(
                    origin,
                    f(".direction"),
                    format!("{d:?}: expected a non-zero direction"),
                ));
            }
            Ok(())
        }
        _ => Err(invalid(
            origin,
            f(""),
            "expected either group (a rim's name) or both point and direction",
        )),
    }
}

/// The drive's bounds: a travel within the instrument, the initial
/// insertion within the travel, the rates in range.
fn drive(origin: &str, k: usize, t: &InstrumentConfig, h: Real) -> Result<(), SceneError> {
    let f = |name: &str| format!("instrument[{k}].{name}");
    let shortest = 0.25 * h;
    let travel = t.travel.unwrap_or([shortest, t.length]);
    if !(travel[0] >= shortest && travel[0] < travel[1] && travel[1] <= t.length) {
        return Err(invalid(
            origin,
            f("travel"),
            format!(
                "{travel:?}: expected [min, max] with {shortest} m (a quarter element) <= min < max <= the length {} m",
                t.length
            ),
        ));
    }
    if let Some(i) = t.insertion {
        if !(i >= travel[0] && i <= travel[1]) {
            return Err(invalid(
                origin,
                f("insertion"),
                format!("{i}: expected within the travel {travel:?} m"),
            ));
        }
    }
    if let Some(v) = t.max_speed {
        range(origin, f("max_speed"), v, SPEED)?;
    }
    if let Some(w) = t.max_turn_rate {
        range(origin, f("max_turn_rate"), w, TURN_RATE)?;
    }
    Ok(())
}

/// An instrument `inside` another: a catheter of this scene, not itself
/// inside one, holding no other, with a bore the instrument fits.
fn inside(
    origin: &str,
    k: usize,
    t: &InstrumentConfig,
    all: &[InstrumentConfig],
) -> Result<(), SceneError> {
    let Some(name) = &t.inside else {
        return Ok(());
    };
    let field = format!("instrument[{k}].inside");
    let Some(o) = all.iter().find(|o| &o.name == name) else {
        return Err(invalid(
            origin,
            field,
            format!("\"{name}\": no instrument of that name; expected a catheter's name"),
        ));
    };
    if o.kind != InstrumentKind::Catheter || o.inside.is_some() || o.name == t.name {
        return Err(invalid(
            origin,
            field,
            format!("\"{name}\": expected a catheter that lies in no other instrument"),
        ));
    }
    if all
        .iter()
        .take(k)
        .any(|w| w.inside.as_deref() == Some(name.as_str()))
    {
        return Err(invalid(
            origin,
            field,
            format!(
                "\"{name}\" already holds an instrument; expected one instrument in each catheter"
            ),
        ));
    }
    if !(t.outer_diameter < o.inner_diameter) {
        return Err(invalid(
            origin,
            format!("instrument[{k}].outer_diameter"),
            format!(
                "{} m does not fit \"{name}\"'s bore of {} m; expected a smaller diameter",
                t.outer_diameter, o.inner_diameter
            ),
        ));
    }
    Ok(())
}
