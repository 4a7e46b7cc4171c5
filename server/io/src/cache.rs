//! The reduced model on disk: one file per scene content, named by the
//! SHA-256 of what the model depends on — the coarse and fine meshes as
//! built (node positions, elements, named groups, data arrays), the fine
//! wall's properties on each element, the model, fixed sets, loads,
//! `[reduced]` settings and touchable nodes, and [`MAGIC`], the format and
//! algorithm version. A file that does not read back whole, whose
//! checksum does not match, or that does not fit the scene is refused
//! with its reason and rebuilt — never half-used.
//!
//! Where: `$VESSELSIM_CACHE_DIR`, else `$XDG_CACHE_HOME/vesselsim`, else
//! `$HOME/.cache/vesselsim`, else the system's temporary folder. The
//! folder is bounded ([`DEFAULT_MAX_BYTES`], or `$VESSELSIM_CACHE_MAX_MB`):
//! after each write the least recently used models are deleted until it
//! fits (a read counts as a use).
//!
//! Format (little-endian): the magic `VSRM0007` (3: quadratic meshes'
//! gravity became consistent; 5: modal derivatives and the projected
//! StVK; 6: one generalised load per load; 7: a SHA-256 trailer, block
//! solves in the offline stage), then `u64` rank, coarse
//! values, modes, corrections, modal derivatives, static snapshots, fine
//! nodes, touchable nodes `t`, whether a projected StVK follows (0 or 1),
//! loads `l`, then the `t` touchable node indices (`u64`), then as `f64`
//! the eigenvalues, the `l` generalised loads (`r` each), `Ψ`, the `3t × 3t`
//! residual compliance and, with StVK, its `T` (`r × p`), `Q` (`p × p`)
//! and `r × r` linear part (`p = r(r+1)/2`); last, the SHA-256 of every
//! byte before it. Bump the magic when what is computed changes (the
//! fingerprint test in `server/tests/it/reduced_cache.rs` fails until it
//! is): older files are then rebuilt.

use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use vesselsim::physics::reduced::store::{ReducedStore, Refused};
use vesselsim::physics::reduced::stvk::ReducedStvk;
use vesselsim::physics::reduced::ModalModel;
use vesselsim::Real;

/// The format and algorithm version (see the module's documentation).
pub const MAGIC: &[u8; 8] = b"VSRM0007";

/// The cache folder's default bound: a few of the largest shipped models
/// (the 17.6k-node P2 tool scene's is about 20 MB) and many small ones.
pub const DEFAULT_MAX_BYTES: u64 = 2 << 30;

/// The cache folder (see the module's documentation).
pub fn dir() -> PathBuf {
    let env = |k: &str| std::env::var_os(k).filter(|v| !v.is_empty());
    if let Some(d) = env("VESSELSIM_CACHE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = env("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("vesselsim");
    }
    if let Some(h) = env("HOME") {
        return PathBuf::from(h).join(".cache").join("vesselsim");
    }
    std::env::temp_dir().join("vesselsim")
}

/// The file of `key` in the folder `dir`.
pub fn path_for(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("reduced-{key}.bin"))
}

/// The cache on disk as the scene builder's store: a folder, bounded.
#[derive(Debug, Clone)]
pub struct CacheDir {
    pub dir: PathBuf,
    pub max_bytes: u64,
}

impl CacheDir {
    /// The folder and bound the environment names (see the module's
    /// documentation).
    pub fn from_env() -> Self {
        CacheDir {
            dir: dir(),
            max_bytes: max_bytes(),
        }
    }

    fn path(&self, key: &str) -> PathBuf {
        path_for(&self.dir, key)
    }
}

impl ReducedStore for CacheDir {
    fn version(&self) -> &[u8] {
        MAGIC
    }
    fn location(&self, key: &str) -> String {
        self.path(key).display().to_string()
    }
    fn lock(&self, key: &str) -> Option<Box<dyn std::any::Any>> {
        lock(&self.path(key)).map(|f| Box::new(f) as Box<dyn std::any::Any>)
    }
    fn read(&self, key: &str) -> Result<ModalModel, Refused> {
        read(&self.path(key))
    }
    fn write(&self, key: &str, model: &ModalModel) -> Result<(), String> {
        write(&self.path(key), model).map_err(|e| e.to_string())
    }
    fn evict(&self, keep: &str) -> Vec<String> {
        evict(&self.dir, self.max_bytes, &self.path(keep))
            .iter()
            .map(|p| p.display().to_string())
            .collect()
    }
}

/// An exclusive lock on the cache entry `path` (a `.lock` file beside it),
/// held until the guard is dropped, so that two processes building the
/// same model compute it once. `None` when the folder cannot be written:
/// the model is then built unshared, as without a cache.
pub fn lock(path: &Path) -> Option<std::fs::File> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).ok()?;
    }
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path.with_extension("lock"))
        .ok()?;
    file.lock().ok()?;
    Some(file)
}

