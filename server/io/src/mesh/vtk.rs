//! VTK readers: legacy `.vtk` (ASCII and big-endian binary, versions up to
//! 5.1, `UNSTRUCTURED_GRID` and `POLYDATA`) and XML `.vtu`
//! (`UnstructuredGrid`) / `.vtp` (`PolyData`) with `ascii`, `binary`
//! (base64) and `appended` (raw or base64) data arrays, uncompressed or
//! `vtkZLibDataCompressor`-compressed, `header_type` UInt32 or UInt64, any
//! number of pieces.
//!
//! Cell types read: 10 tetra; 5 triangle, 6 triangle strip, 7 polygon,
//! 8 pixel, 9 quad (split into triangles, see the parent module). Others
//! (vertices, lines, hexahedra, quadratic cells, …) are ignored.
//!
//! The VTK layer is ours rather than the `vtkio` crate's: vtkio 0.7.0-rc2
//! rejects `<AppendedData encoding="raw">` (SimVascular's files) and panics
//! on compressed empty arrays (VMTK's files). Beneath it, the XML is read
//! by quick-xml and base64 decoded by the base64 crate.

use super::{capacity, Cells, DataArray, FileArrays, Scanner};
use std::io::Read;
use std::path::Path;
use vesselsim_core::mesh::{Mesh, MeshError};
use vesselsim_core::Vec3;

// ======================================================================
// Cell handling shared by both flavours
// ======================================================================

/// Adds one VTK cell (type `ctype`, point ids `ids`, already checked
/// against the point count) to `cells`.
fn add_vtk_cell(cells: &mut Cells, ctype: i64, ids: &[usize], cell: usize) -> Result<(), String> {
    let need = |n: usize, name: &str| {
        if ids.len() == n {
            Ok(())
        } else {
            Err(format!(
                "cell {cell} (type {ctype}, {name}) has {} points, expected {n}",
                ids.len()
            ))
        }
    };
    match ctype {
        10 => {
            need(4, "tetra")?;
            cells.push_tet([ids[0], ids[1], ids[2], ids[3]]);
        }
        5 => {
            need(3, "triangle")?;
            cells.push_tri([ids[0], ids[1], ids[2]]);
        }
        6 => cells.push_strip(ids),
        7 => cells.push_polygon(ids),
        8 => {
            need(4, "pixel")?;
            cells.push_polygon(&[ids[0], ids[1], ids[3], ids[2]]);
        }
        9 => {
            need(4, "quad")?;
            cells.push_polygon(ids);
        }
        1 => cells.ignore("vertex"),
        2 => cells.ignore("poly-vertex"),
        3 => cells.ignore("line"),
        4 => cells.ignore("polyline"),
        11 => cells.ignore("voxel"),
        12 => cells.ignore("hexahedron"),
        13 => cells.ignore("wedge"),
        14 => cells.ignore("pyramid"),
        24 => {
            need(10, "quadratic tetra")?;
            let mut e = [0usize; 10];
            e.copy_from_slice(ids);
            cells.push_tet10(e);
        }
        _ => cells.ignore("other VTK cell"),
    }
    Ok(())
}

/// Converts raw point ids of cell `cell` to indices, checking the range.
fn point_ids(raw: &[i64], n_points: usize, base: usize, cell: usize) -> Result<Vec<usize>, String> {
    raw.iter()
        .map(|&v| {
            usize::try_from(v)
                .ok()
                .filter(|&i| i < n_points)
                .map(|i| i + base)
                .ok_or_else(|| {
                    format!(
                        "cell {cell} refers to point {v}, but there are only {n_points} points (valid 0..{})",
                        n_points.saturating_sub(1)
                    )
                })
        })
        .collect()
}

/// Splits connectivity by XML-style end offsets (optionally with a leading
/// 0) and calls `f(cell, ids)` for each cell.
fn for_each_cell(
    connectivity: &[i64],
    offsets: &[i64],
    n_cells: usize,
    mut f: impl FnMut(usize, &[i64]) -> Result<(), String>,
) -> Result<(), String> {
    let ends: &[i64] = if offsets.len() == n_cells + 1 && offsets.first() == Some(&0) {
        &offsets[1..]
    } else if offsets.len() == n_cells {
        offsets
    } else {
        return Err(format!(
            "offsets array has {} entries for {n_cells} cells",
            offsets.len()
        ));
    };
    let mut start = 0usize;
    for (c, &end) in ends.iter().enumerate() {
        let end_u = usize::try_from(end)
            .ok()
            .filter(|&e| e >= start && e <= connectivity.len())
            .ok_or_else(|| {
                format!(
                    "cell {c}: offset {end} is out of order or beyond the connectivity array (length {}, previous offset {start})",
                    connectivity.len()
                )
            })?;
        f(c, &connectivity[start..end_u])?;
        start = end_u;
    }
    Ok(())
}

// ======================================================================
// Legacy .vtk
// ======================================================================

/// Reads a legacy `.vtk` file (ASCII or binary).
pub fn read_legacy_vtk(path: &Path) -> Result<Mesh, MeshError> {
    let data = super::read_bytes(path)?;
    parse_legacy_vtk(&data, path)
}

struct Legacy<'a> {
    s: Scanner<'a>,
    binary: bool,
}

impl<'a> Legacy<'a> {
    fn err(&self, pos: usize, msg: impl std::fmt::Display) -> MeshError {
        if self.binary {
            // Line numbers stay meaningful for header lines of binary
            // files, but not past the first binary block: give both.
            self.s.err_byte(
                pos,
                format!("{msg} (near line {})", super::line_of(self.s.data, pos)),
            )
        } else {
            self.s.err_at(pos, msg)
        }
    }

    /// The next keyword line, split into tokens.
    fn header(&mut self) -> Option<(Vec<&'a str>, usize)> {
        let (l, at) = self.s.nonblank_line()?;
        Some((l.split_whitespace().collect(), at))
    }

    fn count(&self, tok: Option<&&str>, what: &str, at: usize) -> Result<usize, MeshError> {
        tok.and_then(|t| t.parse().ok()).ok_or_else(|| {
            self.err(
                at,
                format!("expected {what}, found {:?}", tok.copied().unwrap_or("")),
            )
        })
    }

    /// `n` numbers of legacy type `ty` as f64.
    fn floats(&mut self, n: usize, ty: &str, what: &str) -> Result<Vec<f64>, MeshError> {
        let mut out = Vec::with_capacity(capacity(n, self.s.data.len()));
        if !self.binary {
            for _ in 0..n {
                out.push(self.s.parse::<f64>(what)?);
            }
            return Ok(out);
        }
        let size = legacy_type_size(ty)
            .ok_or_else(|| self.err(self.s.pos, format!("unknown data type '{ty}' for {what}")))?;
        let bytes_needed = n
            .checked_mul(size)
            .ok_or_else(|| self.err(self.s.pos, format!("{what}: count {n} too large")))?;
        let bytes = self.s.bytes(bytes_needed, what)?;
        for c in bytes.chunks_exact(size) {
            out.push(be_value(c, ty).0);
        }
        Ok(out)
    }

