//! The vesseld wire: what travels between the daemon and its clients.
//!
//! - [`messages`]: the handshake, the commands (named after CRTK:
//!   `servo_cp`, `servo_cf`, …) and the outputs (displacement frames,
//!   contact samples, state, statistics, errors);
//! - [`codec`]: TCP framing (u32 little-endian length, bincode 2 body) —
//!   the only module that names bincode;
//! - [`session`]: the session recording `vesseld serve --record` writes
//!   (length-framed, checksummed records; torn tails detected);
//! - [`shm`]: the shared-memory payloads (`#[repr(C)]`, zero-copy) and the
//!   iceoryx2 service names, in one place;
//! - [`bridge`]: the Zenoh bridge's key expressions and its binary
//!   payloads (the shared-memory layouts, little-endian), and ROS 2's
//!   `WrenchStamped` in CDR;
//! - [`browser`]: the browser viewer's binary display frame;
//! - [`layout`]: every fixed-size frame's byte layout as data, the one
//!   description the encoders, the `#[repr(C)]` types and PROTOCOL.md are
//!   held to.
//!
//! This crate never holds simulation code and never names engine types:
//! the server translates between the two. See `proto/PROTOCOL.md`.

pub mod bridge;
pub mod browser;
pub mod codec;
pub mod layout;
pub mod messages;
pub mod session;
pub mod shm;

/// Magic bytes that open every TCP handshake ("VSIM").
pub const MAGIC: [u8; 4] = *b"VSIM";

/// Protocol version carried in the handshake; bumped on any wire change.
pub const PROTOCOL_VERSION: u16 = 7;
