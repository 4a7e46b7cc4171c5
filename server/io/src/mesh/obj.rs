//! Wavefront OBJ reader: `v` lines are the nodes (in file order, one index
//! space for the whole file, so all groups/objects share one [`TriMesh`]);
//! `f` lines are faces (`i`, `i/t`, `i//n`, `i/t/n`; negative indices count
//! back from the last vertex defined), split into triangles by a fan from
//! their first vertex. Everything else (normals, texture coordinates,
//! groups, materials, lines, points) is ignored; a trailing `\` continues a
//! line.
//!
//! Hand-written rather than through `tobj`: tobj rejects `usemtl<TAB>name`
//! (as in BeamAdapter's phantom.obj), splits vertices by normal/texture
//! index in single-index mode, re-indexes vertices per model, and cannot say
//! which line is wrong.
//!
//! [`TriMesh`]: vesselsim_core::mesh::TriMesh

use super::{Cells, Scanner};
use std::path::Path;
use vesselsim_core::mesh::{Mesh, MeshError};
use vesselsim_core::Vec3;

/// Reads an OBJ file into a triangle mesh.
pub fn read_obj(path: &Path) -> Result<Mesh, MeshError> {
    let data = super::read_bytes(path)?;
    parse_obj(&data, path)
}

/// Parses the bytes of an OBJ file; `path` is used in errors.
pub fn parse_obj(data: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    let mut s = Scanner::new(data, path);
    let mut nodes: Vec<Vec3> = Vec::new();
    let mut cells = Cells::default();
    // (face number, line, indices) checked once all vertices are known.
    let mut faces: Vec<(usize, usize, Vec<i64>)> = Vec::new();
    let mut line_no = 0usize;
    let mut joined = String::new();
    while let Some((raw, _)) = s.line() {
        line_no += 1;
        let start_line = line_no;
        joined.clear();
        joined.push_str(raw);
        while joined.ends_with('\\') {
            joined.pop();
            joined.push(' ');
            match s.line() {
                Some((more, _)) => {
                    line_no += 1;
                    joined.push_str(more);
                }
                None => break,
            }
        }
        let content = joined.split('#').next().unwrap_or("");
        let mut tok = content.split_whitespace();
        match tok.next() {
            Some("v") => {
                let mut p = [0f64; 3];
                for (c, v) in p.iter_mut().enumerate() {
                    let t = tok.next().ok_or_else(|| {
                        s.err_line(
                            start_line,
                            format!("vertex {} has {c} coordinates, expected 3", nodes.len() + 1),
                        )
                    })?;
                    *v = t.parse().map_err(|_| {
                        s.err_line(
                            start_line,
                            format!("vertex {}: bad coordinate '{t}'", nodes.len() + 1),
                        )
                    })?;
                }
                nodes.push(Vec3::new(p[0], p[1], p[2]));
            }
            Some("f") => {
                let face = faces.len();
                let mut idx = Vec::with_capacity(4);
                for item in tok {
                    let first = item.split('/').next().unwrap_or("");
                    let i: i64 = first.parse().map_err(|_| {
                        s.err_line(
                            start_line,
                            format!("face {face}: bad vertex reference '{item}'"),
                        )
                    })?;
                    let resolved = if i < 0 { nodes.len() as i64 + 1 + i } else { i };
                    if i == 0 || resolved < 1 {
                        return Err(s.err_line(
                            start_line,
                            format!(
                                "face {face}: vertex reference {i} is out of range ({} vertices defined so far; OBJ indices start at 1)",
                                nodes.len()
                            ),
                        ));
                    }
                    idx.push(resolved);
                }
                if idx.len() < 3 {
                    return Err(s.err_line(
                        start_line,
                        format!(
                            "face {face} has {} vertices, expected at least 3",
                            idx.len()
                        ),
                    ));
                }
                faces.push((face, start_line, idx));
            }
            Some("l") => cells.ignore("OBJ line"),
            Some("p") => cells.ignore("OBJ point"),
            _ => {}
        }
    }
    let n = nodes.len();
    let mut poly = Vec::new();
    for (face, line, idx) in faces {
        poly.clear();
        for i in idx {
            // 1 ≤ i here; check against the final vertex count.
            let k = usize::try_from(i - 1).ok().filter(|&k| k < n).ok_or_else(|| {
                s.err_line(
                    line,
                    format!("face {face} refers to vertex {i}, but the file defines only {n} vertices"),
                )
            })?;
            poly.push(k);
        }
        cells.push_polygon(&poly);
    }
    cells.finish(path, nodes)
}