/// The model kept under `path`, if it reads back whole and its checksum
/// matches; a hit marks the file as just used (for eviction).
pub fn read(path: &Path) -> Result<ModalModel, Refused> {
    let bytes = match std::fs::read(path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Err(Refused::Missing),
        Err(e) => return Err(Refused::Unusable(format!("unreadable ({e})"))),
    };
    let unusable = |why: &str| Refused::Unusable(why.to_string());
    let Some((body, sum)) = bytes.split_at_checked(bytes.len().saturating_sub(32)) else {
        return Err(unusable("shorter than its checksum"));
    };
    if bytes.len() < 40 || Sha256::digest(body).as_slice() != sum {
        let old = bytes.get(..8) != Some(MAGIC.as_slice());
        return Err(unusable(if old {
            "written by another version of vesselsim (format or algorithm changed)"
        } else {
            "its checksum does not match its contents (damaged or cut short)"
        }));
    }
    let model = decode(body).ok_or_else(|| {
        unusable("its checksum matches but its layout does not (a bug: please report it)")
    })?;
    touch(path);
    Ok(model)
}

/// Marks `path` as just used: its modification time is what eviction
/// orders by.
fn touch(path: &Path) {
    if let Ok(f) = std::fs::File::options().write(true).open(path) {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
}

/// The model in `bytes` (the file without its checksum).
fn decode(bytes: &[u8]) -> Option<ModalModel> {
    let (head, rest) = bytes.split_at_checked(8)?;
    if head != MAGIC {
        return None;
    }
    let mut words = rest
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")));
    let mut next = || words.next();
    let (rank, values, modes, corrections, derivatives, snapshots, fine_nodes, t, stvk) = (
        next()? as usize,
        next()? as usize,
        next()? as usize,
        next()? as usize,
        next()? as usize,
        next()? as usize,
        next()? as usize,
        next()? as usize,
        next()?,
    );
    let loads = next()? as usize;
    if stvk > 1 {
        return None;
    }
    let touchable: Vec<u32> = (0..t)
        .map(|_| next().and_then(|v| u32::try_from(v).ok()))
        .collect::<Option<_>>()?;
    let t3 = t.checked_mul(3)?;
    let p = rank.checked_mul(rank.checked_add(1)?)? / 2;
    let stvk_floats = if stvk == 1 {
        rank.checked_mul(p)?
            .checked_add(p.checked_mul(p)?)?
            .checked_add(rank.checked_mul(rank)?)?
    } else {
        0
    };
    let load_end = rank.checked_mul(loads.checked_add(1)?)?;
    let floats = load_end
        .checked_add(values)?
        .checked_add(t3.checked_mul(t3)?)?
        .checked_add(stvk_floats)?;
    let words = 10 + t;
    if rest.len() != 8 * (words.checked_add(floats)?) {
        return None;
    }
    let f: Vec<Real> = rest[8 * words..]
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    if f.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let coarse_end = load_end + values;
    let residual_end = coarse_end + t3 * t3;
    let stvk = (stvk == 1).then(|| {
        let (t_end, q_end) = (residual_end + rank * p, residual_end + rank * p + p * p);
        ReducedStvk {
            rank,
            coupling: f[residual_end..t_end].to_vec(),
            quartic: f[t_end..q_end].to_vec(),
            linear: f[q_end..].to_vec(),
        }
    });
    Some(ModalModel {
        eigenvalues: f[..rank].to_vec(),
        load: f[rank..load_end].to_vec(),
        coarse: f[load_end..coarse_end].to_vec(),
        modes,
        corrections,
        derivatives,
        snapshots,
        fine_nodes,
        touchable,
        residual: f[coarse_end..residual_end].to_vec(),
        stvk,
    })
}

/// Writes `model` under `path` (a temporary file renamed into place, so
/// a reader never sees half of it).
pub fn write(path: &Path, model: &ModalModel) -> std::io::Result<()> {
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d)?;
    }
    let mut out = Vec::with_capacity(8 * (6 + 2 * model.rank() + model.coarse.len()));
    out.extend_from_slice(MAGIC);
    for w in [
        model.rank(),
        model.coarse.len(),
        model.modes,
        model.corrections,
        model.derivatives,
        model.snapshots,
        model.fine_nodes,
        model.touchable.len(),
        usize::from(model.stvk.is_some()),
        model.load.len() / model.rank().max(1),
    ]
    .into_iter()
    .chain(model.touchable.iter().map(|&j| j as usize))
    {
        out.extend_from_slice(&(w as u64).to_le_bytes());
    }
    let empty = Vec::new();
    let (t, q, l) = match &model.stvk {
        Some(w) => (&w.coupling, &w.quartic, &w.linear),
        None => (&empty, &empty, &empty),
    };
    for v in model
        .eigenvalues
        .iter()
        .chain(&model.load)
        .chain(&model.coarse)
        .chain(&model.residual)
        .chain(t)
        .chain(q)
        .chain(l)
    {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let sum = Sha256::digest(&out);
    out.extend_from_slice(&sum);
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, out)?;
    std::fs::rename(&tmp, path)
}

