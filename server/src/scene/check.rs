//! The checks of a scene that need no mesh: every number against the range
//! a scene can run with ([`crate::limits`]), and every combination of
//! fields that cannot be built. Run before the mesh is loaded, so a bad
//! scene is reported at once and the builder ([`super::build`]) only
//! assembles. The checks that need the mesh (a selection that selects
//! nothing, bending on a solid) stay with the part they concern.

use super::build::{invalid, SceneError};
use super::config::{
    FixedConfig, Generate, LoadConfig, ModelKind, PreconditionerKind, Property, SceneConfig,
    ToolConfig, ToolShapeKind, MAX_CONTACT_STIFFNESS,
};
use crate::limits;
use crate::Real;

/// `[material]`: each number against the range a scene can run with, and
/// each array a property names (its values are checked when the mesh is
/// read, `build::properties`).
fn material(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    let m = &cfg.material;
    let property = |name: &str, p: &Property, range: limits::Range| {
        let field = format!("material.{name}");
        match p {
            Property::Value(v) => range.check(*v).map_err(|e| invalid(origin, &field, e)),
            Property::Array(a) if a.array.trim().is_empty() => Err(invalid(
                origin,
                format!("{field}.array"),
                "empty: expected the name of a point or cell array of the mesh file",
            )),
            Property::Array(a) if !(a.scale.is_finite() && a.scale > 0.0) => Err(invalid(
                origin,
                format!("{field}.scale"),
                format!("{}: expected a finite number > 0 (what one unit of the array is in {})", a.scale, range.unit),
            )),
            Property::Array(_) if cfg.mesh.file.is_none() => Err(invalid(
                origin,
                &field,
                "an array of a generated mesh: arrays are read from a mesh file; expected a number, or [mesh] file = …",
            )),
            Property::Array(_) => Ok(()),
        }
    };
    property("young_modulus", &m.young_modulus, limits::YOUNG_MODULUS)?;
    if !(m.poisson_ratio > -1.0 && m.poisson_ratio < 0.5) {
        return Err(invalid(
            origin,
            "material.poisson_ratio",
            format!("{}: expected a number in (-1, 0.5)", m.poisson_ratio),
        ));
    }
    property("density", &m.density, limits::DENSITY)?;
    if let Some(t) = &m.thickness {
        property("thickness", t, limits::THICKNESS)?;
    }
    prony(origin, cfg)
}

/// `[material] prony`: each term's share in (0, 1) and time in range, a
/// long-term modulus left (Σ g < 1), and a model it can run on.
fn prony(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    let terms = &cfg.material.prony;
    for (k, t) in terms.iter().enumerate() {
        if !(t.fraction > 0.0 && t.fraction < 1.0) {
            return Err(invalid(
                origin,
                format!("material.prony[{k}].fraction"),
                format!(
                    "{}: expected a share of the instantaneous modulus in (0, 1)",
                    t.fraction
                ),
            ));
        }
        limits::PRONY_TAU
            .check(t.tau)
            .map_err(|e| invalid(origin, format!("material.prony[{k}].tau"), e))?;
    }
    let total: Real = terms.iter().map(|t| t.fraction).sum();
    if total >= 1.0 {
        return Err(invalid(
            origin,
            "material.prony",
            format!("fractions sum to {total}: expected less than 1 (the wall keeps a long-term modulus; at 1 it would creep without bound)"),
        ));
    }
    if terms.is_empty() {
        return Ok(());
    }
    if !(cfg.model.kind.linear_strain() || cfg.model.kind == ModelKind::FemCorotational) {
        return Err(invalid(
            origin,
            "material.prony",
            format!(
                "with model.kind = '{}': the viscoelastic wall runs on \"tensor-mass\", \"fem-linear\" and \"fem-corotational\"; the others are elastic only",
                cfg.model.kind.name()
            ),
        ));
    }
    if cfg.reduced.is_some() {
        return Err(invalid(
            origin,
            "material.prony",
            "with [reduced]: the reduced model is elastic (its basis has no memory); expected no prony terms, or no [reduced]",
        ));
    }
    Ok(())
}

