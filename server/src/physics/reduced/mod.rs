//! A fine mesh's accuracy at a coarse mesh's cost: a reduced model of a
//! fine linear model (P1 or P2 tetrahedra) — its lowest vibration modes
//! plus the static response to each of the scene's loads
//! ([`ritz::RitzBasis`]) — stepped by the same implicit Euler in those
//! coordinates ([`modal_euler::ModalEuler`]) and shown on a coarse mesh
//! whose nodes it moves. Built offline once per scene content
//! ([`cache`]); `vesseld reduce --scene S` does it with a progress bar.
//!
//! Limits, by construction: linear (small displacements and rotations:
//! no corotation or modal warping yet); loads are dead loads at rest; the
//! contact's local dent is only what the modes and the static
//! corrections can carry (see BENCHMARKS.md, *Reduced model*).

pub mod cache;
pub mod modal_euler;
pub mod ritz;

pub use modal_euler::{ModalEuler, ModalModel};
