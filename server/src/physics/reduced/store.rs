//! Where a reduced model is kept between builds: the scene builder asks a
//! [`ReducedStore`] for the model of a key (the SHA-256 of what the model
//! depends on, [`key`]) before paying the offline stage, and hands it the
//! model it built. The engine keeps nothing itself: `vesselsim_io::cache`
//! is the store on disk; [`NoStore`] keeps nothing (every build computes).

use super::ModalModel;
use sha2::{Digest, Sha256};

/// Why a kept model was not used.
#[derive(Debug, Clone, PartialEq)]
pub enum Refused {
    /// There is none (never built, or evicted).
    Missing,
    /// There is one, but it cannot be used: the reason, for the log.
    Unusable(String),
}

/// A place that keeps reduced models by key.
pub trait ReducedStore {
    /// The format and algorithm version: part of every key, so a change
    /// of either builds anew.
    fn version(&self) -> &[u8];
    /// How the entry of `key` is named in notes (a path).
    fn location(&self, key: &str) -> String;
    /// Held while the model of `key` is built, so that another build of
    /// the same scene (another test, another server) waits and reads it
    /// back; `None` when the store cannot share (the model is then built
    /// unshared).
    fn lock(&self, key: &str) -> Option<Box<dyn std::any::Any>>;
    /// The model kept under `key`, if it reads back whole.
    fn read(&self, key: &str) -> Result<ModalModel, Refused>;
    /// Keeps `model` under `key`; the error says why it could not.
    fn write(&self, key: &str, model: &ModalModel) -> Result<(), String>;
    /// Frees room after a write (never `keep`); names what it removed.
    fn evict(&self, keep: &str) -> Vec<String>;
}

/// Keeps nothing: every build of a reduced scene pays the offline stage.
pub struct NoStore;

impl ReducedStore for NoStore {
    fn version(&self) -> &[u8] {
        b"none"
    }
    fn location(&self, _key: &str) -> String {
        "nowhere (no store)".into()
    }
    fn lock(&self, _key: &str) -> Option<Box<dyn std::any::Any>> {
        None
    }
    fn read(&self, _key: &str) -> Result<ModalModel, Refused> {
        Err(Refused::Missing)
    }
    fn write(&self, _key: &str, _model: &ModalModel) -> Result<(), String> {
        Err("this build has no store".into())
    }
    fn evict(&self, _keep: &str) -> Vec<String> {
        Vec::new()
    }
}

/// The key of a model built from `parts` (text and data it depends on).
pub fn key(parts: &[&[u8]]) -> String {
    let mut h = Sha256::new();
    for p in parts {
        h.update((p.len() as u64).to_le_bytes());
        h.update(p);
    }
    h.finalize()
        .iter()
        .take(16)
        .map(|b| format!("{b:02x}"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::key;

    #[test]
    fn parts_are_framed_so_moving_a_boundary_changes_the_key() {
        assert_ne!(key(&[b"a", b"bc"]), key(&[b"ab", b"c"]));
        assert_eq!(key(&[b"a", b"bc"]), key(&[b"a", b"bc"]));
    }
}