/// Every check that needs no mesh, in the order of the scene's tables.
pub fn scene(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    mesh_source(origin, cfg)?;
    material(origin, cfg)?;
    model(origin, cfg)?;
    solver(origin, cfg)?;
    fixed(origin, cfg)?;
    loads(origin, cfg)?;
    probes(origin, cfg)?;
    if let Some(t) = &cfg.tool {
        tool(origin, t)?;
    }
    super::instrument_check::instruments(origin, cfg)
}

/// Exactly one of `file` and `generate`, and a generator's numbers.
fn mesh_source(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    match (&cfg.mesh.file, &cfg.mesh.generate) {
        (Some(_), Some(_)) => Err(invalid(
            origin,
            "mesh",
            "both `file` and `generate` given; expected exactly one",
        )),
        (None, None) => Err(invalid(
            origin,
            "mesh",
            "neither `file` nor `generate` given; expected exactly one",
        )),
        (Some(_), None) => Ok(()),
        (None, Some(Generate::TubeTri(s))) if s.order != 1 => Err(invalid(
            origin,
            "mesh.generate.order",
            format!(
                "{}: a tube-tri is a membrane of linear triangles; expected order = 1 (or kind = \"tube-tet\" for quadratic tetrahedra)",
                s.order
            ),
        )),
        (None, Some(Generate::TubeTet(s) | Generate::TubeTri(s))) => {
            s.check().map_err(|m| invalid(origin, "mesh.generate", m))
        }
    }
}

fn model(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    let kind = cfg.model.kind;
    if cfg.model.frozen_matrix && kind != ModelKind::FemCorotational {
        return Err(invalid(
            origin,
            "model.frozen_matrix",
            format!(
                "true with kind '{}': only fem-corotational has a matrix to freeze",
                kind.name()
            ),
        ));
    }
    Ok(())
}

/// The solver's numbers; the error names the field, the value and the
/// range.
fn solver(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    let s = &cfg.solver;
    limits::DT
        .check(s.dt)
        .map_err(|m| invalid(origin, "solver.dt", m))?;
    if !(s.tolerance >= 0.0 && s.tolerance < 1.0) {
        return Err(invalid(
            origin,
            "solver.tolerance",
            format!("{}: expected a relative residual in [0, 1)", s.tolerance),
        ));
    }
    if !(1..=limits::MAX_ITERATIONS).contains(&s.max_iterations) {
        return Err(invalid(
            origin,
            "solver.max_iterations",
            format!(
                "{}: expected 1 to {} iterations",
                s.max_iterations,
                limits::MAX_ITERATIONS
            ),
        ));
    }
    if s.newton_iterations > 100 {
        return Err(invalid(
            origin,
            "solver.newton_iterations",
            format!("{}: expected at most 100", s.newton_iterations),
        ));
    }
    for (name, v, range) in [
        (
            "solver.rayleigh_mass",
            s.rayleigh_mass,
            limits::RAYLEIGH_MASS,
        ),
        (
            "solver.rayleigh_stiffness",
            s.rayleigh_stiffness,
            limits::RAYLEIGH_STIFFNESS,
        ),
    ] {
        range.check(v).map_err(|m| invalid(origin, name, m))?;
    }
    // The multigrid coarsens the generator's structured grid; no other
    // mesh has one.
    if s.preconditioner == PreconditionerKind::Multigrid
        && !matches!(&cfg.mesh.generate, Some(Generate::TubeTet(t)) if t.order == 1)
    {
        return Err(invalid(
            origin,
            "solver.preconditioner",
            "\"multigrid\": coarsens a generated linear tube's grid; expected `[mesh] generate = { kind = \"tube-tet\", .. }` with order 1 (or another preconditioner for this mesh)",
        ));
    }
    Ok(())
}

fn fixed(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    for (k, f) in cfg.fixed.iter().enumerate() {
        motion(origin, k, f)?;
        if f.axes.as_ref().is_some_and(|a| a.is_empty()) {
            return Err(invalid(
                origin,
                format!("fixed[{k}].axes"),
                "empty list; expected some of \"x\", \"y\", \"z\" (or omit for all)",
            ));
        }
    }
    Ok(())
}

