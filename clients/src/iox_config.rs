//! iceoryx2's configuration, settled before the first shared-memory port
//! of a process (the server's, a client's, the Python package's).
//! iceoryx2 looks for `config/iceoryx2.toml` (relative to the working
//! directory), then `~/.config/iceoryx2/iceoryx2.toml`, then
//! `/etc/iceoryx2/iceoryx2.toml`; finding none (the usual case, and no
//! fault of the user's) it printed a warning on the console in its own
//! format, the first line a newcomer saw. Its defaults are what vesselsim
//! runs on, so it is asked here with its console at errors only; the
//! caller says which configuration it uses in its own voice (the server's
//! log, a tool's stderr). Afterwards iceoryx2's console shows warnings.

use iceoryx2::prelude::{set_log_level, Config, FilePath, LogLevel, SemanticString};
use std::os::unix::ffi::OsStrExt;
use std::path::PathBuf;
use std::sync::OnceLock;

/// Which configuration iceoryx2 runs on.
#[derive(Debug, Clone, PartialEq)]
pub enum IoxConfig {
    /// Its defaults: no file where it looks.
    Defaults,
    /// The file it read.
    File(PathBuf),
    /// A file it found and cannot read, and why; it runs on its defaults.
    Unreadable(PathBuf, String),
}

/// Where iceoryx2 looks, in its order.
fn candidates() -> Vec<PathBuf> {
    let mut paths = vec![PathBuf::from("config/iceoryx2.toml")];
    if let Some(home) = std::env::var_os("HOME") {
        paths.push(PathBuf::from(home).join(".config/iceoryx2/iceoryx2.toml"));
    }
    paths.push(PathBuf::from("/etc/iceoryx2/iceoryx2.toml"));
    paths
}

/// Loads iceoryx2's global configuration quietly, once per process, and
/// says which it is.
pub fn settle() -> &'static IoxConfig {
    static SETTLED: OnceLock<IoxConfig> = OnceLock::new();
    SETTLED.get_or_init(|| {
        set_log_level(LogLevel::Error);
        let found = match candidates().into_iter().find(|p| p.is_file()) {
            None => IoxConfig::Defaults,
            Some(path) => {
                let read = FilePath::new(path.as_os_str().as_bytes())
                    .map_err(|e| format!("{e:?}"))
                    .and_then(|p| Config::from_file(&p).map_err(|e| format!("{e:?}")));
                match read {
                    Ok(_) => IoxConfig::File(path),
                    Err(e) => IoxConfig::Unreadable(path, e),
                }
            }
        };
        let _ = Config::global_config();
        set_log_level(LogLevel::Warn);
        found
    })
}
