//! Client library and tools for vesseld: the haptic device loop (so far),
//! then master console, renderer and recorder. Speaks the wire defined in
//! `vesselsim-proto`; reads recorded traces with the engine's reader.
//! The modules marked engine need the `engine` feature (on by default):
//! without it the crate has no solver in its build, for a client that
//! only connects (the Python package).
//!
//! - [`cli`]: what the tools' command lines share;
//! - [`connection`]: one client API over TCP and shared memory, by URL;
//! - [`console`]: the master console's trace replay (`vessel-console`, engine);
//! - [`haptic`]: the multirate force renderer and its device configuration;
//! - [`haptic_loop`]: the device loop over shared memory (`vessel-haptic`);
//! - [`view`]: the renderer client's .vtu/.pvd series and PNG snapshots
//!   (`vessel-view`, engine);
//! - [`record`]: the session recorder (a recording TCP proxy) and its
//!   replay (`vessel-record`);
//! - [`session`]: deterministic replay of a server session recording
//!   (`vesseld serve --record`, `vessel-record replay`, engine);
//! - [`davinci`]: the converter of the real da Vinci recording to a trace
//!   (`vessel-trace`, engine).

// `!(x > 0.0)` is deliberate in input checks: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cli;
pub mod connection;
#[cfg(feature = "engine")]
pub mod console;
#[cfg(feature = "engine")]
pub mod davinci;
pub mod haptic;
pub mod haptic_loop;
pub mod iox_config;
pub mod record;
#[cfg(feature = "engine")]
pub mod session;
#[cfg(feature = "engine")]
pub mod view;

pub use vesselsim_proto as proto;
