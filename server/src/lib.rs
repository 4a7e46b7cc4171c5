//! vesselsim: the vessel-wall deformation engine behind `vesseld`.
//!
//! Modules are named for the physics, as in rapier:
//! - [`mesh`]: tetrahedral and triangular meshes, their topology, generators
//!   and validation (`vesselsim-core`'s, re-exported);
//! - [`physics`]: materials, mass, force fields, sparse linear algebra,
//!   penalty contact response and time integrators;
//! - [`instrument`]: guidewires and catheters as Cosserat rods, built
//!   from their datasheets, and their implicit step;
//! - [`collision`]: the tool, collision surfaces, barycentric mappings
//!   (collision and visual models), bounding-volume tree, narrow phase;
//! - [`scene`]: the TOML scene schema, node selections and the builder that
//!   turns a scene into a [`sim::Simulation`];
//! - [`sim`]: the simulation state and its `step()`, the one entry point of
//!   the engine;
//! - [`batch`]: the as-fast-as-possible batch runner behind `vesseld run`;
//! - [`estimate`]: a reduced model's error, checked while it runs
//!   against the fine model it approximates;
//! - [`guard`]: divergence detection within the step and rollback;
//! - [`tick`]: one tick of a served simulation (commands, guarded step,
//!   recovery), shared by the daemon's loop and session replay;
//! - [`stability`]: the stability grid at the extremes and its report;
//! - [`trace`]: recorded tool trajectories the batch runner replays
//!   (`vesselsim-core`'s, re-exported), and [`waveform`], loads in time.
//!
//! The engine knows nothing of networks, clocks, threads or files: it never
//! imports tokio or iceoryx2, opens no file and reads no environment
//! variable (the files a scene names come in through
//! [`scene::SceneFiles`]; `vesselsim-io` reads and writes them). Everything
//! inside is SI and `f64`.

// Numerical kernels index several parallel arrays by node or corner; an
// index loop says that more plainly than zipped iterators.
#![allow(clippy::needless_range_loop)]
// `!(x > 0.0)` is deliberate in input checks: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod batch;
pub mod collision;
pub mod estimate;
pub mod guard;
pub mod instrument;
pub mod limits;
pub mod physics;
pub mod scene;
pub mod sim;
pub mod stability;
pub mod tick;

pub use vesselsim_core::{joint_trace, mesh, trace, waveform};
pub use vesselsim_core::{Mat3, Real, Vec3};