/// A load's waveform: one source; a pulse only on a pressure, with
/// pressures in the pressure range and a heart rate in (0, 600] /min.
fn waveform(origin: &str, k: usize, l: &LoadConfig) -> Result<(), SceneError> {
    let Some(w) = l.waveform() else {
        return Ok(());
    };
    let field = format!("load[{k}].waveform");
    match (&w.file, &w.pulse) {
        (Some(_), None) => Ok(()),
        (None, Some(p)) => {
            if !matches!(l, LoadConfig::Pressure { .. }) {
                return Err(invalid(origin, format!("{field}.pulse"), "on a load that is not a pressure; expected kind = \"pressure\" (or a waveform file)"));
            }
            for (name, v) in [("diastolic", p.diastolic), ("systolic", p.systolic)] {
                limits::PRESSURE
                    .check(v)
                    .map_err(|m| invalid(origin, format!("{field}.pulse.{name}"), m))?;
            }
            if !(p.systolic != 0.0) {
                return Err(invalid(
                    origin,
                    format!("{field}.pulse.systolic"),
                    "0: expected a non-zero pressure (the load's value)",
                ));
            }
            if !(p.heart_rate > 0.0 && p.heart_rate <= 600.0) {
                return Err(invalid(
                    origin,
                    format!("{field}.pulse.heart_rate"),
                    format!("{}: expected beats per minute in (0, 600]", p.heart_rate),
                ));
            }
            Ok(())
        }
        _ => Err(invalid(
            origin,
            field,
            "expected exactly one of `file` or `pulse`",
        )),
    }
}

/// A fixed set's motion: one source, finite numbers.
fn motion(origin: &str, k: usize, f: &FixedConfig) -> Result<(), SceneError> {
    let Some(m) = &f.motion else {
        return Ok(());
    };
    let field = format!("fixed[{k}].motion");
    if m.file.is_some() == m.velocity.is_some() {
        return Err(invalid(
            origin,
            field,
            "expected exactly one of `file` or `velocity`",
        ));
    }
    if let Some(v) = m.velocity {
        if v.iter()
            .any(|c| !(c.is_finite() && c.abs() <= MAX_CLAMP_SPEED))
        {
            return Err(invalid(
                origin,
                format!("{field}.velocity"),
                format!("{v:?}: expected finite components within ±{MAX_CLAMP_SPEED} m/s"),
            ));
        }
    }
    if let Some(p) = m.pivot {
        if p.iter().any(|c| !c.is_finite()) {
            return Err(invalid(
                origin,
                format!("{field}.pivot"),
                format!("{p:?}: expected finite coordinates"),
            ));
        }
    }
    Ok(())
}

/// A clamp faster than this (m/s) is a unit mistake: surgical motions
/// are well under 1 m/s.
const MAX_CLAMP_SPEED: Real = 10.0;

fn loads(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    for (k, l) in cfg.load.iter().enumerate() {
        waveform(origin, k, l)?;
        let field = format!("load[{k}].value");
        let bad = |m| invalid(origin, &field, m);
        match l {
            LoadConfig::Force { value, .. } => {
                for c in value {
                    limits::FORCE.check(*c).map_err(bad)?;
                }
            }
            LoadConfig::Pressure {
                value, waveform, ..
            } => {
                let pulse = waveform.as_ref().and_then(|w| w.pulse.as_ref());
                match (value, pulse) {
                    (Some(v), None) => limits::PRESSURE.check(*v).map_err(bad)?,
                    (None, Some(_)) => {}
                    (Some(_), Some(_)) => return Err(bad(
                        "given with waveform.pulse, which sets the pressure; expected one of them"
                            .to_string(),
                    )),
                    (None, None) => {
                        return Err(bad(
                            "missing; expected a pressure in Pa (or a waveform.pulse)".to_string(),
                        ))
                    }
                }
            }
            LoadConfig::Traction { value, bell, .. } => {
                for c in value {
                    limits::PRESSURE.check(*c).map_err(bad)?;
                }
                if let Some(b) = bell {
                    positive_finite(
                        origin,
                        &format!("load[{k}].bell.radius"),
                        b.radius,
                        "a radius > 0 in the mesh's unit",
                    )?;
                    if b.center.iter().any(|c| !c.is_finite()) {
                        return Err(invalid(
                            origin,
                            format!("load[{k}].bell.center"),
                            format!("{:?}: expected finite coordinates", b.center),
                        ));
                    }
                }
            }
            LoadConfig::Gravity { value, .. } => {
                for c in value.unwrap_or(DEFAULT_GRAVITY) {
                    limits::ACCELERATION.check(c).map_err(bad)?;
                }
            }
        }
    }
    Ok(())
}

