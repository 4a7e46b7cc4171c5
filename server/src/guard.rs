//! `Guard`: the one judge of whether a step may stand. Every
//! [`crate::sim::Simulation::step`] is checked by it before anything the
//! step computed is kept — whoever drives the simulation (`vesseld run`,
//! `sweep`, `stability`, the server's loop, session replay) — and a step
//! that fails is undone whole: positions, velocities, time, the tool's
//! pose and side memory and its contact sample go back to the last good
//! step (kept in buffers made at build time, so a checked step allocates
//! nothing).
//!
//! What fails a step:
//! - a position or velocity that is NaN or infinite;
//! - a node faster than a bound (a vessel wall does not move at metres per
//!   second; an unstable integration does, within a few steps, long before
//!   it overflows);
//! - an inverted tetrahedron (optional);
//! - a linear solve that did not produce a finite answer or ended with a
//!   residual larger than the right side it started from (CG "converging"
//!   on a non-finite system, or diverging);
//! - a contact sample that is not finite, or a penetration deeper than the
//!   tool is wide: no motion of the wall can push the tool that far into
//!   it, so the force is not a contact force any input can produce.
//!
//! What to do after a failure — halve the step, add damping, stop, end the
//! run — is the caller's policy (the real-time loop's `[recovery]`).

use crate::collision::ToolContact;
use crate::instrument::InstrumentError;
use crate::mesh::Mesh;
use crate::physics::integrate::StepReport;
use crate::physics::system::State;
use crate::{Real, Vec3};

/// A linear solve that ends with `‖r‖ > this · ‖b‖` made the step worse
/// than not solving at all: the system or the iteration diverged.
pub const MAX_RELATIVE_RESIDUAL: Real = 1.0;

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
    /// The linear solve's relative residual at exit (infinite: not finite).
    Solver { residual: Real },
    /// The tool's contact sample has a value that is not finite.
    NonFiniteContact,
    /// The tool is deeper in the wall than it is wide (m).
    ImplausibleContact { depth: Real, limit: Real },
    /// An instrument's step was refused.
    Instrument(InstrumentError),
}

impl Divergence {
    /// A word or two for a table cell.
    pub fn short(&self) -> &'static str {
        match self {
            Divergence::NonFinite { .. } => "non-finite",
            Divergence::TooFast { .. } => "too fast",
            Divergence::Inverted { .. } => "inverted",
            Divergence::Solver { .. } => "solve failed",
            Divergence::NonFiniteContact | Divergence::ImplausibleContact { .. } => "contact",
            Divergence::Instrument(_) => "instrument",
        }
    }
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
            Divergence::Solver { residual } if residual.is_finite() => write!(
                f,
                "the linear solve diverged (relative residual {residual:.3e} > {MAX_RELATIVE_RESIDUAL})"
            ),
            Divergence::Solver { .. } => {
                write!(f, "the linear solve met a non-finite system or residual")
            }
            Divergence::NonFiniteContact => write!(f, "non-finite contact force or stiffness"),
            Divergence::Instrument(e) => write!(f, "{e}"),
            Divergence::ImplausibleContact { depth, limit } => write!(
                f,
                "the tool is {:.3} mm deep in the wall, more than its width ({:.3} mm): \
                 not a contact force any motion can produce",
                depth * 1e3,
                limit * 1e3
            ),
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

/// The checks and the last good state's buffers.
#[derive(Debug, Clone)]
pub struct Guard {
    pub settings: GuardSettings,
    x: Vec<Vec3>,
    v: Vec<Vec3>,
}

impl Guard {
    pub fn new(state: &State, settings: GuardSettings) -> Self {
        Guard {
            settings,
            x: state.x.clone(),
            v: state.v.clone(),
        }
    }

    /// Keeps `state` as the one to go back to.
    pub fn save(&mut self, state: &State) {
        self.x.copy_from_slice(&state.x);
        self.v.copy_from_slice(&state.v);
    }

    /// Puts the saved state back.
    pub fn restore(&self, state: &mut State) {
        state.x.copy_from_slice(&self.x);
        state.v.copy_from_slice(&self.v);
    }

    /// Judges a finished step: its state, its solve and its contact sample.
    pub fn check(
        &self,
        mesh: &Mesh,
        state: &State,
        report: &StepReport,
        contact: Option<&ToolContact>,
    ) -> Result<(), Divergence> {
        self.check_state(mesh, state)?;
        if let Some(element) = report.inverted_element {
            return Err(Divergence::Inverted { element });
        }
        if !(report.worst_residual <= MAX_RELATIVE_RESIDUAL) {
            return Err(Divergence::Solver {
                residual: report.worst_residual,
            });
        }
        if let Some(tc) = contact {
            check_contact(tc)?;
        }
        Ok(())
    }

    fn check_state(&self, mesh: &Mesh, state: &State) -> Result<(), Divergence> {
        let limit2 = self.settings.max_speed * self.settings.max_speed;
        for (i, (x, v)) in state.x.iter().zip(&state.v).enumerate() {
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
            if let Mesh::Tet(m) = mesh {
                for (e, t) in m.tets.iter().enumerate() {
                    let rest = m.signed_volume(e);
                    let now = crate::mesh::tet_mesh_volume(&state.x, *t);
                    if now * rest.signum() <= 0.0 {
                        return Err(Divergence::Inverted { element: e });
                    }
                }
                if let Some(mids) = &m.mid_edges {
                    check_quadratic(&m.tets, mids, &state.x)?;
                }
            }
        }
        Ok(())
    }
}

