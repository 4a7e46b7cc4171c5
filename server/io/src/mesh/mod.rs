//! Mesh files: readers for Gmsh `.msh` (4.1 ASCII/binary, 2.2 ASCII), VTK
//! (`.vtk` legacy ASCII/binary, `.vtu`/`.vtp` XML with ascii, base64 or
//! appended raw data, optionally zlib-compressed), STL (ASCII/binary,
//! duplicate vertices welded) and OBJ, and a `.vtu` writer with a `.pvd`
//! series index for ParaView.
//!
//! Readers return coordinates in the file's own unit; the scene builder
//! converts to metres. The rule for every format: a file holding tetrahedra
//! yields a [`Mesh::Tet`] with only those tetrahedra (lower-dimensional cells
//! are ignored); otherwise a file holding triangles yields a [`Mesh::Tri`],
//! where quadrilaterals and polygons are split into triangles by a fan from
//! their first vertex (`[v0, vi, vi+1]`) and triangle strips into their
//! triangles (alternate ones flipped to keep the strip's orientation); a
//! file with neither is an error. All nodes of the file are kept, in file
//! order, whether or not an element uses them. Geometry (orientation,
//! degeneracy) is not checked here: see `mesh::validate`.
//!
//! The parsers are written here rather than taken from vtkio, mshio, stl_io
//! or tobj: each of those failed on one of the project's real files or could
//! not say where a file is wrong (see the per-format modules).

pub mod gmsh;
pub mod gmsh_writer;
pub mod obj;
pub mod stl;
pub mod vtk;
pub mod vtu_writer;

pub use vtu_writer::{write_pvd, write_vtu, CellsRef};

use std::collections::BTreeMap;
use std::path::Path;
pub use vesselsim_core::mesh::{DataArray, FileArrays, MeshFile};
use vesselsim_core::mesh::{Mesh, MeshError, NodeGroup, TetMesh, TriMesh};
use vesselsim_core::Vec3;

/// Reads a mesh, choosing the reader by the file extension (case-insensitive):
/// `.msh`, `.vtk`, `.vtu`, `.vtp`, `.stl` or `.obj`.
pub fn read_mesh(path: &Path) -> Result<Mesh, MeshError> {
    let ext = extension(path);
    match ext.as_str() {
        "msh" => gmsh::read_gmsh(path),
        "vtk" => vtk::read_legacy_vtk(path),
        "vtu" | "vtp" => vtk::read_xml_vtk(path),
        "stl" => stl::read_stl(path),
        "obj" => obj::read_obj(path),
        _ => Err(MeshError::UnsupportedFormat {
            path: path.to_path_buf(),
            extension: ext,
        }),
    }
}

/// A file's extension, lower case (empty without one): what picks the
/// reader.
fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default()
}

/// [`read_mesh`] with the file's named node groups (Gmsh physical groups;
/// none from the other formats).
pub fn read_mesh_groups(path: &Path) -> Result<(Mesh, Vec<NodeGroup>), MeshError> {
    read_mesh_file(path).map(|f| (f.mesh, f.groups))
}

/// Reads a mesh file with its groups (Gmsh physical groups) and data
/// arrays (VTK XML `<PointData>`/`<CellData>`, legacy VTK `POINT_DATA`/
/// `CELL_DATA`, Gmsh `$NodeData`/`$ElementData`); formats that carry
/// neither give none.
pub fn read_mesh_file(path: &Path) -> Result<MeshFile, MeshError> {
    let ext = extension(path);
    match ext.as_str() {
        "msh" => {
            let data = read_bytes(path)?;
            gmsh::parse_gmsh_file(&data, path)
        }
        "vtu" | "vtp" | "vtk" => {
            let data = read_bytes(path)?;
            let (mesh, arrays) = if ext == "vtk" {
                vtk::parse_legacy_vtk_arrays(&data, path)?
            } else {
                vtk::parse_xml_vtk_arrays(&data, path)?
            };
            Ok(MeshFile {
                mesh,
                groups: Vec::new(),
                arrays,
            })
        }
        _ => Ok(MeshFile {
            mesh: read_mesh(path)?,
            groups: Vec::new(),
            arrays: FileArrays::default(),
        }),
    }
}

