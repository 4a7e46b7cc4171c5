//! Client library and tools for vesseld: the haptic device loop (so far),
//! then master console, renderer and recorder. Speaks the wire defined in
//! `vesselsim-proto`; reads recorded traces and writes meshes with
//! `vesselsim-io`. No solver is in its build, except for [`session`]'s
//! replay (feature `replay`): it re-runs the engine tick by tick.
//!
//! - [`cli`]: what the tools' command lines share;
//! - [`connection`]: one client API over TCP and shared memory, by URL;
//! - [`console`]: the master console's trace replay (`vessel-console`);
//! - [`joint_console`]: a robot console's push-and-turn replay at the
//!   instruments' joints (`vessel-console --joint-trace`);
//! - [`haptic`]: the multirate force renderer and its device configuration;
//! - [`haptic_loop`]: the device loop over shared memory (`vessel-haptic`);
//! - [`view`]: the renderer client's .vtu/.pvd series and PNG snapshots
//!   (`vessel-view`);
//! - [`record`]: the session recorder (a recording TCP proxy) and its
//!   replay (`vessel-record`);
//! - [`session`]: deterministic replay of a server session recording
//!   (`vesseld serve --record`, `vessel-record replay`, feature `replay`);
//! - [`davinci`]: the converter of the real da Vinci recording to a trace
//!   (`vessel-trace`).

// `!(x > 0.0)` is deliberate in input checks: it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod cli;
pub mod connection;
pub mod console;
pub mod davinci;
pub mod haptic;
pub mod haptic_loop;
pub mod iox_config;
pub mod joint_console;
pub mod record;
#[cfg(feature = "replay")]
pub mod session;
pub mod view;

pub use vesselsim_proto as proto;