/// A quadratic element can fold inside while its corners' tetrahedron
/// stands (a mid-edge node pushed across): every element's `det J` at its
/// quadrature points, where its energy is measured, must stay positive.
fn check_quadratic(tets: &[[usize; 4]], mids: &[[usize; 6]], x: &[Vec3]) -> Result<(), Divergence> {
    for (e, (c, m)) in tets.iter().zip(mids).enumerate() {
        let mut p = [Vec3::zeros(); 10];
        for a in 0..4 {
            p[a] = x[c[a]];
        }
        for a in 0..6 {
            p[4 + a] = x[m[a]];
        }
        if !(crate::mesh::tet10_shape::smallest_det_j(&p) > 0.0) {
            return Err(Divergence::Inverted { element: e });
        }
    }
    Ok(())
}

/// The contact sample is finite and its depth one a tool can have.
fn check_contact(tc: &ToolContact) -> Result<(), Divergence> {
    let s = &tc.sample;
    let finite = s.force.iter().all(|c| c.is_finite())
        && s.torque.iter().all(|c| c.is_finite())
        && s.point.iter().all(|c| c.is_finite())
        && s.stiffness.iter().all(|c| c.is_finite())
        && s.depth.is_finite();
    if !finite {
        return Err(Divergence::NonFiniteContact);
    }
    let limit = 2.0 * (tc.tool.radius + tc.surface.offset);
    if s.in_contact && s.depth > limit {
        return Err(Divergence::ImplausibleContact {
            depth: s.depth,
            limit,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    /// Explicit Euler above its stability limit: it must blow up, and the
    /// guard must catch it in the step it happens and restore the state.
    #[test]
    fn catches_an_unstable_step_and_rolls_back_exactly() {
        // The default scene (a generated mesh: no file to read).
        let text = include_str!("../../config/scenes/tet_tensor_mass_468.toml")
            .replace(
                "integrator = \"implicit-euler\"",
                "integrator = \"explicit-euler\"",
            )
            .replace("dt = 1e-3", "dt = 1e-4");
        let mut sim = crate::scene::build("guard-test", &text, &crate::scene::NoFiles).unwrap();
        let mut caught = None;
        for _ in 0..2000 {
            let before = (
                sim.state.x.clone(),
                sim.state.v.clone(),
                sim.time,
                sim.steps,
            );
            match sim.step() {
                Ok(_) => {}
                Err(d) => {
                    assert_eq!(sim.state.x, before.0, "positions rolled back exactly");
                    assert_eq!(sim.state.v, before.1, "velocities rolled back exactly");
                    assert_eq!((sim.time, sim.steps), (before.2, before.3));
                    caught = Some(d);
                    break;
                }
            }
        }
        let d = caught.expect("explicit Euler at 10x its stable step diverges");
        assert!(sim.is_finite());
        // Caught by the speed bound or an inversion before any NaN: the
        // bound is what makes the check "within the step it happens".
        assert!(!matches!(d, super::Divergence::NonFinite { .. }), "{d}");
    }

    /// A quadratic element whose mid-edge node is pushed past the far
    /// corner folds inside while its corners' tetrahedron stands: the
    /// guard refuses it by its quadrature points, naming it.
    #[test]
    fn a_quadratic_element_folded_inside_is_refused_though_its_corners_stand() {
        use crate::mesh::{Mesh, TetMesh};
        use crate::physics::integrate::StepReport;
        use crate::physics::system::State;
        use crate::Vec3;
        let corners = [Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()];
        let mut nodes = corners.to_vec();
        for [i, j] in crate::mesh::quadratic::MID_EDGES {
            nodes.push((corners[i] + corners[j]) * 0.5);
        }
        let element: [usize; 10] = std::array::from_fn(|a| a);
        let mesh = Mesh::Tet(TetMesh::quadratic(nodes.clone(), &[element]));
        let mut state = State {
            x: nodes.clone(),
            v: vec![Vec3::zeros(); 10],
        };
        let guard = super::Guard::new(&state, super::GuardSettings::default());
        let report = StepReport::default();
        assert_eq!(guard.check(&mesh, &state, &report, None), Ok(()));
        state.x[4] = Vec3::new(1.4, 0.0, 0.0);
        assert!(crate::mesh::tet_mesh_volume(&state.x, [0, 1, 2, 3]) > 0.0);
        assert_eq!(
            guard.check(&mesh, &state, &report, None),
            Err(super::Divergence::Inverted { element: 0 })
        );
        // And a field's tangent that could not be formed refuses the step.
        let faulted = StepReport {
            inverted_element: Some(0),
            ..StepReport::default()
        };
        state.x[4] = nodes[4];
        assert_eq!(
            guard.check(&mesh, &state, &faulted, None),
            Err(super::Divergence::Inverted { element: 0 })
        );
    }
}