/// A mesh and its point data arrays (see [`read_mesh_file`]).
pub fn read_mesh_arrays(path: &Path) -> Result<(Mesh, Vec<DataArray>), MeshError> {
    read_mesh_file(path).map(|f| (f.mesh, f.arrays.point_data))
}

/// Reads a whole file, naming it in the error.
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>, MeshError> {
    std::fs::read(path).map_err(|cause| MeshError::Io {
        path: path.to_path_buf(),
        cause,
    })
}

/// Elements gathered by a reader, each with the file cell it came from
/// (a VTK cell index, a Gmsh element tag), and a count of the kinds it
/// ignored. Readers set [`Cells::cell`] before adding a file cell's
/// elements, so cell data can follow the elements the rule keeps.
#[derive(Debug, Default)]
pub(crate) struct Cells {
    /// The file cell being added.
    pub cell: u64,
    pub tets: Vec<[usize; 4]>,
    /// Quadratic tetrahedra, corners then mid-edge nodes in
    /// [`vesselsim_core::mesh::quadratic::MID_EDGES`] order.
    pub tets10: Vec<[usize; 10]>,
    pub tris: Vec<[usize; 3]>,
    tet_cells: Vec<u64>,
    tet10_cells: Vec<u64>,
    tri_cells: Vec<u64>,
    ignored: BTreeMap<&'static str, usize>,
}

impl Cells {
    pub fn push_tet(&mut self, t: [usize; 4]) {
        self.tets.push(t);
        self.tet_cells.push(self.cell);
    }

    pub fn push_tet10(&mut self, t: [usize; 10]) {
        self.tets10.push(t);
        self.tet10_cells.push(self.cell);
    }

    pub fn push_tri(&mut self, t: [usize; 3]) {
        self.tris.push(t);
        self.tri_cells.push(self.cell);
    }

    /// Adds a polygon (3 or more vertices) as a fan of triangles from its
    /// first vertex.
    pub fn push_polygon(&mut self, poly: &[usize]) {
        if poly.len() < 3 {
            self.ignore("polygon with fewer than 3 vertices");
            return;
        }
        for i in 1..poly.len() - 1 {
            self.push_tri([poly[0], poly[i], poly[i + 1]]);
        }
    }

    /// Adds a triangle strip's triangles, keeping their orientation consistent.
    pub fn push_strip(&mut self, strip: &[usize]) {
        if strip.len() < 3 {
            self.ignore("triangle strip with fewer than 3 vertices");
            return;
        }
        for i in 0..strip.len() - 2 {
            if i % 2 == 0 {
                self.push_tri([strip[i], strip[i + 1], strip[i + 2]]);
            } else {
                self.push_tri([strip[i + 1], strip[i], strip[i + 2]]);
            }
        }
    }

    /// Records an element that is neither a tetrahedron nor a surface cell.
    pub fn ignore(&mut self, kind: &'static str) {
        *self.ignored.entry(kind).or_insert(0) += 1;
    }

    /// Applies the tetrahedra-else-triangles rule.
    pub fn finish(self, path: &Path, nodes: Vec<Vec3>) -> Result<Mesh, MeshError> {
        self.finish_with_cells(path, nodes).map(|(m, _)| m)
    }

    /// [`Cells::finish`], with the file cell of each element kept.
    pub fn finish_with_cells(
        self,
        path: &Path,
        nodes: Vec<Vec3>,
    ) -> Result<(Mesh, Vec<u64>), MeshError> {
        if !self.tets10.is_empty() {
            if !self.tets.is_empty() {
                return Err(MeshError::parse(
                    path,
                    format!(
                        "{} linear and {} quadratic tetrahedra in one file; expected one order",
                        self.tets.len(),
                        self.tets10.len()
                    ),
                ));
            }
            Ok((
                Mesh::Tet(TetMesh::quadratic(nodes, &self.tets10)),
                self.tet10_cells,
            ))
        } else if !self.tets.is_empty() {
            Ok((Mesh::Tet(TetMesh::new(nodes, self.tets)), self.tet_cells))
        } else if !self.tris.is_empty() {
            Ok((Mesh::Tri(TriMesh::new(nodes, self.tris)), self.tri_cells))
        } else {
            let found = if self.ignored.is_empty() {
                "no elements at all".to_string()
            } else {
                let parts: Vec<String> = self
                    .ignored
                    .iter()
                    .map(|(k, n)| format!("{n} × {k}"))
                    .collect();
                format!("only {}", parts.join(", "))
            };
            Err(MeshError::parse(
                path,
                format!(
                    "no tetrahedra or triangles in the file ({found}, with {} nodes)",
                    nodes.len()
                ),
            ))
        }
    }
}

