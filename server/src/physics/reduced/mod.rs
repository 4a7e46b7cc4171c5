//! A fine mesh's accuracy at a coarse mesh's cost: a reduced model of a
//! fine model (P1 or P2 tetrahedra) — its lowest vibration modes plus the
//! static response to each of the scene's loads ([`ritz::RitzBasis`]) —
//! stepped by the same implicit Euler in those coordinates
//! ([`modal_euler::ModalEuler`]) and shown on a coarse mesh whose nodes
//! it moves. Built offline once per scene content and kept by a
//! [`store::ReducedStore`] (on disk: `vesselsim_io::cache`); `vesseld
//! reduce --scene S` does it with a progress bar.
//!
//! Two kinds: the reduced linear model (`fem-linear`, `tensor-mass`),
//! and the reduced St Venant–Kirchhoff model (`fem-stvk`), whose basis
//! gains the modal derivatives of its lowest modes and loads and whose
//! energy is the fine StVK's projected exactly ([`stvk`]): large
//! rotations and membrane stiffening, at `O(r⁴)` a step.
//!
//! Limits, by construction: loads are dead loads at rest; the linear kind
//! has small displacements and rotations only; the StVK kind rotates and
//! stiffens only as far as its derivatives' second-order shapes carry
//! (a tube that buckles or kinks is outside it), and StVK itself softens
//! under strong compression; the contact's local dent is only what the
//! basis carries plus the linear residual compliance at the touchable
//! nodes (see BENCHMARKS.md, *Reduced model*).

pub mod modal_euler;
pub mod ritz;
pub mod snapshots;
pub mod store;
pub mod stvk;

pub use modal_euler::{ModalEuler, ModalModel};
