//! `Guard`: divergence detection within the step it happens, and rollback.
//! After each guarded step the state is checked — every position and
//! velocity finite, no node faster than a bound (a vessel wall does not
//! move at metres per second; an unstable integration does, within a few
//! steps), optionally no inverted tetrahedron — and a failing step is
//! undone: positions, velocities and time go back to the last good state
//! (kept in buffers made at build time, so a guarded step allocates
//! nothing). What to do next — halve the step, add damping, stop — is the
//! caller's policy (the real-time loop's `[recovery]`).

use crate::mesh::Mesh;
use crate::physics::integrate::StepReport;
use crate::sim::Simulation;
use crate::{Real, Vec3};

/// Why a step was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Divergence {
    /// A position or velocity became NaN or infinite.
    NonFinite { node: usize },
    /// A node moved faster than the bound (m/s).
    TooFast {
        node: usize,
        speed: Real,
        limit: Real,
    },
    /// A tetrahedron turned inside out.
    Inverted { element: usize },
}

impl std::fmt::Display for Divergence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Divergence::NonFinite { node } => write!(f, "non-finite state at node {node}"),
            Divergence::TooFast { node, speed, limit } => write!(
                f,
                "node {node} at {speed:.3e} m/s, beyond the {limit} m/s bound (energy growth)"
            ),
            Divergence::Inverted { element } => write!(f, "tetrahedron {element} inverted"),
        }
    }
}

/// What is checked after each step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GuardSettings {
    /// Largest node speed accepted (m/s).
    pub max_speed: Real,
    /// Refuse a step that inverts a tetrahedron.
    pub check_inversion: bool,
}

impl Default for GuardSettings {
    fn default() -> Self {
        GuardSettings {
            max_speed: 10.0,
            check_inversion: true,
        }
    }
}

/// The last good state and the checks.
pub struct Guard {
    pub settings: GuardSettings,
    x: Vec<Vec3>,
    v: Vec<Vec3>,
    time: Real,
    steps: u64,
}

impl Guard {
    pub fn new(sim: &Simulation, settings: GuardSettings) -> Self {
        Guard {
            settings,
            x: sim.state.x.clone(),
            v: sim.state.v.clone(),
            time: sim.time,
            steps: sim.steps,
        }
    }

    /// Takes the current state as the last good one (after a reset).
    pub fn accept(&mut self, sim: &Simulation) {
        self.x.copy_from_slice(&sim.state.x);
        self.v.copy_from_slice(&sim.state.v);
        self.time = sim.time;
        self.steps = sim.steps;
    }

    /// Checks the simulation's current state.
    pub fn check(&self, sim: &Simulation) -> Result<(), Divergence> {
        let limit2 = self.settings.max_speed * self.settings.max_speed;
        for (i, (x, v)) in sim.state.x.iter().zip(&sim.state.v).enumerate() {
            if !(x.iter().all(|c| c.is_finite()) && v.iter().all(|c| c.is_finite())) {
                return Err(Divergence::NonFinite { node: i });
            }
            let s2 = v.norm_squared();
            if s2 > limit2 {
                return Err(Divergence::TooFast {
                    node: i,
                    speed: s2.sqrt(),
                    limit: self.settings.max_speed,
                });
            }
        }
        if self.settings.check_inversion {
            if let Mesh::Tet(m) = &sim.mesh {
                let x = &sim.state.x;
                for (e, t) in m.tets.iter().enumerate() {
                    let rest = m.signed_volume(e);
                    let now = crate::mesh::tet_mesh_volume(x, *t);
                    if now * rest.signum() <= 0.0 {
                        return Err(Divergence::Inverted { element: e });
                    }
                }
            }
        }
        Ok(())
    }

    /// One step, checked: on divergence the state, time and step count go
    /// back to before it and the reason is returned.
    pub fn step(&mut self, sim: &mut Simulation) -> Result<StepReport, Divergence> {
        let r = sim.step();
        match self.check(sim) {
            Ok(()) => {
                self.accept(sim);
                Ok(r)
            }
            Err(d) => {
                self.roll_back(sim);
                Err(d)
            }
        }
    }

    /// Restores the last good state.
    pub fn roll_back(&self, sim: &mut Simulation) {
        sim.state.x.copy_from_slice(&self.x);
        sim.state.v.copy_from_slice(&self.v);
        sim.time = self.time;
        sim.steps = self.steps;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    /// Explicit Euler above its stability limit: it must blow up, and the
    /// guard must catch it in the step it happens and restore the state.
    #[test]
    fn catches_an_unstable_step_and_rolls_back_exactly() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/scenes");
        let text = std::fs::read_to_string(dir.join("tet_tensor_mass_468.toml"))
            .unwrap()
            .replace(
                "integrator = \"implicit-euler\"",
                "integrator = \"explicit-euler\"",
            )
            .replace("dt = 1e-3", "dt = 1e-4");
        let mut sim = crate::scene::build("guard-test", &text, &dir).unwrap();
        let mut guard = Guard::new(&sim, GuardSettings::default());
        let mut caught = None;
        for _ in 0..2000 {
            let before = (sim.state.x.clone(), sim.time, sim.steps);
            match guard.step(&mut sim) {
                Ok(_) => {}
                Err(d) => {
                    assert_eq!(sim.state.x, before.0, "rolled back exactly");
                    assert_eq!((sim.time, sim.steps), (before.1, before.2));
                    caught = Some(d);
                    break;
                }
            }
        }
        let d = caught.expect("explicit Euler at 10x its stable step diverges");
        assert!(sim.is_finite());
        // Caught by the speed bound or an inversion before any NaN: the
        // bound is what makes the check "within the step it happens".
        assert!(!matches!(d, Divergence::NonFinite { .. }), "{d}");
    }
}
