//! End-to-end tests of vesselsim live beside this file, one file per
//! behaviour. Helpers shared by them live here.

use std::path::PathBuf;

/// The workspace root, so tests can find `config/` from any working directory.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ has a parent")
        .to_path_buf()
}
