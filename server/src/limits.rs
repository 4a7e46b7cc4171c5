//! The ranges a scene's numbers must lie in for the scene to run: bounds
//! set by physics and by f64, not only by type. A value outside them is
//! refused when the scene is built, naming the field, the value and the
//! range, instead of running into an overflow, a hang or a wall that
//! never moves.
//!
//! Why these bounds: soft tissue and vessel walls span about 1 kPa–100 MPa,
//! and the grid in `docs/stability.md` runs 1 kPa–1 GPa; past 1e12 Pa the
//! implicit matrix's entries approach the range where a 1e-12 relative
//! shift no longer regularises it. A time step under 0.1 µs would take more
//! than ten million steps per simulated second (`run --trace` with 1e-12
//! hung); over 1 s nothing of a heartbeat or a tool's motion is resolved.

use crate::Real;

/// A closed range `[lo, hi]` with the unit it is written in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: Real,
    pub hi: Real,
    pub unit: &'static str,
}

impl Range {
    /// Whether `v` lies in the range (NaN never does); the message names
    /// the value and the range.
    pub fn check(&self, v: Real) -> Result<(), String> {
        if v >= self.lo && v <= self.hi {
            Ok(())
        } else {
            Err(format!(
                "{v}: expected {:e} to {:e} {}",
                self.lo, self.hi, self.unit
            ))
        }
    }
}

/// Explicit Euler needs sub-microsecond steps on stiff meshes (its
/// energy test runs 0.5 µs); below 0.1 µs a simulated second is ten
/// million steps.
pub const DT: Range = Range {
    lo: 1e-7,
    hi: 1.0,
    unit: "s",
};
pub const YOUNG_MODULUS: Range = Range {
    lo: 1.0,
    hi: 1e12,
    unit: "Pa",
};
pub const DENSITY: Range = Range {
    lo: 1.0,
    hi: 1e5,
    unit: "kg/m^3",
};
/// A Prony term's relaxation time: from a tenth of the shortest time
/// step to days (a longer one is elasticity at the scale of a session).
pub const PRONY_TAU: Range = Range {
    lo: 1e-6,
    hi: 1e6,
    unit: "s",
};

pub const THICKNESS: Range = Range {
    lo: 1e-7,
    hi: 1.0,
    unit: "m",
};
/// Rayleigh α (1/s): 1e6 damps every mode of a 1 kHz step completely.
pub const RAYLEIGH_MASS: Range = Range {
    lo: 0.0,
    hi: 1e6,
    unit: "1/s",
};
/// Rayleigh β (s).
pub const RAYLEIGH_STIFFNESS: Range = Range {
    lo: 0.0,
    hi: 1.0,
    unit: "s",
};
/// A pressure's magnitude: 10 MPa is a hundred atmospheres.
pub const PRESSURE: Range = Range {
    lo: -1e7,
    hi: 1e7,
    unit: "Pa",
};
/// A load's total force, per component.
pub const FORCE: Range = Range {
    lo: -1e4,
    hi: 1e4,
    unit: "N",
};
/// Gravity, per component.
pub const ACCELERATION: Range = Range {
    lo: -1e4,
    hi: 1e4,
    unit: "m/s^2",
};
/// Tool damping (N·s/m).
pub const TOOL_DAMPING: Range = Range {
    lo: 0.0,
    hi: 1e4,
    unit: "N·s/m",
};
/// The tool's speed bound (m/s): a hand moves an instrument at a few cm/s
/// and flicks it at well under 10 m/s; below 1 µm/s it would not move.
pub const TOOL_SPEED: Range = Range {
    lo: 1e-6,
    hi: 10.0,
    unit: "m/s",
};
/// CG iterations per solve: past a million a single step takes minutes.
pub const MAX_ITERATIONS: usize = 1_000_000;