    /// `n` integers of legacy type `ty`.
    fn ints(&mut self, n: usize, ty: &str, what: &str) -> Result<Vec<i64>, MeshError> {
        let mut out = Vec::with_capacity(capacity(n, self.s.data.len()));
        if !self.binary {
            for _ in 0..n {
                out.push(self.s.parse::<i64>(what)?);
            }
            return Ok(out);
        }
        let size = legacy_type_size(ty)
            .ok_or_else(|| self.err(self.s.pos, format!("unknown data type '{ty}' for {what}")))?;
        if ty.contains("float") || ty.contains("double") {
            return Err(self.err(
                self.s.pos,
                format!("{what}: expected an integer type, found '{ty}'"),
            ));
        }
        let bytes_needed = n
            .checked_mul(size)
            .ok_or_else(|| self.err(self.s.pos, format!("{what}: count {n} too large")))?;
        let bytes = self.s.bytes(bytes_needed, what)?;
        for c in bytes.chunks_exact(size) {
            out.push(be_value(c, ty).1);
        }
        Ok(out)
    }

    /// The `POINT_DATA` / `CELL_DATA` sections from header `h` to the end
    /// of the file: (point arrays, cell arrays in file-cell order).
    fn attributes(
        &mut self,
        mut h: Vec<&'a str>,
        mut at: usize,
    ) -> Result<(Vec<DataArray>, Vec<DataArray>), MeshError> {
        let (mut points, mut cells) = (Vec::new(), Vec::new());
        let mut section: Option<(bool, usize)> = None;
        loop {
            let key = h[0].to_ascii_uppercase();
            if key == "POINT_DATA" || key == "CELL_DATA" {
                let n = self.count(h.get(1), &format!("a count after {key}"), at)?;
                section = Some((key == "POINT_DATA", n));
            } else if key == "METADATA" {
                while let Some((l, _)) = self.s.line() {
                    if l.trim().is_empty() {
                        break;
                    }
                }
            } else {
                let Some((on_points, n)) = section else {
                    return Err(self.err(at, format!("{key} outside POINT_DATA or CELL_DATA")));
                };
                let arrays = self.attribute(&key, &h, at, n)?;
                if on_points {
                    points.extend(arrays);
                } else {
                    cells.extend(arrays);
                }
            }
            match self.header() {
                Some((next, next_at)) => (h, at) = (next, next_at),
                None => return Ok((points, cells)),
            }
        }
    }

    /// One attribute of `n` tuples, header `h` (`key` upper-cased).
    fn attribute(
        &mut self,
        key: &str,
        h: &[&str],
        at: usize,
        n: usize,
    ) -> Result<Vec<DataArray>, MeshError> {
        let name = |k: usize| h.get(k).copied().unwrap_or("").to_string();
        let (components, ty) = match key {
            "SCALARS" => {
                let c = match h.get(3) {
                    Some(t) => self.count(Some(t), "a component count after SCALARS", at)?,
                    None => 1,
                };
                // LOOKUP_TABLE names the colour map; legacy writers may omit it.
                let save = self.s.pos;
                match self.header() {
                    Some((l, _)) if l[0].eq_ignore_ascii_case("LOOKUP_TABLE") => {}
                    _ => self.s.pos = save,
                }
                (c, name(2))
            }
            "VECTORS" | "NORMALS" => (3, name(2)),
            "GLOBAL_IDS" | "PEDIGREE_IDS" | "EDGE_FLAGS" => (1, name(2)),
            "TENSORS" => (9, name(2)),
            "TENSORS6" => (6, name(2)),
            "TEXTURE_COORDINATES" => (
                self.count(h.get(2), "a dimension after TEXTURE_COORDINATES", at)?,
                name(3),
            ),
            "FIELD" => return self.field(h, at, Some(n)),
            "LOOKUP_TABLE" => {
                let size = self.count(h.get(2), "a size after LOOKUP_TABLE", at)?;
                let ty = if self.binary {
                    "unsigned_char"
                } else {
                    "float"
                };
                self.floats(4 * size, ty, "a lookup table")?;
                return Ok(Vec::new());
            }
            "COLOR_SCALARS" => {
                let c = self.count(h.get(2), "a component count after COLOR_SCALARS", at)?;
                let ty = if self.binary {
                    "unsigned_char"
                } else {
                    "float"
                };
                self.floats(n * c, ty, "colour scalars")?;
                return Ok(Vec::new());
            }
            _ => {
                return Err(self.err(
                    at,
                    format!("unexpected keyword '{}' in attribute data", h[0]),
                ))
            }
        };
        let what = format!("{key} {}", name(1));
        let total = n
            .checked_mul(components)
            .ok_or_else(|| self.err(at, format!("{what}: count too large")))?;
        Ok(vec![DataArray {
            name: name(1),
            components,
            values: self.floats(total, &ty, &what)?,
        }])
    }

    /// A `FIELD name k` block: k arrays, each `name components tuples
    /// type` and its values. Arrays of `n` tuples (when `n` is given) are
    /// returned; others (and all of a dataset's field data) are read past.
    fn field(
        &mut self,
        h: &[&str],
        at: usize,
        n: Option<usize>,
    ) -> Result<Vec<DataArray>, MeshError> {
        let k = self.count(h.get(2), "an array count after FIELD", at)?;
        let mut out = Vec::new();
        for _ in 0..k {
            let (a, a_at) = self
                .header()
                .ok_or_else(|| self.err(self.s.data.len(), "unexpected end of file in FIELD"))?;
            let components = self.count(a.get(1), "a component count", a_at)?;
            let tuples = self.count(a.get(2), "a tuple count", a_at)?;
            let ty = a.get(3).copied().unwrap_or("float");
            let total = components
                .checked_mul(tuples)
                .ok_or_else(|| self.err(a_at, "FIELD array: count too large"))?;
            let values = self.floats(total, ty, &format!("FIELD array {}", a[0]))?;
            if n == Some(tuples) {
                out.push(DataArray {
                    name: a[0].to_string(),
                    components,
                    values,
                });
            }
        }
        Ok(out)
    }

    /// Reads a CELLS / POLYGONS / … block whose header tokens are `h`
    /// (`KEYWORD n size`), returning (connectivity, end offsets, n cells).
    fn topology(
        &mut self,
        h: &[&str],
        at: usize,
    ) -> Result<(Vec<i64>, Vec<i64>, usize), MeshError> {
        let a = self.count(h.get(1), &format!("a cell count after {}", h[0]), at)?;
        let b = self.count(h.get(2), &format!("a size after {} {a}", h[0]), at)?;
        // Version 5.x: "CELLS nOffsets nConnectivity" then OFFSETS / CONNECTIVITY blocks.
        let save = self.s.pos;
        if let Some((h2, at2)) = self.header() {
            if h2.first().map(|k| k.eq_ignore_ascii_case("OFFSETS")) == Some(true) {
                let ty = h2.get(1).copied().unwrap_or("vtktypeint64");
                let offsets = self.ints(a, ty, "cell offsets")?;
                let (h3, at3) = self.header().ok_or_else(|| {
                    self.err(self.s.data.len(), "missing CONNECTIVITY after OFFSETS")
                })?;
                if h3.first().map(|k| k.eq_ignore_ascii_case("CONNECTIVITY")) != Some(true) {
                    return Err(self.err(
                        at3,
                        format!("expected CONNECTIVITY, found '{}'", h3.join(" ")),
                    ));
                }
                let ty = h3.get(1).copied().unwrap_or("vtktypeint64");
                let conn = self.ints(b, ty, "cell connectivity")?;
                let n = a
                    .checked_sub(1)
                    .ok_or_else(|| self.err(at2, "OFFSETS count must be at least 1"))?;
                return Ok((conn, offsets, n));
            }
        }
        self.s.pos = save;
        // Classic: size integers "k i1 … ik" per cell.
        let raw = self.ints(b, "int", &format!("{} data", h[0]))?;
        let mut conn = Vec::with_capacity(raw.len().saturating_sub(a));
        let mut offsets = Vec::with_capacity(capacity(a, raw.len()));
        let mut i = 0usize;
        for c in 0..a {
            let k = raw.get(i).copied().ok_or_else(|| {
                self.err(
                    at,
                    format!("{}: the data ends before cell {c} of {a}", h[0]),
                )
            })?;
            let k = usize::try_from(k)
                .ok()
                .filter(|&k| i + 1 + k <= raw.len())
                .ok_or_else(|| {
                    self.err(at, format!("{}: cell {c} has a bad point count {k} (the data holds {} integers in all)", h[0], raw.len()))
                })?;
            conn.extend_from_slice(&raw[i + 1..i + 1 + k]);
            offsets.push(conn.len() as i64);
            i += 1 + k;
        }
        Ok((conn, offsets, a))
    }
}

