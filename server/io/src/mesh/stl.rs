//! STL reader (ASCII and binary). STL stores each triangle with its own
//! three vertex copies; they are welded into shared nodes by exact
//! coordinate equality (the bits of the f32 of a binary file, or of the
//! parsed f64 of an ASCII one, with −0 taken as +0), which is what STL
//! exporters produce for a shared vertex. No tolerance-based merging.
//!
//! Binary or ASCII is decided by size, not by the leading `solid` (many
//! binary exporters start their 80-byte header with "solid"): a file whose
//! length is exactly `84 + 50 × count` is binary. Hand-written rather than
//! through `stl_io`, which trusts the leading "solid " and gives no line
//! numbers.

use super::{capacity, Cells, Scanner};
use std::collections::HashMap;
use std::path::Path;
use vesselsim_core::mesh::{Mesh, MeshError};
use vesselsim_core::Vec3;

/// Reads an STL file, welding duplicate vertices.
pub fn read_stl(path: &Path) -> Result<Mesh, MeshError> {
    let data = super::read_bytes(path)?;
    parse_stl(&data, path)
}

/// Parses the bytes of an STL file; `path` is used in errors.
pub fn parse_stl(data: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    let count = data
        .get(80..84)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]) as usize);
    let exact_binary = count
        .is_some_and(|n| n.checked_mul(50).and_then(|b| b.checked_add(84)) == Some(data.len()));
    let starts_solid = {
        let t = data
            .iter()
            .position(|b| !b.is_ascii_whitespace())
            .unwrap_or(data.len());
        data[t..].starts_with(b"solid")
    };
    if exact_binary || !starts_solid {
        parse_binary(data, path, count)
    } else {
        parse_ascii(data, path)
    }
}

#[derive(Default)]
struct Welder {
    nodes: Vec<Vec3>,
    index: HashMap<[u64; 3], usize>,
}

impl Welder {
    fn add(&mut self, key: [u64; 3], p: Vec3) -> usize {
        let next = self.nodes.len();
        let i = *self.index.entry(key).or_insert(next);
        if i == next {
            self.nodes.push(p);
        }
        i
    }
}

fn parse_binary(data: &[u8], path: &Path, count: Option<usize>) -> Result<Mesh, MeshError> {
    let n = count.ok_or_else(|| {
        MeshError::parse(
            path,
            format!("file is {} bytes: too short for a binary STL (84-byte header) and not ASCII (does not start with 'solid')", data.len()),
        )
    })?;
    let need = n.saturating_mul(50).saturating_add(84);
    if data.len() < need {
        return Err(MeshError::parse(
            path,
            format!(
                "binary STL header announces {n} triangles ({need} bytes) but the file has {} bytes: truncated after triangle {}",
                data.len(),
                (data.len() - 84) / 50
            ),
        ));
    }
    let mut w = Welder::default();
    let mut cells = Cells::default();
    cells.tris.reserve(capacity(n, data.len() / 50));
    for t in 0..n {
        let rec = &data[84 + 50 * t..84 + 50 * (t + 1)];
        let mut tri = [0usize; 3];
        for (k, slot) in tri.iter_mut().enumerate() {
            let mut key = [0u64; 3];
            let mut p = [0f64; 3];
            for c in 0..3 {
                let o = 12 + 12 * k + 4 * c;
                let v = f32::from_le_bytes([rec[o], rec[o + 1], rec[o + 2], rec[o + 3]]) + 0.0;
                key[c] = v.to_bits() as u64;
                p[c] = v as f64;
            }
            *slot = w.add(key, Vec3::new(p[0], p[1], p[2]));
        }
        cells.push_tri(tri);
    }
    cells.finish(path, w.nodes)
}

fn parse_ascii(data: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    let mut s = Scanner::new(data, path);
    let mut w = Welder::default();
    let mut cells = Cells::default();
    // Vertices of the facet being read, and the line where it started.
    let mut facet: Option<(Vec<usize>, usize)> = None;
    let mut in_solid = false;
    let mut facets = 0usize;
    let mut line_no = 0usize;
    while let Some((line, _)) = s.line() {
        line_no += 1;
        let mut tok = line.split_whitespace();
        let Some(key) = tok.next() else { continue };
        match key {
            "solid" if !in_solid && facet.is_none() => in_solid = true,
            "endsolid" if in_solid && facet.is_none() => in_solid = false,
            "facet" if in_solid && facet.is_none() => {
                facet = Some((Vec::with_capacity(3), line_no))
            }
            "outer" | "endloop" if facet.is_some() => {}
            "vertex" if facet.is_some() => {
                let mut p = [0f64; 3];
                for (c, v) in p.iter_mut().enumerate() {
                    let t = tok.next().ok_or_else(|| {
                        s.err_line(
                            line_no,
                            format!("facet {facets}: vertex has {c} coordinates, expected 3"),
                        )
                    })?;
                    *v = t.parse::<f64>().map_err(|_| {
                        s.err_line(
                            line_no,
                            format!("facet {facets}: bad vertex coordinate '{t}'"),
                        )
                    })? + 0.0;
                }
                let idx = w.add(p.map(f64::to_bits), Vec3::new(p[0], p[1], p[2]));
                if let Some((f, _)) = facet.as_mut() {
                    f.push(idx);
                }
            }
            "endfacet" if facet.is_some() => {
                let (f, start) = facet.take().unwrap_or_default();
                if f.len() != 3 {
                    return Err(s.err_line(
                        start,
                        format!("facet {facets} has {} vertices, expected 3", f.len()),
                    ));
                }
                cells.push_tri([f[0], f[1], f[2]]);
                facets += 1;
            }
            _ => {
                let expected = match (&facet, in_solid) {
                    (Some(_), _) => "'outer loop', 'vertex', 'endloop' or 'endfacet'",
                    (None, true) => "'facet normal' or 'endsolid'",
                    (None, false) => "'solid'",
                };
                return Err(s.err_line(
                    line_no,
                    format!("expected {expected}, found '{}'", line.trim()),
                ));
            }
        }
    }
    if let Some((_, start)) = facet {
        return Err(s.err_line(
            line_no,
            format!("unexpected end of file: facet {facets} (from line {start}) has no 'endfacet'"),
        ));
    }
    if in_solid {
        return Err(s.err_line(line_no, "unexpected end of file: missing 'endsolid'"));
    }
    cells.finish(path, w.nodes)
}
