//! The reduced model on disk: one file per scene content, named by the
//! SHA-256 of what the model depends on (the meshes, material, model,
//! fixed sets, loads and `[reduced]` settings, and the bytes of any mesh
//! file they name). A file that does not read back whole, or does not
//! fit the scene, is ignored and rebuilt — never half-used.
//!
//! Where: `$VESSELSIM_CACHE_DIR`, else `$XDG_CACHE_HOME/vesselsim`, else
//! `$HOME/.cache/vesselsim`, else the system's temporary folder.
//!
//! Format (little-endian): the magic `VSRM0006` (3: quadratic meshes'
//! gravity became consistent; 5: modal derivatives and the projected
//! StVK; 6: one generalised load per load), then `u64` rank, coarse
//! values, modes, corrections, modal derivatives, static snapshots, fine
//! nodes, touchable nodes `t`, whether a projected StVK follows (0 or 1),
//! loads `l`, then the `t` touchable node indices (`u64`), then as `f64`
//! the eigenvalues, the `l` generalised loads (`r` each), `Ψ`, the `3t × 3t`
//! residual compliance and, with StVK, its `T` (`r × p`), `Q` (`p × p`)
//! and `r × r` linear part (`p = r(r+1)/2`). Bump the magic when what is
//! computed changes: older files are then rebuilt.

use super::stvk::ReducedStvk;
use super::ModalModel;
use crate::Real;
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"VSRM0006";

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

/// The key of a model built from `parts` (text and file contents).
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

pub fn path_for(key: &str) -> PathBuf {
    dir().join(format!("reduced-{key}.bin"))
}

/// The model kept under `path`, if it reads back whole.
pub fn read(path: &Path) -> Option<ModalModel> {
    let bytes = std::fs::read(path).ok()?;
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
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
    std::fs::write(&tmp, out)?;
    std::fs::rename(&tmp, path)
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
            assert_eq!(read(&p), Some(m));
            let bytes = std::fs::read(&p).unwrap();
            std::fs::write(&p, &bytes[..bytes.len() - 8]).unwrap();
            assert_eq!(read(&p), None);
            std::fs::remove_file(&p).ok();
        }
        assert_ne!(key(&[b"a", b"bc"]), key(&[b"ab", b"c"]));
    }
}