fn legacy_type_size(ty: &str) -> Option<usize> {
    Some(match ty.to_ascii_lowercase().as_str() {
        "bit" | "unsigned_char" | "char" | "vtktypeint8" | "vtktypeuint8" => 1,
        "short" | "unsigned_short" | "vtktypeint16" | "vtktypeuint16" => 2,
        "int" | "unsigned_int" | "float" | "vtktypeint32" | "vtktypeuint32" | "vtktypefloat32" => 4,
        "long" | "unsigned_long" | "double" | "vtktypeint64" | "vtktypeuint64"
        | "vtktypefloat64" | "vtkidtype" => 8,
        _ => return None,
    })
}

/// A big-endian value of legacy type `ty` as (float, integer).
fn be_value(c: &[u8], ty: &str) -> (f64, i64) {
    let ty = ty.to_ascii_lowercase();
    let signed = !ty.starts_with("unsigned") && !ty.contains("uint");
    let float = ty.contains("float") || ty == "double";
    match c.len() {
        1 => {
            let v = if signed {
                c[0] as i8 as i64
            } else {
                c[0] as i64
            };
            (v as f64, v)
        }
        2 => {
            let a = [c[0], c[1]];
            let v = if signed {
                i16::from_be_bytes(a) as i64
            } else {
                u16::from_be_bytes(a) as i64
            };
            (v as f64, v)
        }
        4 => {
            let a = [c[0], c[1], c[2], c[3]];
            if float {
                let f = f32::from_be_bytes(a) as f64;
                (f, f as i64)
            } else {
                let v = if signed {
                    i32::from_be_bytes(a) as i64
                } else {
                    u32::from_be_bytes(a) as i64
                };
                (v as f64, v)
            }
        }
        _ => {
            let mut a = [0u8; 8];
            a.copy_from_slice(&c[..8]);
            if float {
                let f = f64::from_be_bytes(a);
                (f, f as i64)
            } else if signed {
                let v = i64::from_be_bytes(a);
                (v as f64, v)
            } else {
                // Values beyond i64::MAX saturate, and then fail the range check.
                let v = u64::from_be_bytes(a);
                (v as f64, i64::try_from(v).unwrap_or(i64::MAX))
            }
        }
    }
}

/// Parses the bytes of a legacy `.vtk` file; `path` is used in errors.
pub fn parse_legacy_vtk(data: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    parse_legacy_vtk_arrays(data, path).map(|(m, _)| m)
}

/// [`parse_legacy_vtk`] with the file's `POINT_DATA` and `CELL_DATA`
/// attributes (`SCALARS`, `VECTORS`, `NORMALS`, `TENSORS`,
/// `TEXTURE_COORDINATES` and `FIELD` arrays), cell data on the elements of
/// the mesh read.
pub fn parse_legacy_vtk_arrays(data: &[u8], path: &Path) -> Result<(Mesh, FileArrays), MeshError> {
    let mut r = Legacy {
        s: Scanner::new(data, path),
        binary: false,
    };
    let dataset = r.preamble(data.len())?;
    let mut sections = r.sections()?;
    let points = sections
        .points
        .take()
        .ok_or_else(|| MeshError::parse(path, "no POINTS section"))?;
    let n_points = points.len() / 3;
    let nodes: Vec<Vec3> = points
        .chunks_exact(3)
        .map(|c| Vec3::new(c[0], c[1], c[2]))
        .collect();
    let mut cells = Cells::default();
    if dataset == "UNSTRUCTURED_GRID" {
        legacy_grid_cells(&r, &mut sections, n_points, path, &mut cells)?;
    } else {
        legacy_poly_cells(&r, &sections, n_points, &mut cells)?;
    }
    let (mesh, origins) = cells.finish_with_cells(path, nodes)?;
    let (point_data, cell_data) = sections.attributes.unwrap_or_default();
    let point_data = point_data
        .into_iter()
        .filter(|a| a.values.len() == n_points * a.components)
        .collect();
    let cell_data = cell_data
        .iter()
        .map(|a| a.on_elements(&origins, |c| usize::try_from(c).ok()))
        .collect();
    Ok((
        mesh,
        FileArrays {
            point_data,
            cell_data,
            unreadable: sections.unreadable,
        },
    ))
}

/// (keyword, connectivity, end offsets, cell count, header position)
type Block = (String, Vec<i64>, Vec<i64>, usize, usize);

/// What a legacy file's sections hold, as read.
#[derive(Default)]
struct Sections {
    points: Option<Vec<f64>>,
    /// CELLS: connectivity, end offsets, cell count, header position.
    cells: Option<(Vec<i64>, Vec<i64>, usize, usize)>,
    /// CELL_TYPES and its header position.
    types: Option<(Vec<i64>, usize)>,
    polys: Vec<Block>,
    attributes: Option<(Vec<DataArray>, Vec<DataArray>)>,
    /// Why the attribute data could not be read (the mesh still is).
    unreadable: Option<String>,
}

