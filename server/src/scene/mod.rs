//! Scenes: the TOML schema ([`config`]), node selections ([`select`]) and
//! the builder ([`build`]) that turns a scene into a [`crate::sim::Simulation`],
//! building only what the scene names, and the files a scene names as
//! the builder receives them ([`files`]).
//!
//! Units: `[mesh] unit` (m, cm or mm) applies to the mesh's coordinates
//! (file or generator) and to the geometry of selections (boxes, spheres,
//! cylinders), which are written in the mesh's unit. Everything else is SI:
//! pascals, kg/m³, newtons, seconds, and the membrane `thickness` in metres.

pub mod build;
pub mod check;
pub mod config;
pub mod files;
pub mod instrument_check;
pub mod select;

pub use build::{build, SceneError};
pub use config::SceneConfig;
pub use files::{NoFiles, SceneFiles};
