//! vesselsim: the vessel-wall deformation engine behind `vesseld`.
//!
//! Modules are named for the physics, as in rapier:
//! - [`mesh`]: tetrahedral and triangular meshes, their topology, generators,
//!   readers/writers and validation;
//! - [`physics`]: materials, mass, force fields, sparse linear algebra,
//!   penalty contact response and time integrators;
//! - [`collision`]: the tool, collision surfaces, barycentric mappings
//!   (collision and visual models), bounding-volume tree, narrow phase;
//! - [`scene`]: the TOML scene schema, node selections and the builder that
//!   turns a scene into a [`sim::Simulation`];
//! - [`sim`]: the simulation state and its `step()`, the one entry point of
//!   the engine;
//! - [`batch`]: the as-fast-as-possible batch runner behind `vesseld run`;
//! - [`guard`]: divergence detection within the step and rollback;
//! - [`tick`]: one tick of a served simulation (commands, guarded step,
//!   recovery), shared by the daemon's loop and session replay;
//! - [`stability`]: the stability grid at the extremes and its report;
//! - [`trace`]: recorded tool trajectories the batch runner replays.
//!
//! The engine knows nothing of networks, clocks or threads: it never imports
//! tokio or iceoryx2. Everything inside is SI and `f64`.

// Numerical kernels index several parallel arrays by node or corner; an
// index loop says that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate in input checks: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod batch;
pub mod collision;
pub mod guard;
pub mod limits;
pub mod mesh;
pub mod physics;
pub mod scene;
pub mod sim;
pub mod stability;
pub mod tick;
pub mod trace;

/// The engine's floating-point precision. Physics is f64 throughout.
pub type Real = f64;
/// A point or vector in 3D.
pub type Vec3 = nalgebra::Vector3<Real>;
/// A 3×3 block (a tensor of the tensor-mass model, a stiffness block).
pub type Mat3 = nalgebra::Matrix3<Real>;
