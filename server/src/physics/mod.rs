//! The physics of the vessel wall: materials, lumped mass, force fields
//! (one file per model), block-sparse linear algebra, fixed-node
//! constraints, external loads, the penalty response of tool contacts and
//! time integrators.
//!
//! Everything here is SI and f64. Nothing here allocates in a step once
//! built: patterns, scratch vectors and element tables are made at build
//! time.

pub mod compliance;
pub mod constraint;
pub mod contact;
pub mod exact_contact;
pub mod forcefield;
pub mod integrate;
pub mod linalg;
pub mod load;
pub mod mass;
pub mod material;
pub mod per_element;
pub mod reduced;
pub mod schedule;
pub mod statics;
pub mod system;
pub mod traction;
