//! vesselsim-core: what the engine simulates and is driven by, as data,
//! with no solver and no file access — so a client that reads a trace or
//! writes a mesh (and the readers in `vesselsim-io`) need not build the
//! engine's linear algebra.
//!
//! - [`mesh`]: tetrahedral and triangular meshes, their topology, the tube
//!   generator, validation, and the wall grown from a lumen surface;
//! - [`trace`]: a recorded tool trajectory and its interpolation;
//! - [`joint_trace`]: a recorded push-and-turn of instruments at the
//!   robot's joints;
//! - [`waveform`]: a load's value in time (samples or the cardiac pulse).
//!
//! Everything inside is `f64`; the engine (`vesselsim`) re-exports these
//! modules under the same names.

// Numerical kernels index several parallel arrays by node or corner; an
// index loop says that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate in input checks: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod joint_trace;
pub mod mesh;
pub mod trace;
pub mod waveform;

/// The engine's floating-point precision. Physics is f64 throughout.
pub type Real = f64;
/// A point or vector in 3D.
pub type Vec3 = nalgebra::Vector3<Real>;
/// A 3×3 block (a tensor of the tensor-mass model, a stiffness block).
pub type Mat3 = nalgebra::Matrix3<Real>;