/// 1-based line number of byte `pos` in `data`.
pub(crate) fn line_of(data: &[u8], pos: usize) -> usize {
    1 + data[..pos.min(data.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
}

/// A position-tracking reader over a file's bytes, for text and binary
/// formats: whitespace-separated tokens, whole lines, and raw bytes.
pub(crate) struct Scanner<'a> {
    pub data: &'a [u8],
    pub pos: usize,
    pub path: &'a Path,
}

impl<'a> Scanner<'a> {
    pub fn new(data: &'a [u8], path: &'a Path) -> Self {
        Scanner { data, pos: 0, path }
    }

    /// A parse error located at line `line`.
    pub fn err_line(&self, line: usize, msg: impl std::fmt::Display) -> MeshError {
        MeshError::parse(self.path, format!("line {line}: {msg}"))
    }

    /// A parse error located at byte `pos` (as a line number).
    pub fn err_at(&self, pos: usize, msg: impl std::fmt::Display) -> MeshError {
        self.err_line(line_of(self.data, pos), msg)
    }

    /// A parse error located at byte `pos` of a binary file.
    pub fn err_byte(&self, pos: usize, msg: impl std::fmt::Display) -> MeshError {
        MeshError::parse(self.path, format!("byte {pos}: {msg}"))
    }

    pub fn at_end(&self) -> bool {
        self.pos >= self.data.len()
    }

    pub fn skip_ws(&mut self) {
        while self.pos < self.data.len() && self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// The next whitespace-separated token and its start position.
    pub fn token(&mut self) -> Option<(&'a str, usize)> {
        self.skip_ws();
        let start = self.pos;
        while self.pos < self.data.len() && !self.data[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
        if start == self.pos {
            return None;
        }
        // Non-UTF-8 bytes make the token unparsable, which the caller reports.
        Some((
            std::str::from_utf8(&self.data[start..self.pos]).unwrap_or("\u{fffd}"),
            start,
        ))
    }

    /// Parses the next token as `T`, describing it as `what` in errors.
    pub fn parse<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, MeshError> {
        match self.token() {
            Some((tok, at)) => tok
                .parse()
                .map_err(|_| self.err_at(at, format!("expected {what}, found '{tok}'"))),
            None => Err(self.err_at(
                self.data.len(),
                format!("unexpected end of file while reading {what}"),
            )),
        }
    }

    /// The rest of the current line (without `\r\n`), its line start, and
    /// moves past it. `None` at the end of the data.
    pub fn line(&mut self) -> Option<(&'a str, usize)> {
        if self.at_end() {
            return None;
        }
        let start = self.pos;
        let end = self.data[start..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(self.data.len(), |i| start + i);
        self.pos = (end + 1).min(self.data.len());
        let mut bytes = &self.data[start..end];
        if let Some(b) = bytes.strip_suffix(b"\r") {
            bytes = b;
        }
        Some((std::str::from_utf8(bytes).unwrap_or("\u{fffd}"), start))
    }

    /// The next line that is not blank, trimmed.
    pub fn nonblank_line(&mut self) -> Option<(&'a str, usize)> {
        while let Some((l, at)) = self.line() {
            if !l.trim().is_empty() {
                return Some((l.trim(), at));
            }
        }
        None
    }

    /// The next `n` raw bytes.
    pub fn bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8], MeshError> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        match end {
            Some(end) => {
                let b = &self.data[self.pos..end];
                self.pos = end;
                Ok(b)
            }
            None => Err(self.err_byte(
                self.pos,
                format!(
                    "unexpected end of file while reading {what} ({n} bytes needed, {} left)",
                    self.data.len() - self.pos.min(self.data.len())
                ),
            )),
        }
    }
}

/// A capacity hint for a count read from a file, bounded so that a corrupt
/// count cannot make us allocate more than the file could hold.
pub(crate) fn capacity(count: usize, data_len: usize) -> usize {
    count.min(data_len)
}
