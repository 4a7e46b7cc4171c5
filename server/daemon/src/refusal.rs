//! What a refused command comes to, whatever refused it (the command
//! path's checks, the one-master rule, a transport's framing): the code and
//! text the caller is told and the log says. Its own module so that who
//! holds the tool ([`crate::control`]) can refuse without depending on the
//! path that checks commands.

use vesselsim_proto::messages::ErrorCode;

/// A command refused, and why: what the caller is told and the log says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    pub seq: Option<u64>,
    pub code: ErrorCode,
    pub message: String,
}