impl Legacy<'_> {
    /// The version line, the title, ASCII or BINARY, and the DATASET type
    /// (returned, upper case).
    fn preamble(&mut self, data_len: usize) -> Result<String, MeshError> {
        let (l1, at) = self.s.line().ok_or_else(|| {
            MeshError::parse(
                self.s.path,
                "empty file (expected '# vtk DataFile Version …')",
            )
        })?;
        if !l1
            .trim_start()
            .to_ascii_lowercase()
            .starts_with("# vtk datafile")
        {
            return Err(self.s.err_at(
                at,
                format!("expected '# vtk DataFile Version …', found '{l1}'"),
            ));
        }
        self.s.line(); // title
        let (fmt, at) = self.s.nonblank_line().ok_or_else(|| {
            self.s
                .err_at(data_len, "unexpected end of file: expected ASCII or BINARY")
        })?;
        self.binary = match fmt.to_ascii_uppercase().as_str() {
            "ASCII" => false,
            "BINARY" => true,
            _ => {
                return Err(self
                    .s
                    .err_at(at, format!("expected ASCII or BINARY, found '{fmt}'")))
            }
        };
        let (h, at) = self
            .header()
            .ok_or_else(|| self.err(data_len, "unexpected end of file: expected DATASET"))?;
        if h.first().map(|k| k.eq_ignore_ascii_case("DATASET")) != Some(true) || h.len() < 2 {
            return Err(self.err(
                at,
                format!("expected 'DATASET type', found '{}'", h.join(" ")),
            ));
        }
        let dataset = h[1].to_ascii_uppercase();
        if dataset != "UNSTRUCTURED_GRID" && dataset != "POLYDATA" {
            return Err(self.err(
                at,
                format!(
                    "unsupported dataset type {dataset} (expected UNSTRUCTURED_GRID or POLYDATA)"
                ),
            ));
        }
        Ok(dataset)
    }

    /// Every section up to the attribute data, which ends the file.
    fn sections(&mut self) -> Result<Sections, MeshError> {
        let mut out = Sections::default();
        while let Some((h, at)) = self.header() {
            let key = h[0].to_ascii_uppercase();
            match key.as_str() {
                "POINTS" => {
                    let n = self.count(h.get(1), "a point count after POINTS", at)?;
                    let ty = h.get(2).copied().unwrap_or("float");
                    let n3 = n
                        .checked_mul(3)
                        .ok_or_else(|| self.err(at, format!("point count {n} too large")))?;
                    out.points = Some(self.floats(n3, ty, "point coordinates")?);
                }
                "CELLS" => {
                    let (c, o, n) = self.topology(&h, at)?;
                    out.cells = Some((c, o, n, at));
                }
                "CELL_TYPES" => {
                    let n = self.count(h.get(1), "a count after CELL_TYPES", at)?;
                    out.types = Some((self.ints(n, "int", "cell types")?, at));
                }
                "POLYGONS" | "TRIANGLE_STRIPS" | "LINES" | "VERTICES" => {
                    let (c, o, n) = self.topology(&h, at)?;
                    out.polys.push((key, c, o, n, at));
                }
                "METADATA" => {
                    // Skip to the blank line that ends the metadata block.
                    while let Some((l, _)) = self.s.line() {
                        if l.trim().is_empty() {
                            break;
                        }
                    }
                }
                // Field data of the whole dataset (ParaView's TIME): not a
                // per-point or per-cell array.
                "FIELD" => {
                    self.field(&h, at, None)?;
                }
                // Attribute data follows the geometry, to the end of the file.
                // An attribute this reader does not know does not cost the mesh.
                "POINT_DATA" | "CELL_DATA" => {
                    match self.attributes(h, at) {
                        Ok(a) => out.attributes = Some(a),
                        Err(e) => out.unreadable = Some(e.to_string()),
                    }
                    break;
                }
                _ => {
                    return Err(self.err(at, format!("unexpected keyword '{}'", h[0])));
                }
            }
        }
        Ok(out)
    }
}

/// An UNSTRUCTURED_GRID's CELLS and CELL_TYPES.
fn legacy_grid_cells(
    r: &Legacy,
    sections: &mut Sections,
    n_points: usize,
    path: &Path,
    cells: &mut Cells,
) -> Result<(), MeshError> {
    let Some((conn, offsets, n_cells, at)) = sections.cells.take() else {
        return Err(MeshError::parse(path, "no CELLS section"));
    };
    let (types, tat) = sections
        .types
        .take()
        .ok_or_else(|| MeshError::parse(path, "no CELL_TYPES section"))?;
    if types.len() != n_cells {
        return Err(r.err(
            tat,
            format!(
                "CELL_TYPES has {} entries but CELLS has {n_cells} cells",
                types.len()
            ),
        ));
    }
    for_each_cell(&conn, &offsets, n_cells, |c, raw| {
        let ids = point_ids(raw, n_points, 0, c)?;
        cells.cell = c as u64;
        add_vtk_cell(cells, types[c], &ids, c)
    })
    .map_err(|m| r.err(at, format!("CELLS: {m}")))
}

/// A POLYDATA's blocks, numbered as VTK numbers a PolyData's cells.
fn legacy_poly_cells(
    r: &Legacy,
    sections: &Sections,
    n_points: usize,
    cells: &mut Cells,
) -> Result<(), MeshError> {
    // VTK numbers a PolyData's cells verts, lines, polys, strips,
    // whatever order the file lists the blocks in.
    const ORDER: [&str; 4] = ["VERTICES", "LINES", "POLYGONS", "TRIANGLE_STRIPS"];
    let first = |key: &str| -> usize {
        let rank = ORDER.iter().position(|k| *k == key).unwrap_or(0);
        sections
            .polys
            .iter()
            .filter(|b| ORDER.iter().position(|k| *k == b.0).unwrap_or(0) < rank)
            .map(|b| b.3)
            .sum()
    };
    for (key, conn, offsets, n, at) in &sections.polys {
        let ctype = match key.as_str() {
            "POLYGONS" => 7,
            "TRIANGLE_STRIPS" => 6,
            "LINES" => 4,
            _ => 2,
        };
        let base = first(key);
        for_each_cell(conn, offsets, *n, |c, raw| {
            let ids = point_ids(raw, n_points, 0, c)?;
            cells.cell = (base + c) as u64;
            add_vtk_cell(cells, ctype, &ids, c)
        })
        .map_err(|m| r.err(*at, format!("{key}: {m}")))?;
    }
    Ok(())
}

// ======================================================================
// XML .vtu / .vtp
// ======================================================================

/// Reads an XML `.vtu` (UnstructuredGrid) or `.vtp` (PolyData) file.
pub fn read_xml_vtk(path: &Path) -> Result<Mesh, MeshError> {
    let data = super::read_bytes(path)?;
    parse_xml_vtk(&data, path)
}

/// An element of the XML document (only what VTK files need).
#[derive(Debug, Default)]
struct Elem {
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Elem>,
    /// Byte ranges of the element's text content, whitespace trimmed: more
    /// than one when comments or CDATA sections interrupt it.
    text: Vec<(usize, usize)>,
    pos: usize,
}

impl Elem {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }
    /// The element's text in `data`: borrowed when it is one run, else
    /// its runs joined by a space (they were apart in the file).
    fn text<'d>(&self, data: &'d [u8]) -> std::borrow::Cow<'d, [u8]> {
        match self.text.as_slice() {
            [] => std::borrow::Cow::Borrowed(&[]),
            [(a, b)] => std::borrow::Cow::Borrowed(&data[*a..*b]),
            runs => std::borrow::Cow::Owned(
                runs.iter()
                    .map(|&(a, b)| &data[a..b])
                    .collect::<Vec<_>>()
                    .join(&b' '),
            ),
        }
    }
    fn child(&self, name: &str) -> Option<&Elem> {
        self.children.iter().find(|c| c.name == name)
    }
    fn children_named<'s>(&'s self, name: &'s str) -> impl Iterator<Item = &'s Elem> + 's {
        self.children.iter().filter(move |c| c.name == name)
    }
}

