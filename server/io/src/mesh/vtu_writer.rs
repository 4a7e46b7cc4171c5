//! Writers for ParaView: a `.vtu` (VTK XML UnstructuredGrid) holding a
//! tetrahedral or triangle mesh with 3-component point data (e.g.
//! "displacement", "velocity"), and a `.pvd` collection that indexes a time
//! series of them.
//!
//! The `.vtu` is uncompressed binary in raw appended form
//! (`<AppendedData encoding="raw">`, `header_type="UInt64"`,
//! little-endian): Float64 points and point data, Int64 connectivity and
//! offsets, UInt8 cell types. It is exact (no decimal rounding), compact and
//! fast, ParaView/VTK read it, and so does [`read_mesh`](super::read_mesh).

use std::io::Write;
use std::path::Path;
use vesselsim_core::mesh::{Mesh, MeshError};
use vesselsim_core::Vec3;

/// The cells to write: tetrahedra (VTK type 10) or triangles (type 5).
#[derive(Debug, Clone)]
pub enum CellsRef<'a> {
    Tets(&'a [[usize; 4]]),
    /// Quadratic tetrahedra (VTK type 24, VTK's node order).
    Tets10(Vec<[usize; 10]>),
    Tris(&'a [[usize; 3]]),
}

impl<'a> CellsRef<'a> {
    /// The cells of a mesh.
    pub fn of(mesh: &'a Mesh) -> Self {
        match mesh {
            Mesh::Tet(m) if m.order() == 2 => CellsRef::Tets10(m.elements10()),
            Mesh::Tet(m) => CellsRef::Tets(&m.tets),
            Mesh::Tri(m) => CellsRef::Tris(&m.tris),
        }
    }

    fn len(&self) -> usize {
        match self {
            CellsRef::Tets(t) => t.len(),
            CellsRef::Tets10(t) => t.len(),
            CellsRef::Tris(t) => t.len(),
        }
    }

    fn per_cell(&self) -> usize {
        match self {
            CellsRef::Tets(_) => 4,
            CellsRef::Tets10(_) => 10,
            CellsRef::Tris(_) => 3,
        }
    }

    fn vtk_type(&self) -> u8 {
        match self {
            CellsRef::Tets(_) => 10,
            CellsRef::Tets10(_) => 24,
            CellsRef::Tris(_) => 5,
        }
    }

    fn flat(&self) -> Box<dyn Iterator<Item = usize> + '_> {
        match self {
            CellsRef::Tets(t) => Box::new(t.iter().flatten().copied()),
            CellsRef::Tets10(t) => Box::new(t.iter().flatten().copied()),
            CellsRef::Tris(t) => Box::new(t.iter().flatten().copied()),
        }
    }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> MeshError + '_ {
    move |cause| MeshError::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// Escapes text for an XML attribute value.
fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// Writes `nodes`, `cells` and 3-component `point_data` arrays (name, one
/// vector per node) to a `.vtu` file at `path`.
///
/// Fails, writing nothing, if a cell refers to a node that does not exist or
/// a point-data array does not have one value per node.
pub fn write_vtu(
    path: &Path,
    nodes: &[Vec3],
    cells: CellsRef<'_>,
    point_data: &[(&str, &[Vec3])],
) -> Result<(), MeshError> {
    let origin = path.display().to_string();
    let n = nodes.len();
    if let Some((k, bad)) = cells.flat().enumerate().find(|&(_, i)| i >= n) {
        return Err(MeshError::invalid(
            origin,
            format!(
                "cannot write: cell {} refers to node {bad}, but there are {n} nodes",
                k / cells.per_cell()
            ),
        ));
    }
    for (name, data) in point_data {
        if data.len() != n {
            return Err(MeshError::invalid(
                origin,
                format!(
                    "cannot write: point data '{name}' has {} values for {n} nodes",
                    data.len()
                ),
            ));
        }
    }

    let nc = cells.len();
    let vec_bytes = 8 + 24 * n as u64;
    let conn_bytes = 8 + 8 * (nc * cells.per_cell()) as u64;
    let off_bytes = 8 + 8 * nc as u64;
    let mut offset = 0u64;
    let mut next = |size: u64| {
        let o = offset;
        offset += size;
        o
    };

    let mut head = String::new();
    head.push_str("<?xml version=\"1.0\"?>\n");
    head.push_str("<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n");
    head.push_str("  <UnstructuredGrid>\n");
    head.push_str(&format!(
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{nc}\">\n"
    ));
    head.push_str("      <PointData>\n");
    for (name, _) in point_data {
        head.push_str(&format!(
            "        <DataArray type=\"Float64\" Name=\"{}\" NumberOfComponents=\"3\" format=\"appended\" offset=\"{}\"/>\n",
            xml_escape(name),
            next(vec_bytes)
        ));
    }
    head.push_str("      </PointData>\n");
    head.push_str("      <Points>\n");
    head.push_str(&format!(
        "        <DataArray type=\"Float64\" Name=\"Points\" NumberOfComponents=\"3\" format=\"appended\" offset=\"{}\"/>\n",
        next(vec_bytes)
    ));
    head.push_str("      </Points>\n");
    head.push_str("      <Cells>\n");
    head.push_str(&format!(
        "        <DataArray type=\"Int64\" Name=\"connectivity\" format=\"appended\" offset=\"{}\"/>\n",
        next(conn_bytes)
    ));
    head.push_str(&format!(
        "        <DataArray type=\"Int64\" Name=\"offsets\" format=\"appended\" offset=\"{}\"/>\n",
        next(off_bytes)
    ));
    head.push_str(&format!(
        "        <DataArray type=\"UInt8\" Name=\"types\" format=\"appended\" offset=\"{}\"/>\n",
        next(8 + nc as u64)
    ));
    head.push_str("      </Cells>\n");
    head.push_str("    </Piece>\n");
    head.push_str("  </UnstructuredGrid>\n");
    head.push_str("  <AppendedData encoding=\"raw\">\n   _");

    let file = std::fs::File::create(path).map_err(io_err(path))?;
    let mut w = std::io::BufWriter::new(file);
    let write_vecs =
        |w: &mut std::io::BufWriter<std::fs::File>, v: &[Vec3]| -> std::io::Result<()> {
            w.write_all(&(24 * v.len() as u64).to_le_bytes())?;
            for p in v {
                for c in 0..3 {
                    w.write_all(&p[c].to_le_bytes())?;
                }
            }
            Ok(())
        };
    (|| -> std::io::Result<()> {
        w.write_all(head.as_bytes())?;
        for (_, data) in point_data {
            write_vecs(&mut w, data)?;
        }
        write_vecs(&mut w, nodes)?;
        w.write_all(&(conn_bytes - 8).to_le_bytes())?;
        for i in cells.flat() {
            w.write_all(&(i as i64).to_le_bytes())?;
        }
        w.write_all(&(off_bytes - 8).to_le_bytes())?;
        for c in 1..=nc {
            w.write_all(&((c * cells.per_cell()) as i64).to_le_bytes())?;
        }
        w.write_all(&(nc as u64).to_le_bytes())?;
        w.write_all(&vec![cells.vtk_type(); nc])?;
        w.write_all(b"\n  </AppendedData>\n</VTKFile>\n")?;
        w.flush()
    })()
    .map_err(io_err(path))
}

/// Writes a ParaView `.pvd` collection listing `(time, file)` entries;
/// each file path is written as given (normally relative to the `.pvd`).
pub fn write_pvd(path: &Path, entries: &[(f64, &Path)]) -> Result<(), MeshError> {
    let mut s = String::new();
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str("<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n");
    s.push_str("  <Collection>\n");
    for (t, file) in entries {
        // `{:e}` keeps the exact value in a compact form ParaView parses.
        s.push_str(&format!(
            "    <DataSet timestep=\"{t:e}\" group=\"\" part=\"0\" file=\"{}\"/>\n",
            xml_escape(&file.to_string_lossy().replace('\\', "/"))
        ));
    }
    s.push_str("  </Collection>\n");
    s.push_str("</VTKFile>\n");
    std::fs::write(path, s).map_err(io_err(path))
}
