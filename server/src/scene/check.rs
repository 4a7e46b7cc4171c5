//! The checks of a scene's numbers that need no mesh: the material and the
//! solver's settings against the ranges a scene can run with
//! ([`super::limits`]). Run before the mesh is loaded, so a bad number is
//! reported at once, and apart from the assembly in [`super::build`].

use super::build::{invalid, SceneError};
use super::config::SceneConfig;
use super::limits;
use crate::physics::material::Material;

/// The scene's material as the force fields take it.
pub fn material(cfg: &SceneConfig) -> Material {
    let m = &cfg.material;
    Material {
        young_modulus: m.young_modulus,
        poisson_ratio: m.poisson_ratio,
        density: m.density,
        thickness: m.thickness,
    }
}

/// Checks the material and the solver's numbers; the error names the
/// field, the value and the range.
pub fn numbers(origin: &str, cfg: &SceneConfig) -> Result<(), SceneError> {
    material(cfg)
        .check()
        .map_err(|msg| invalid(origin, "material", msg))?;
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

    Ok(())
}
