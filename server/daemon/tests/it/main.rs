//! `vesseld` end to end: the real binary over loopback TCP, shared memory,
//! OpenIGTLink, Zenoh, HTTP and real clients of other ecosystems, one
//! module per behaviour, linked into one test binary (the daemon and its
//! transports are linked once, not once per file). `load` stays a binary
//! of its own: it measures the server under load and must not share the
//! machine with other tests.

mod affinity;
mod browser;
mod cli;
mod command_path;
mod common;
mod contact;
mod error_estimate;
mod fault_force;
mod faults;
mod first_screen;
mod haptic;
mod igtl;
mod instrument;
mod lease;
mod mesh_wall;
mod python_client;
mod record;
mod recovery;
mod security;
mod session;
mod shm;
mod stop;
mod tcp;
mod view;
mod zenoh;
