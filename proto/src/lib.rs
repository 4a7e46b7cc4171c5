//! The vesseld wire: what travels between the daemon and its clients.
//!
//! This crate holds messages, framing, protocol versions and the
//! shared-memory payload types. It never holds simulation code and never
//! names engine types: the server translates between the two.

/// Magic bytes that open every TCP handshake ("VSIM").
pub const MAGIC: [u8; 4] = *b"VSIM";

/// Protocol version carried in the handshake; bumped on any wire change.
pub const PROTOCOL_VERSION: u16 = 1;