/// Gravity when `[[load]] kind = "gravity"` gives no value (m/s², −z).
pub const DEFAULT_GRAVITY: [Real; 3] = [0.0, 0.0, -9.81];

fn probes(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    for (k, p) in cfg.probe.iter().enumerate() {
        if cfg.probe[..k].iter().any(|q| q.name == p.name) {
            return Err(invalid(
                origin,
                format!("probe[{k}].name"),
                format!("'{}' is used twice; expected unique names", p.name),
            ));
        }
    }
    Ok(())
}

fn positive_finite(origin: &str, field: &str, v: Real, what: &str) -> Result<(), SceneError> {
    if !(v > 0.0) || !v.is_finite() {
        return Err(invalid(origin, field, format!("{v}: expected {what}")));
    }
    Ok(())
}

/// The `[tool]` table: its shape, penalty law and initial pose.
fn tool(origin: &str, t: &ToolConfig) -> Result<(), SceneError> {
    positive_finite(origin, "tool.radius", t.radius, "a radius > 0 in metres")?;
    match (t.shape, t.length) {
        (ToolShapeKind::Sphere, None) => {}
        (ToolShapeKind::Sphere, Some(l)) => {
            return Err(invalid(
                origin,
                "tool.length",
                format!("{l}: a sphere has no length; expected it only with shape = \"capsule\""),
            ))
        }
        (ToolShapeKind::Capsule, None) => {
            return Err(invalid(
                origin,
                "tool.length",
                "missing: a capsule needs its core length in metres",
            ))
        }
        (ToolShapeKind::Capsule, Some(l)) => {
            positive_finite(origin, "tool.length", l, "a length > 0 in metres")?
        }
    }
    if !(t.stiffness > 0.0) || !(t.stiffness <= MAX_CONTACT_STIFFNESS) {
        return Err(invalid(
            origin,
            "tool.stiffness",
            format!(
                "{}: expected a stiffness in (0, {MAX_CONTACT_STIFFNESS:e}] N/m",
                t.stiffness
            ),
        ));
    }
    limits::TOOL_DAMPING
        .check(t.damping)
        .map_err(|m| invalid(origin, "tool.damping", m))?;
    if !(t.friction >= 0.0) || !(t.friction <= 10.0) {
        return Err(invalid(
            origin,
            "tool.friction",
            format!("{}: expected a Coulomb coefficient in [0, 10]", t.friction),
        ));
    }
    if let Some(v) = t.max_speed {
        limits::TOOL_SPEED
            .check(v)
            .map_err(|m| invalid(origin, "tool.max_speed", m))?;
    }
    if let Some(a) = t.patch_radius {
        // A footprint wider than the tool is not a contact of that tool;
        // 0 is the point contact.
        if !(a >= 0.0) || !(a <= 2.0 * t.radius) {
            return Err(invalid(
                origin,
                "tool.patch_radius",
                format!(
                    "{a}: expected a contact patch radius in [0, {}] m (0: point contact; at most twice tool.radius)",
                    2.0 * t.radius
                ),
            ));
        }
    }
    if let Some(q) = t.orientation {
        let norm = q.iter().map(|c| c * c).sum::<Real>().sqrt();
        if !(norm > 1e-6) || !norm.is_finite() {
            return Err(invalid(
                origin,
                "tool.orientation",
                format!("{q:?}: expected a non-zero quaternion [w, x, y, z]"),
            ));
        }
        if t.position.is_none() {
            return Err(invalid(
                origin,
                "tool.orientation",
                "given without tool.position; expected both or neither",
            ));
        }
    }
    if let Some(p) = t.position {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(invalid(
                origin,
                "tool.position",
                format!("{p:?}: expected finite metres"),
            ));
        }
    }
    Ok(())
}
