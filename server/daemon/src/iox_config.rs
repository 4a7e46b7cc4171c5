//! iceoryx2's configuration at the server's start: settled quietly by the
//! client library's [`vesselsim_clients::iox_config`] (one implementation
//! for the server, the tools and the Python package), and said in the
//! server's log.

use vesselsim_clients::iox_config::{settle as settle_quietly, IoxConfig};

/// Loads iceoryx2's global configuration and logs which one it is.
pub fn settle() {
    match settle_quietly() {
        IoxConfig::File(path) => tracing::info!(
            "shared memory: iceoryx2's configuration from {}",
            path.display()
        ),
        IoxConfig::Unreadable(path, why) => tracing::warn!(
            "{}: iceoryx2 cannot read it ({why}); it runs on its defaults",
            path.display()
        ),
        IoxConfig::Defaults => tracing::debug!(
            "shared memory: iceoryx2 runs on its defaults (no config/iceoryx2.toml, \
             ~/.config/iceoryx2/iceoryx2.toml or /etc/iceoryx2/iceoryx2.toml)"
        ),
    }
}