/// The folder's bound in bytes: `$VESSELSIM_CACHE_MAX_MB` (MiB), else
/// [`DEFAULT_MAX_BYTES`].
pub fn max_bytes() -> u64 {
    std::env::var("VESSELSIM_CACHE_MAX_MB")
        .ok()
        .and_then(|v| v.trim().parse::<u64>().ok())
        .map_or(DEFAULT_MAX_BYTES, |mb| mb << 20)
}

/// Deletes the least recently used models in `dir` (never `keep`) until
/// what is left is at most `max` bytes; returns the files deleted.
pub fn evict(dir: &Path, max: u64, keep: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<(std::time::SystemTime, u64, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            name.starts_with("reduced-") && name.ends_with(".bin")
        })
        .filter_map(|p| {
            let m = p.metadata().ok()?;
            Some((m.modified().ok()?, m.len(), p))
        })
        .collect();
    let mut total: u64 = files.iter().map(|f| f.1).sum();
    files.sort_by_key(|f| f.0);
    let mut gone = Vec::new();
    for (_, len, p) in files {
        if total <= max {
            break;
        }
        if p == keep {
            continue;
        }
        if std::fs::remove_file(&p).is_ok() {
            let _ = std::fs::remove_file(p.with_extension("lock"));
            total -= len;
            gone.push(p);
        }
    }
    gone
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_model_reads_back_whole_and_a_truncated_file_is_refused() {
        let linear = ModalModel {
            eigenvalues: vec![1.0, 4.0],
            load: vec![0.5, -0.25, 2.0, 1.0],
            coarse: (0..12).map(|i| i as Real * 0.1).collect(),
            modes: 1,
            corrections: 1,
            fine_nodes: 99,
            touchable: vec![1],
            residual: (0..9).map(|i| i as Real * 1e-3).collect(),
            derivatives: 0,
            snapshots: 0,
            stvk: None,
        };
        let mut nonlinear = linear.clone();
        nonlinear.derivatives = 1;
        nonlinear.snapshots = 2;
        nonlinear.stvk = Some(ReducedStvk {
            rank: 2,
            coupling: (0..6).map(|i| i as Real).collect(),
            quartic: (0..9).map(|i| -(i as Real)).collect(),
            linear: vec![1.0, 0.0, 0.0, 4.0],
        });
        for m in [linear, nonlinear] {
            let p = std::env::temp_dir().join(format!("vsrm-test-{}.bin", std::process::id()));
            write(&p, &m).unwrap();
            assert_eq!(read(&p), Ok(m));
            let bytes = std::fs::read(&p).unwrap();
            // Cut short, one value flipped, or of an older format: each
            // refused with its reason, never decoded.
            std::fs::write(&p, &bytes[..bytes.len() - 8]).unwrap();
            assert!(matches!(read(&p), Err(Refused::Unusable(w)) if w.contains("checksum")));
            let mut flipped = bytes.clone();
            flipped[100] ^= 1;
            std::fs::write(&p, &flipped).unwrap();
            assert!(matches!(read(&p), Err(Refused::Unusable(w)) if w.contains("checksum")));
            let mut old = bytes.clone();
            old[..8].copy_from_slice(b"VSRM0006");
            std::fs::write(&p, &old).unwrap();
            assert!(matches!(read(&p), Err(Refused::Unusable(w)) if w.contains("another version")));
            std::fs::remove_file(&p).ok();
            assert_eq!(read(&p), Err(Refused::Missing));
        }
    }

    #[test]
    fn the_least_recently_used_models_are_evicted_first() {
        let dir = std::env::temp_dir().join(format!("vsrm-evict-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let t0 = std::time::SystemTime::now() - std::time::Duration::from_secs(100);
        let files: Vec<PathBuf> = (0..4)
            .map(|k| {
                let p = dir.join(format!("reduced-{k}.bin"));
                std::fs::write(&p, vec![0u8; 1000]).unwrap();
                let f = std::fs::File::options().write(true).open(&p).unwrap();
                f.set_modified(t0 + std::time::Duration::from_secs(k))
                    .unwrap();
                p
            })
            .collect();
        // Another file in the folder is not the cache's to delete.
        std::fs::write(dir.join("notes.txt"), vec![0u8; 5000]).unwrap();
        // The oldest (0) was used last: 1 and 2 go, 0 and 3 stay.
        touch(&files[0]);
        let gone = evict(&dir, 2000, &files[3]);
        assert_eq!(gone, vec![files[1].clone(), files[2].clone()]);
        assert!(files[0].exists() && files[3].exists() && dir.join("notes.txt").exists());
        // The model just written is kept even when it alone is over.
        let gone = evict(&dir, 0, &files[3]);
        assert_eq!(gone, vec![files[0].clone()]);
        assert!(files[3].exists());
        std::fs::remove_dir_all(&dir).ok();
    }
}
