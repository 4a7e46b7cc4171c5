//! iceoryx2's configuration, settled before the first shared-memory port.
//! iceoryx2 looks for `config/iceoryx2.toml` (relative to the working
//! directory), then `~/.config/iceoryx2/iceoryx2.toml`, then
//! `/etc/iceoryx2/iceoryx2.toml`; finding none (the usual case, and no
//! fault of the user's) it printed a warning on the console in its own
//! format, the first line a newcomer saw. Its defaults are what vesseld
//! runs on, so it is asked here with its console at errors only, and our
//! log says which configuration it uses; a file it cannot read is our
//! warning, naming the file. Afterwards its console shows warnings again.

use iceoryx2::prelude::{set_log_level, Config, FilePath, LogLevel, SemanticString};
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;

/// Where iceoryx2 looks, in its order.
fn candidates() -> Vec<PathBuf> {
    let mut paths = vec![PathBuf::from("config/iceoryx2.toml")];
    if let Some(home) = std::env::var_os("HOME") {
        paths.push(PathBuf::from(home).join(".config/iceoryx2/iceoryx2.toml"));
    }
    paths.push(PathBuf::from("/etc/iceoryx2/iceoryx2.toml"));
    paths
}

/// Loads iceoryx2's global configuration quietly and logs which one it is.
pub fn settle() {
    set_log_level(LogLevel::Error);
    match candidates().into_iter().find(|p| p.is_file()) {
        Some(path) => {
            let read = FilePath::new(path.as_os_str().as_bytes())
                .map_err(|e| format!("{e:?}"))
                .and_then(|p| Config::from_file(&p).map_err(|e| format!("{e:?}")));
            match read {
                Ok(_) => tracing::info!(
                    "shared memory: iceoryx2's configuration from {}",
                    path.display()
                ),
                Err(e) => tracing::warn!(
                    "{}: iceoryx2 cannot read it ({e}); it runs on its defaults",
                    path.display()
                ),
            }
        }
        None => tracing::debug!(
            "shared memory: iceoryx2 runs on its defaults (no config/iceoryx2.toml, \
             ~/.config/iceoryx2/iceoryx2.toml or /etc/iceoryx2/iceoryx2.toml)"
        ),
    }
    let _ = Config::global_config();
    set_log_level(LogLevel::Warn);
}
