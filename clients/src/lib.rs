//! Client library and tools for vesseld: master console, haptic loop,
//! renderer and recorder. Speaks only the wire defined in `vesselsim-proto`.

pub use vesselsim_proto as proto;