/// The document's element tree, read by quick-xml: elements, attributes
/// (entities unescaped) and the byte range of each element's text;
/// comments, declarations and processing instructions are skipped. Reading
/// stops inside `<AppendedData encoding="raw">` at the `_` marker (raw
/// bytes are not XML), whose following byte offset is returned.
fn parse_xml(s: &Scanner) -> Result<(Elem, Option<usize>), MeshError> {
    use quick_xml::events::Event;
    let d = s.data;
    let mut reader = quick_xml::Reader::from_reader(d);
    // Mismatched end tags are reported with both names (below).
    reader.config_mut().check_end_names = false;
    let mut stack: Vec<Elem> = vec![Elem::default()];
    let mut raw_appended = None;
    loop {
        let at = reader.buffer_position() as usize;
        let event = reader.read_event().map_err(|e| {
            s.err_at(
                reader.error_position() as usize,
                format!("malformed XML: {e}"),
            )
        })?;
        let end = reader.buffer_position() as usize;
        let self_closing = matches!(event, Event::Empty(_));
        match event {
            Event::Start(tag) | Event::Empty(tag) => {
                let el = element(s, &tag, at)?;
                if el.name == "AppendedData" && !self_closing && el.attr("encoding") == Some("raw")
                {
                    let us = d[end..]
                        .iter()
                        .position(|&c| c == b'_')
                        .ok_or_else(|| s.err_at(at, "raw <AppendedData> has no '_' marker"))?;
                    raw_appended = Some(end + us + 1);
                    top(&mut stack).children.push(el);
                    break;
                }
                if self_closing {
                    top(&mut stack).children.push(el);
                } else {
                    stack.push(el);
                }
            }
            Event::End(tag) => {
                let name = tag.name().into_inner().to_string();
                if stack.len() < 2 || stack.last().map(|e| e.name.as_str()) != Some(name.as_str()) {
                    let open = stack.last().map(|e| e.name.clone()).unwrap_or_default();
                    return Err(s.err_at(at, format!("</{name}> does not close <{open}>")));
                }
                let done = stack.pop().expect("checked");
                top(&mut stack).children.push(done);
            }
            Event::Text(_) | Event::CData(_) | Event::GeneralRef(_) => {
                // A CDATA section's text is inside `<![CDATA[` … `]]>`.
                let cdata = matches!(event, Event::CData(_));
                let (mut a, mut b) = if cdata { (at + 9, end - 3) } else { (at, end) };
                while a < b && d[a].is_ascii_whitespace() {
                    a += 1;
                }
                while b > a && d[b - 1].is_ascii_whitespace() {
                    b -= 1;
                }
                if a < b {
                    top(&mut stack).text.push((a, b));
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if raw_appended.is_none() && stack.len() > 1 {
        let open = stack.last().map(|e| e.name.clone()).unwrap_or_default();
        return Err(s.err_at(
            d.len(),
            format!("unexpected end of file: <{open}> is not closed"),
        ));
    }
    // Close whatever is still open (only after raw appended data).
    while stack.len() > 1 {
        let done = stack.pop().expect("len > 1");
        top(&mut stack).children.push(done);
    }
    Ok((stack.pop().expect("root"), raw_appended))
}

fn top(stack: &mut [Elem]) -> &mut Elem {
    stack.last_mut().expect("the root is never popped")
}

/// An element's name and attributes (values unescaped), at byte `at`.
fn element(s: &Scanner, tag: &quick_xml::events::BytesStart, at: usize) -> Result<Elem, MeshError> {
    let name = tag.name().into_inner().to_string();
    let mut el = Elem {
        name,
        pos: at,
        ..Default::default()
    };
    for attr in tag.attributes() {
        let attr = attr.map_err(|e| s.err_at(at, format!("<{}>: {e}", el.name)))?;
        let key = attr.key.into_inner().to_string();
        let val = attr
            .normalized_value(quick_xml::XmlVersion::Implicit1_0)
            .map_err(|e| s.err_at(at, format!("attribute '{key}' of <{}>: {e}", el.name)))?
            .into_owned();
        el.attrs.push((key, val));
    }
    Ok(el)
}

/// VTK's base64, decoded by the base64 crate: whitespace is skipped, and
/// each run of `=` padding ends a segment that another may follow (VTK
/// encodes a compressed array's header and its data separately).
fn base64_decode(text: &[u8]) -> Result<Vec<u8>, String> {
    use base64::engine::{DecodePaddingMode, GeneralPurpose, GeneralPurposeConfig};
    use base64::Engine as _;
    const VTK: GeneralPurpose = GeneralPurpose::new(
        &base64::alphabet::STANDARD,
        GeneralPurposeConfig::new()
            .with_decode_padding_mode(DecodePaddingMode::Indifferent)
            .with_decode_allow_trailing_bits(true),
    );
    let mut out = Vec::with_capacity(text.len() / 4 * 3);
    // The segment's characters and, for messages, where each came from.
    let mut seg: Vec<u8> = Vec::new();
    let mut from: Vec<usize> = Vec::new();
    let mut flush = |seg: &mut Vec<u8>, from: &mut Vec<usize>| -> Result<(), String> {
        if seg.is_empty() {
            return Ok(());
        }
        VTK.decode_vec(&*seg, &mut out).map_err(|e| match e {
            base64::DecodeError::InvalidByte(k, c) => {
                format!(
                    "invalid base64 character {:?} at offset {}",
                    c as char, from[k]
                )
            }
            e => format!("invalid base64 at offset {}: {e}", from[0]),
        })?;
        seg.clear();
        from.clear();
        Ok(())
    };
    for (k, &c) in text.iter().enumerate() {
        if c.is_ascii_whitespace() {
            continue;
        }
        if c == b'=' {
            flush(&mut seg, &mut from)?;
            continue;
        }
        seg.push(c);
        from.push(k);
    }
    flush(&mut seg, &mut from)?;
    Ok(out)
}

/// zlib's largest expansion (deflate's limit is about 1032:1).
const MAX_ZLIB_RATIO: u64 = 1032;
/// The largest inflated array read (256 MiB: ten million nodes' f64
/// coordinates; a larger one is refused rather than allocated).
const MAX_INFLATED_BYTES: u64 = 256 << 20;

/// How a file's binary arrays are laid out.
struct Layout {
    little: bool,
    header8: bool,
    zlib: bool,
}

impl Layout {
    fn word(&self, b: &[u8], at: usize) -> Option<u64> {
        let n = if self.header8 { 8 } else { 4 };
        let c = b.get(at..at + n)?;
        Some(if self.header8 {
            let a: [u8; 8] = c.try_into().ok()?;
            if self.little {
                u64::from_le_bytes(a)
            } else {
                u64::from_be_bytes(a)
            }
        } else {
            let a: [u8; 4] = c.try_into().ok()?;
            (if self.little {
                u32::from_le_bytes(a)
            } else {
                u32::from_be_bytes(a)
            }) as u64
        })
    }

    /// Extracts the payload of one binary array starting at `b[0]` (header
    /// then data, possibly compressed); `expected` is its size in bytes
    /// when the file's counts say it, checked before anything is copied or
    /// inflated.
    fn payload(&self, b: &[u8], expected: Option<u64>) -> Result<Vec<u8>, String> {
        let w: usize = if self.header8 { 8 } else { 4 };
        let short = || "binary data ends inside the array header".to_string();
        if !self.zlib {
            let n = self.word(b, 0).ok_or_else(short)?;
            check_expected(n, expected)?;
            let n = usize::try_from(n).map_err(|_| format!("array byte count {n} too large"))?;
            return b
                .get(w..w.saturating_add(n))
                .map(|d| d.to_vec())
                .ok_or_else(|| {
                    format!(
                        "array announces {n} bytes but only {} follow",
                        b.len().saturating_sub(w)
                    )
                });
        }
        let nb = self.word(b, 0).ok_or_else(short)? as usize;
        let nu = self.word(b, w).ok_or_else(short)?;
        let np = self.word(b, 2 * w).ok_or_else(short)?;
        let hdr = nb
            .checked_add(3)
            .and_then(|k| k.checked_mul(w))
            .filter(|&h| h <= b.len())
            .ok_or_else(|| {
                format!("compressed array header announces {nb} blocks, more than the data holds")
            })?;
        // Bounded before anything is inflated: what the header announces
        // must be what zlib can make of the bytes that follow (its ratio
        // is at most 1032:1) and under a cap no mesh array reaches (a
        // 262 KB bomb used to take 1 GB before its error).
        let last = if np != 0 { np } else { nu };
        let announced = match nb {
            0 => 0,
            _ => (nb as u64 - 1).saturating_mul(nu).saturating_add(last),
        };
        check_expected(announced, expected)?;
        let compressed = b.len().saturating_sub(hdr) as u64;
        let limit = compressed
            .saturating_mul(MAX_ZLIB_RATIO)
            .min(MAX_INFLATED_BYTES);
        if announced > limit {
            return Err(format!(
                "compressed array announces {announced} bytes from {compressed} compressed; expected at most {limit} (zlib inflates at most {MAX_ZLIB_RATIO}:1; arrays above {MAX_INFLATED_BYTES} bytes are refused)"
            ));
        }
        let mut out = Vec::new();
        let mut at = hdr;
        for k in 0..nb {
            let cs = self.word(b, (3 + k) * w).ok_or_else(short)? as usize;
            let block = at
                .checked_add(cs)
                .and_then(|e| b.get(at..e))
                .ok_or_else(|| {
                    format!("compressed block {k} ({cs} bytes) runs past the end of the data")
                })?;
            let want = if k + 1 == nb && np != 0 { np } else { nu };
            let before = out.len();
            flate2::read::ZlibDecoder::new(block)
                .take(want)
                .read_to_end(&mut out)
                .map_err(|e| format!("zlib block {k}: {e}"))?;
            if (out.len() - before) as u64 != want {
                return Err(format!(
                    "zlib block {k} inflates to {} bytes, expected {want}",
                    out.len() - before
                ));
            }
            at += cs;
        }
        Ok(out)
    }
}

/// An array's announced byte count against the one its element's counts
/// imply (a bomb announcing more than the mesh it describes is refused
/// before inflating).
fn check_expected(announced: u64, expected: Option<u64>) -> Result<(), String> {
    match expected {
        Some(want) if want != announced => Err(format!(
            "array announces {announced} bytes, expected {want} from the element's counts"
        )),
        _ => Ok(()),
    }
}

/// Numbers of an array, as read.
enum Nums {
    F(Vec<f64>),
    I(Vec<i64>),
}

fn scalar_size(ty: &str) -> Option<usize> {
    Some(match ty {
        "Int8" | "UInt8" => 1,
        "Int16" | "UInt16" => 2,
        "Int32" | "UInt32" | "Float32" => 4,
        "Int64" | "UInt64" | "Float64" => 8,
        _ => return None,
    })
}

fn decode_scalars(bytes: &[u8], ty: &str, little: bool) -> Result<Nums, String> {
    let size = scalar_size(ty).ok_or_else(|| format!("unsupported data type '{ty}'"))?;
    if !bytes.len().is_multiple_of(size) {
        return Err(format!(
            "{} bytes is not a whole number of {ty} values",
            bytes.len()
        ));
    }
    macro_rules! conv {
        ($t:ty, $n:expr) => {
            bytes.chunks_exact($n).map(|c| {
                let a: [u8; $n] = c.try_into().expect("chunk size");
                if little {
                    <$t>::from_le_bytes(a)
                } else {
                    <$t>::from_be_bytes(a)
                }
            })
        };
    }
    Ok(match ty {
        "Float32" => Nums::F(conv!(f32, 4).map(|v| v as f64).collect()),
        "Float64" => Nums::F(conv!(f64, 8).collect()),
        "Int8" => Nums::I(bytes.iter().map(|&b| b as i8 as i64).collect()),
        "UInt8" => Nums::I(bytes.iter().map(|&b| b as i64).collect()),
        "Int16" => Nums::I(conv!(i16, 2).map(|v| v as i64).collect()),
        "UInt16" => Nums::I(conv!(u16, 2).map(|v| v as i64).collect()),
        "Int32" => Nums::I(conv!(i32, 4).map(|v| v as i64).collect()),
        "UInt32" => Nums::I(conv!(u32, 4).map(|v| v as i64).collect()),
        "Int64" => Nums::I(conv!(i64, 8).collect()),
        // Beyond i64::MAX saturates, then fails the index range check.
        _ => Nums::I(
            conv!(u64, 8)
                .map(|v| i64::try_from(v).unwrap_or(i64::MAX))
                .collect(),
        ),
    })
}

struct XmlFile<'a> {
    s: Scanner<'a>,
    layout: Layout,
    /// Raw appended bytes (after `_`).
    raw: Option<&'a [u8]>,
    /// Base64 appended text.
    b64: Option<&'a [u8]>,
}

impl<'a> XmlFile<'a> {
    /// Reads the numbers of `<DataArray>` `da`, described as `what`;
    /// `count` is how many values the element's counts say it holds.
    fn array(&self, da: &Elem, what: &str, count: Option<usize>) -> Result<Nums, MeshError> {
        let e = |m: String| self.s.err_at(da.pos, format!("{what} <DataArray>: {m}"));
        let ty = da
            .attr("type")
            .ok_or_else(|| e("no 'type' attribute".into()))?;
        let text = da.text(self.s.data);
        let text = text.as_ref();
        let expected = match (count, scalar_size(ty)) {
            (Some(n), Some(size)) => Some((n as u64).saturating_mul(size as u64)),
            _ => None,
        };
        match da.attr("format").unwrap_or("ascii") {
            "ascii" => {
                let txt = std::str::from_utf8(text).map_err(|_| e("non-UTF-8 text".into()))?;
                let float = ty.starts_with("Float");
                if float {
                    txt.split_ascii_whitespace()
                        .map(|t| {
                            t.parse::<f64>()
                                .map_err(|_| e(format!("bad {ty} value '{t}'")))
                        })
                        .collect::<Result<_, _>>()
                        .map(Nums::F)
                } else {
                    txt.split_ascii_whitespace()
                        .map(|t| {
                            t.parse::<i64>()
                                .map_err(|_| e(format!("bad {ty} value '{t}'")))
                        })
                        .collect::<Result<_, _>>()
                        .map(Nums::I)
                }
            }
            "binary" => {
                let bytes = base64_decode(text).map_err(e)?;
                let payload = self.layout.payload(&bytes, expected).map_err(e)?;
                decode_scalars(&payload, ty, self.layout.little).map_err(e)
            }
            "appended" => {
                let off: usize = da
                    .attr("offset")
                    .and_then(|o| o.trim().parse().ok())
                    .ok_or_else(|| e("appended array without a valid 'offset'".into()))?;
                let payload = if let Some(raw) = self.raw {
                    let b = raw.get(off..).ok_or_else(|| {
                        e(format!(
                            "offset {off} is past the end of the appended data ({} bytes)",
                            raw.len()
                        ))
                    })?;
                    self.layout
                        .payload(b, expected)
                        .map_err(|m| e(format!("at appended offset {off}: {m}")))?
                } else if let Some(t) = self.b64 {
                    let t = t.get(off..).ok_or_else(|| {
                        e(format!("offset {off} is past the end of the appended data"))
                    })?;
                    let bytes = base64_decode(t).map_err(&e)?;
                    self.layout.payload(&bytes, expected).map_err(&e)?
                } else {
                    return Err(e(
                        "format=\"appended\" but the file has no <AppendedData>".into()
                    ));
                };
                decode_scalars(&payload, ty, self.layout.little).map_err(e)
            }
            f => Err(e(format!("unknown format '{f}'"))),
        }
    }

    fn ints(&self, da: &Elem, what: &str, count: Option<usize>) -> Result<Vec<i64>, MeshError> {
        match self.array(da, what, count)? {
            Nums::I(v) => Ok(v),
            Nums::F(_) => Err(self.s.err_at(
                da.pos,
                format!(
                    "{what} <DataArray>: expected an integer type, found {}",
                    da.attr("type").unwrap_or("?")
                ),
            )),
        }
    }

    fn named<'e>(&self, parent: &'e Elem, name: &str, ctx: &str) -> Result<&'e Elem, MeshError> {
        parent
            .children_named("DataArray")
            .find(|d| d.attr("Name") == Some(name))
            .ok_or_else(|| {
                self.s
                    .err_at(parent.pos, format!("{ctx}: no DataArray named '{name}'"))
            })
    }

    /// The named `<PointData>` arrays of a piece of `n` points.
    /// The named arrays of a piece's `<PointData>` or `<CellData>`
    /// (`section`), `n` tuples each (`per` names what a tuple is of).
    fn data_arrays(
        &self,
        piece: &Elem,
        p: usize,
        section: &str,
        per: &str,
        n: usize,
    ) -> Result<Vec<DataArray>, MeshError> {
        let Some(pd) = piece.child(section) else {
            return Ok(Vec::new());
        };
        let mut out = Vec::new();
        for da in pd.children_named("DataArray") {
            let Some(name) = da.attr("Name") else {
                continue;
            };
            let components: usize = da
                .attr("NumberOfComponents")
                .unwrap_or("1")
                .trim()
                .parse()
                .map_err(|_| {
                    self.s.err_at(
                        da.pos,
                        format!("piece {p}: {per} array '{name}' has a bad NumberOfComponents"),
                    )
                })?;
            let what = format!("piece {p}: {per} array '{name}'");
            let values: Vec<f64> = match self.array(da, &what, n.checked_mul(components))? {
                Nums::F(v) => v,
                Nums::I(v) => v.into_iter().map(|x| x as f64).collect(),
            };
            if values.len() != n * components {
                return Err(self.s.err_at(
                    da.pos,
                    format!(
                        "{what} has {} values, expected {} ({components} per {per} × {n} {per}s)",
                        values.len(),
                        n * components
                    ),
                ));
            }
            out.push(DataArray {
                name: name.to_string(),
                components,
                values,
            });
        }
        Ok(out)
    }

    fn points(&self, piece: &Elem, p: usize) -> Result<Vec<Vec3>, MeshError> {
        let n: usize = piece
            .attr("NumberOfPoints")
            .and_then(|v| v.trim().parse().ok())
            .ok_or_else(|| {
                self.s.err_at(
                    piece.pos,
                    format!("piece {p}: missing or bad NumberOfPoints"),
                )
            })?;
        if n == 0 {
            return Ok(Vec::new());
        }
        let pts = piece
            .child("Points")
            .and_then(|e| e.child("DataArray"))
            .ok_or_else(|| {
                self.s
                    .err_at(piece.pos, format!("piece {p}: no <Points><DataArray>"))
            })?;
        let ncomp = pts.attr("NumberOfComponents").unwrap_or("1");
        if ncomp.trim() != "3" {
            return Err(self.s.err_at(
                pts.pos,
                format!("points must have 3 components, found {ncomp}"),
            ));
        }
        let v: Vec<f64> = match self.array(pts, "points", n.checked_mul(3))? {
            Nums::F(v) => v,
            Nums::I(v) => v.into_iter().map(|x| x as f64).collect(),
        };
        if v.len() != 3 * n {
            return Err(self.s.err_at(
                pts.pos,
                format!(
                    "points array has {} values, expected {} (3 × NumberOfPoints {n})",
                    v.len(),
                    3 * n
                ),
            ));
        }
        Ok(v.chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect())
    }
}

/// The connectivity length the offsets imply (their last value), when it
/// is a plausible count; a bad one is reported by the cell walk.
fn connectivity_len(offsets: &[i64]) -> Option<usize> {
    offsets.last().and_then(|&o| usize::try_from(o).ok())
}

/// Parses the bytes of a `.vtu` / `.vtp` file; `path` is used in errors.
pub fn parse_xml_vtk(data: &[u8], path: &Path) -> Result<Mesh, MeshError> {
    parse_xml_vtk_arrays(data, path).map(|(m, _)| m)
}

/// [`parse_xml_vtk`] with the file's point and cell data arrays
/// (`<PointData>`, `<CellData>`), each concatenated over the pieces (an
/// array some piece lacks is left out); cell data on the elements of the
/// mesh read.
pub fn parse_xml_vtk_arrays(data: &[u8], path: &Path) -> Result<(Mesh, FileArrays), MeshError> {
    let s = Scanner::new(data, path);
    let (root, raw_start) = parse_xml(&s)?;
    let file = root
        .child("VTKFile")
        .ok_or_else(|| MeshError::parse(path, "not a VTK XML file (no <VTKFile> element)"))?;
    let kind = file.attr("type").unwrap_or("");
    if kind != "UnstructuredGrid" && kind != "PolyData" {
        return Err(s.err_at(
            file.pos,
            format!("unsupported VTK XML type '{kind}' (expected UnstructuredGrid or PolyData)"),
        ));
    }
    let layout = Layout::of(&s, file)?;
    let raw = raw_start.map(|st| &data[st..]);
    let b64 = match (raw, file.child("AppendedData")) {
        (None, Some(a)) => Some(appended_text(data, a)),
        _ => None,
    };
    let x = XmlFile {
        s,
        layout,
        raw,
        b64,
    };
    let grid = file
        .child(kind)
        .ok_or_else(|| x.s.err_at(file.pos, format!("no <{kind}> element")))?;
    let mut nodes: Vec<Vec3> = Vec::new();
    let mut cells = Cells::default();
    let mut point_data: Vec<Vec<DataArray>> = Vec::new();
    let mut cell_data: Vec<Vec<DataArray>> = Vec::new();
    // Cell data this reader cannot decode does not cost the mesh.
    let mut unreadable: Option<String> = None;
    // File cells before this piece: cell data is numbered over the pieces.
    let mut cell_base = 0usize;
    for (p, piece) in grid.children_named("Piece").enumerate() {
        let pts = x.points(piece, p)?;
        let at = PieceAt {
            p,
            base: nodes.len(),
            n_points: pts.len(),
            cell_base,
        };
        nodes.extend(pts);
        point_data.push(x.data_arrays(piece, p, "PointData", "point", at.n_points)?);
        let n_cells = x.cell_count(kind, piece, p)?;
        match x.data_arrays(piece, p, "CellData", "cell", n_cells) {
            Ok(a) => cell_data.push(a),
            Err(e) => unreadable = Some(e.to_string()),
        }
        if kind == "UnstructuredGrid" {
            x.grid_cells(piece, at, n_cells, &mut cells)?;
        } else {
            x.poly_cells(piece, at, &mut cells)?;
        }
        cell_base += n_cells;
    }
    let (mesh, origins) = cells.finish_with_cells(path, nodes)?;
    // A piece whose cell data could not be read leaves every array out.
    let cell_data = if unreadable.is_some() {
        Vec::new()
    } else {
        concatenate(cell_data)
            .into_iter()
            .map(|a| a.on_elements(&origins, |c| usize::try_from(c).ok()))
            .collect()
    };
    Ok((
        mesh,
        FileArrays {
            point_data: concatenate(point_data),
            cell_data,
            unreadable,
        },
    ))
}

/// Base64 appended data's whole span: offsets count characters of the
/// file, from the one after the leading '_'.
fn appended_text<'d>(data: &'d [u8], appended: &Elem) -> &'d [u8] {
    let t = match (appended.text.first(), appended.text.last()) {
        (Some(&(x, _)), Some(&(_, y))) => &data[x..y],
        _ => &[],
    };
    t.strip_prefix(b"_").unwrap_or(t)
}

