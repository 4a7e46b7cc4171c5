//! vesselsim-io: every file vesselsim reads or writes, and where.
//!
//! - [`mesh`]: readers of Gmsh, VTK (legacy and XML), STL and OBJ, writers
//!   of `.vtu`/`.pvd` series and Gmsh 4.1 (a grown wall);
//! - [`trace`]: the CSV format of recorded tool trajectories;
//! - [`joint_trace`]: the CSV of a recorded push-and-turn at a robot's
//!   instrument joints;
//! - [`waveform`]: the CSV of a load's `t, factor` samples;
//! - [`scene`] (feature `engine`): a scene read from its file, the files it
//!   names read beside it ([`scene::SceneDir`], the engine's
//!   `SceneFiles`);
//! - [`cache`] (feature `engine`): the reduced models on disk, their format,
//!   folder and bound.
//!
//! The engine (`vesselsim`) opens no file: what it needs comes through
//! here. Without `engine` this crate builds on `vesselsim-core` alone, with
//! no solver, for clients that read a trace or write a mesh.

// `!(x > 0.0)` is deliberate in input checks: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

#[cfg(feature = "engine")]
pub mod cache;
pub mod joint_trace;
pub mod mesh;
#[cfg(feature = "engine")]
pub mod scene;
pub mod trace;
pub mod waveform;

#[cfg(feature = "engine")]
pub use scene::{load_fine_shadow, load_scene, load_scene_with_progress, SceneDir};
