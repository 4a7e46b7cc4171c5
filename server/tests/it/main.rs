//! The engine's integration tests, one module per behaviour, linked into
//! one test binary: the engine is linked once, not once per file.
//! (`no_alloc` stays a binary of its own: its counting allocator is
//! process-wide.)

mod accuracy;
mod accuracy_ladder;
mod anatomy;
mod common;
mod contact;
mod dynamics;
mod error_estimate;
mod forcefields;
mod forcefields_ladder;
mod fuzz_parsers;
mod instrument_concentric;
mod instrument_contact;
mod instrument_deployment;
mod instrument_in_vessel;
mod instrument_rod;
mod instrument_stability;
mod lumen_pressure;
mod mesh_io;
mod named_groups;
mod physiological_pressure;
mod quadratic;
mod reduced;
mod reduced_cache;
mod reduced_stvk;
mod scene;
mod schedule;
mod stability;
mod traction;
mod viscoelastic;
mod wall;
mod wall_properties;