/// Where a piece's points and cells sit among the file's.
#[derive(Clone, Copy)]
struct PieceAt {
    /// The piece's index.
    p: usize,
    /// Points before it.
    base: usize,
    n_points: usize,
    /// File cells before it.
    cell_base: usize,
}

impl Layout {
    /// The `<VTKFile>` attributes that say how binary arrays are laid out.
    fn of(s: &Scanner, file: &Elem) -> Result<Layout, MeshError> {
        Ok(Layout {
            little: file.attr("byte_order") != Some("BigEndian"),
            header8: match file.attr("header_type").unwrap_or("UInt32") {
                "UInt32" => false,
                "UInt64" => true,
                h => return Err(s.err_at(file.pos, format!("unsupported header_type '{h}' (expected UInt32 or UInt64)"))),
            },
            zlib: match file.attr("compressor").unwrap_or("") {
                "" => false,
                "vtkZLibDataCompressor" => true,
                c => {
                    return Err(s.err_at(
                        file.pos,
                        format!("unsupported compressor '{c}' (only vtkZLibDataCompressor is read; re-save with zlib or no compression)"),
                    ))
                }
            },
        })
    }
}

impl XmlFile<'_> {
    /// A piece's count attribute (0 when absent).
    fn count(&self, piece: &Elem, p: usize, attr: &str) -> Result<usize, MeshError> {
        match piece.attr(attr) {
            None => Ok(0),
            Some(v) => v.trim().parse().map_err(|_| {
                self.s
                    .err_at(piece.pos, format!("piece {p}: bad {attr} '{v}'"))
            }),
        }
    }

    /// How many file cells a piece has: `NumberOfCells` of a grid (which
    /// must be given), or a PolyData's verts, lines, polys and strips.
    fn cell_count(&self, kind: &str, piece: &Elem, p: usize) -> Result<usize, MeshError> {
        if kind == "UnstructuredGrid" {
            return piece
                .attr("NumberOfCells")
                .and_then(|v| v.trim().parse().ok())
                .ok_or_else(|| {
                    self.s.err_at(
                        piece.pos,
                        format!("piece {p}: missing or bad NumberOfCells"),
                    )
                });
        }
        [
            "NumberOfVerts",
            "NumberOfLines",
            "NumberOfPolys",
            "NumberOfStrips",
        ]
        .iter()
        .try_fold(0, |n, attr| Ok(n + self.count(piece, p, attr)?))
    }

    /// An UnstructuredGrid piece's `<Cells>`.
    fn grid_cells(
        &self,
        piece: &Elem,
        at: PieceAt,
        n_cells: usize,
        cells: &mut Cells,
    ) -> Result<(), MeshError> {
        let PieceAt {
            p,
            base,
            n_points,
            cell_base,
        } = at;
        if n_cells == 0 {
            return Ok(());
        }
        let ce = piece
            .child("Cells")
            .ok_or_else(|| self.s.err_at(piece.pos, format!("piece {p}: no <Cells>")))?;
        let offsets = self.ints(
            self.named(ce, "offsets", "Cells")?,
            "offsets",
            Some(n_cells),
        )?;
        let conn = self.ints(
            self.named(ce, "connectivity", "Cells")?,
            "connectivity",
            connectivity_len(&offsets),
        )?;
        let te = self.named(ce, "types", "Cells")?;
        let types = self.ints(te, "types", Some(n_cells))?;
        if types.len() != n_cells {
            return Err(self.s.err_at(
                te.pos,
                format!(
                    "types array has {} entries, expected NumberOfCells = {n_cells}",
                    types.len()
                ),
            ));
        }
        for_each_cell(&conn, &offsets, n_cells, |c, rawids| {
            let ids = point_ids(rawids, n_points, base, c)?;
            cells.cell = (cell_base + c) as u64;
            add_vtk_cell(cells, types[c], &ids, c)
        })
        .map_err(|m| self.s.err_at(ce.pos, format!("piece {p}: {m}")))
    }

    /// A PolyData piece's verts, lines, strips and polys, numbered as VTK
    /// numbers them (verts, lines, polys, strips).
    fn poly_cells(&self, piece: &Elem, at: PieceAt, cells: &mut Cells) -> Result<(), MeshError> {
        let PieceAt {
            p,
            base,
            n_points,
            cell_base,
        } = at;
        let (nv, nl, np) = (
            self.count(piece, p, "NumberOfVerts")?,
            self.count(piece, p, "NumberOfLines")?,
            self.count(piece, p, "NumberOfPolys")?,
        );
        for (tag, count_attr, ctype, first) in [
            ("Verts", "NumberOfVerts", 2, 0),
            ("Lines", "NumberOfLines", 4, nv),
            ("Strips", "NumberOfStrips", 6, nv + nl + np),
            ("Polys", "NumberOfPolys", 7, nv + nl),
        ] {
            let n = self.count(piece, p, count_attr)?;
            if n == 0 {
                continue;
            }
            let te = piece.child(tag).ok_or_else(|| {
                self.s.err_at(
                    piece.pos,
                    format!("piece {p}: {count_attr} = {n} but no <{tag}>"),
                )
            })?;
            let offsets = self.ints(
                self.named(te, "offsets", tag)?,
                &format!("{tag} offsets"),
                Some(n),
            )?;
            let conn = self.ints(
                self.named(te, "connectivity", tag)?,
                &format!("{tag} connectivity"),
                connectivity_len(&offsets),
            )?;
            for_each_cell(&conn, &offsets, n, |c, rawids| {
                let ids = point_ids(rawids, n_points, base, c)?;
                cells.cell = (cell_base + first + c) as u64;
                add_vtk_cell(cells, ctype, &ids, c)
            })
            .map_err(|m| self.s.err_at(te.pos, format!("piece {p} <{tag}>: {m}")))?;
        }
        Ok(())
    }
}

/// Each array every piece has (with the same components), pieces in order.
fn concatenate(pieces: Vec<Vec<DataArray>>) -> Vec<DataArray> {
    let mut pieces = pieces.into_iter();
    let Some(mut out) = pieces.next() else {
        return Vec::new();
    };
    for piece in pieces {
        out.retain_mut(|a| {
            match piece
                .iter()
                .find(|b| b.name == a.name && b.components == a.components)
            {
                Some(b) => {
                    a.values.extend(&b.values);
                    true
                }
                None => false,
            }
        });
    }
    out
}
