//! Integration tests of `vesselsim_io::mesh`: every third-party mesh in
//! `config/meshes/` loads with the counts and extents its SOURCE.txt states;
//! small hand-written files in every text format (and a few binary ones)
//! read back exactly; bad files fail with errors naming the file and the
//! place; `write_vtu` → `read_mesh` round-trips.

use std::path::{Path, PathBuf};
use vesselsim::mesh::{Mesh, MeshError};
use vesselsim::Vec3;
use vesselsim_io::mesh::{read_mesh, write_pvd, write_vtu, CellsRef};

fn meshes_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config/meshes")
}

fn load(rel: &str) -> Mesh {
    let p = meshes_dir().join(rel);
    read_mesh(&p).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn tri(m: Mesh) -> vesselsim::mesh::TriMesh {
    match m {
        Mesh::Tri(t) => t,
        Mesh::Tet(t) => panic!("expected triangles, got {} tets", t.tets.len()),
    }
}

fn tet(m: Mesh) -> vesselsim::mesh::TetMesh {
    match m {
        Mesh::Tet(t) => t,
        Mesh::Tri(t) => panic!("expected tets, got {} triangles", t.tris.len()),
    }
}

/// A unique scratch file in the temp dir.
fn tmp(name: &str) -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!("vesselsim-mesh-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A subfolder per call keeps the file name itself as given (errors are
    // checked for it) while no two tests share a file.
    let sub = dir.join(N.fetch_add(1, Ordering::Relaxed).to_string());
    std::fs::create_dir_all(&sub).unwrap();
    sub.join(name)
}

fn write(name: &str, content: impl AsRef<[u8]>) -> PathBuf {
    let p = tmp(name);
    std::fs::write(&p, content).unwrap();
    p
}

fn err(path: &Path) -> String {
    match read_mesh(path) {
        Ok(m) => panic!(
            "{}: expected an error, read {} elements",
            path.display(),
            m.num_elements()
        ),
        Err(e) => e.to_string(),
    }
}

fn assert_err_mentions(path: &Path, parts: &[&str]) {
    let msg = err(path);
    let fname = path.file_name().unwrap().to_str().unwrap();
    assert!(msg.contains(fname), "error does not name the file: {msg}");
    for p in parts {
        assert!(msg.contains(p), "error lacks '{p}': {msg}");
    }
}

fn close(a: Vec3, b: [f64; 3]) -> bool {
    (a - Vec3::new(b[0], b[1], b[2])).norm() < 1e-12
}

/// Checks every element index is in range (readers must guarantee it).
fn indices_in_range(m: &Mesh) {
    let n = m.nodes().len();
    match m {
        Mesh::Tet(t) => assert!(t.tets.iter().flatten().all(|&i| i < n)),
        Mesh::Tri(t) => assert!(t.tris.iter().flatten().all(|&i| i < n)),
    }
}

// ---------------------------------------------------------------------
// Real meshes (facts from each folder's SOURCE.txt)
// ---------------------------------------------------------------------

#[test]
fn source_files_are_copied_with_meshes() {
    for d in [
        "beamadapter_vessels",
        "svfsi_pipe_wall_tet",
        "vmtk_abdominal_aorta_bifurcation",
    ] {
        assert!(meshes_dir().join(d).join("SOURCE.txt").is_file(), "{d}");
    }
}

#[test]
fn svfsi_pipe_wall_tets() {
    let m = load("svfsi_pipe_wall_tet/mesh-complete.mesh.vtu");
    indices_in_range(&m);
    let m = tet(m);
    assert_eq!(m.nodes.len(), 22377);
    assert_eq!(m.tets.len(), 85220);
    let tol = 1e-3;
    let (mut zmin, mut zmax, mut rmin, mut rmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in &m.nodes {
        zmin = zmin.min(p.z);
        zmax = zmax.max(p.z);
        let r = (p.x * p.x + p.y * p.y).sqrt();
        rmin = rmin.min(r);
        rmax = rmax.max(r);
    }
    assert!(
        zmin.abs() < tol && (zmax - 10.0).abs() < tol,
        "z {zmin}..{zmax}"
    );
    assert!(
        (rmin - 1.0).abs() < tol && (rmax - 1.2).abs() < tol,
        "r {rmin}..{rmax}"
    );
}

#[test]
fn svfsi_face_meshes_are_triangles() {
    // Counts are the files' own NumberOfPoints / NumberOfPolys.
    for (f, n, t, r) in [
        ("wall_inner.vtp", 7294, 14460, Some(1.0)),
        ("wall_outer.vtp", 8705, 17258, Some(1.2)),
        ("wall_inlet.vtp", 223, 306, None),
        ("wall_outlet.vtp", 222, 304, None),
    ] {
        let m = load(&format!("svfsi_pipe_wall_tet/{f}"));
        indices_in_range(&m);
        let m = tri(m);
        assert_eq!((m.nodes.len(), m.tris.len()), (n, t), "{f}");
        if let Some(r) = r {
            for p in &m.nodes {
                let pr = (p.x * p.x + p.y * p.y).sqrt();
                assert!((pr - r).abs() < 1e-3, "{f}: radius {pr}");
            }
        }
    }
    // The end faces are annuli at z = 0 and z = 10.
    let inlet = tri(load("svfsi_pipe_wall_tet/wall_inlet.vtp"));
    let outlet = tri(load("svfsi_pipe_wall_tet/wall_outlet.vtp"));
    let zs = |m: &vesselsim::mesh::TriMesh| {
        m.nodes.iter().map(|p| p.z).sum::<f64>() / m.nodes.len() as f64
    };
    let (zi, zo) = (zs(&inlet), zs(&outlet));
    assert!(
        (zi.min(zo)).abs() < 1e-3 && (zi.max(zo) - 10.0).abs() < 1e-3,
        "{zi} {zo}"
    );
}

#[test]
fn carotids_stl_welds() {
    let m = load("beamadapter_vessels/carotids.stl");
    indices_in_range(&m);
    let m = tri(m);
    assert_eq!((m.nodes.len(), m.tris.len()), (1164, 2289));
    // bbox [-9.8,-83.3,-5.3]-[20.5,0.8,42.0]
    let lo = m.nodes.iter().fold(Vec3::repeat(f64::MAX), |a, p| a.inf(p));
    let hi = m.nodes.iter().fold(Vec3::repeat(f64::MIN), |a, p| a.sup(p));
    for (a, b) in lo.iter().zip([-9.8, -83.3, -5.3]) {
        assert!((a - b).abs() < 0.06, "lo {lo:?}");
    }
    for (a, b) in hi.iter().zip([20.5, 0.8, 42.0]) {
        assert!((a - b).abs() < 0.06, "hi {hi:?}");
    }
}

#[test]
fn aorta_stl_welds() {
    let m = tri(load(
        "vmtk_abdominal_aorta_bifurcation/aorta-surface-open-ends.stl",
    ));
    assert_eq!((m.nodes.len(), m.tris.len()), (6068, 11887));
    let lo = m.nodes.iter().fold(Vec3::repeat(f64::MAX), |a, p| a.inf(p));
    let hi = m.nodes.iter().fold(Vec3::repeat(f64::MIN), |a, p| a.sup(p));
    for (a, b) in lo
        .iter()
        .chain(hi.iter())
        .zip([205.7, 101.0, 12.5, 239.9, 179.0, 35.2])
    {
        assert!((a - b).abs() < 0.06, "bbox {lo:?} {hi:?}");
    }
}

#[test]
fn obj_surfaces() {
    let m = load("beamadapter_vessels/phantom.obj");
    indices_in_range(&m);
    let m = tri(m);
    assert_eq!((m.nodes.len(), m.tris.len()), (3220, 6392));
    let m = load("beamadapter_vessels/aneurysm3d_surface.obj");
    indices_in_range(&m);
    let m = tri(m);
    assert_eq!((m.nodes.len(), m.tris.len()), (3204, 6404));
}

#[test]
fn decimated_aorta_vtp() {
    let m =
        load("vmtk_abdominal_aorta_bifurcation/test_vmtksurfacedecimation_test_default_params.vtp");
    indices_in_range(&m);
    let m = tri(m);
    assert_eq!((m.nodes.len(), m.tris.len()), (3235, 6466));
    // Closed surface: every edge is shared by exactly two triangles.
    assert!(m.boundary_edges().is_empty());
}

#[test]
fn centerline_has_no_surface() {
    let p = meshes_dir().join("vmtk_abdominal_aorta_bifurcation/aorta-centerline.vtp");
    let msg = err(&p);
    assert!(msg.contains("aorta-centerline.vtp"), "{msg}");
    assert!(msg.contains("no tetrahedra or triangles"), "{msg}");
    assert!(msg.contains("polyline"), "{msg}");
}

// ---------------------------------------------------------------------
// Small hand-written files
// ---------------------------------------------------------------------

/// Two tets sharing face (1,2,3); nodes 0..5.
const P5: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [1.0, 0.0, 0.0],
    [0.0, 1.0, 0.0],
    [0.0, 0.0, 1.0],
    [1.0, 1.0, 1.0],
];

fn check_two_tets(m: Mesh, tets: [[usize; 4]; 2]) {
    let m = tet(m);
    assert_eq!(m.nodes.len(), 5);
    for (p, q) in m.nodes.iter().zip(P5) {
        assert!(close(*p, q), "{p:?} vs {q:?}");
    }
    assert_eq!(m.tets, tets);
}

#[test]
fn gmsh22_ascii() {
    // Tags deliberately sparse and out of order; a line and triangle are
    // ignored because tets are present.
    let s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$PhysicalNames\n1\n3 1 \"wall\"\n$EndPhysicalNames\n\
$Nodes\n5\n10 0 0 0\n7 1 0 0\n30 0 1 0\n4 0 0 1\n99 1 1 1\n$EndNodes\n\
$Elements\n4\n1 1 2 0 1 10 7\n2 2 2 0 1 10 7 30\n3 4 2 1 1 10 7 30 4\n4 4 2 1 1 7 30 4 99\n$EndElements\n";
    let p = write("two.msh", s);
    check_two_tets(read_mesh(&p).unwrap(), [[0, 1, 2, 3], [1, 2, 3, 4]]);

    // Triangles only -> Tri.
    let s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 1 1 0\n$EndNodes\n\
$Elements\n2\n1 2 0 1 2 3\n2 2 0 2 4 3\n$EndElements\n";
    let m = tri(read_mesh(&write("tris.msh", s)).unwrap());
    assert_eq!(m.tris, vec![[0, 1, 2], [1, 3, 2]]);
}

#[test]
fn gmsh41_ascii() {
    let s = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$Entities\n0 0 0 1\n1 0 0 0 1 1 1 0 0\n$EndEntities\n\
$Nodes\n2 5 1 50\n3 1 0 3\n50\n2\n3\n0 0 0\n1 0 0\n0 1 0\n3 1 0 2\n4\n5\n0 0 1\n1 1 1\n$EndNodes\n\
$Elements\n2 3 1 3\n2 1 2 1\n1 50 2 3\n3 1 4 2\n2 50 2 3 4\n3 2 3 4 5\n$EndElements\n";
    let p = write("two41.msh", s);
    check_two_tets(read_mesh(&p).unwrap(), [[0, 1, 2, 3], [1, 2, 3, 4]]);
}

#[test]
fn gmsh41_binary() {
    let mut b: Vec<u8> = b"$MeshFormat\n4.1 1 8\n".to_vec();
    b.extend(1i32.to_le_bytes());
    b.extend(b"\n$EndMeshFormat\n$Nodes\n");
    for v in [1u64, 5, 1, 5] {
        b.extend(v.to_le_bytes());
    }
    for v in [3i32, 1, 0] {
        b.extend(v.to_le_bytes());
    }
    b.extend(5u64.to_le_bytes());
    for t in 1u64..=5 {
        b.extend(t.to_le_bytes());
    }
    for p in P5 {
        for c in p {
            b.extend(c.to_le_bytes());
        }
    }
    b.extend(b"\n$EndNodes\n$Elements\n");
    for v in [1u64, 2, 1, 2] {
        b.extend(v.to_le_bytes());
    }
    for v in [3i32, 1, 4] {
        b.extend(v.to_le_bytes());
    }
    b.extend(2u64.to_le_bytes());
    for e in [[1u64, 1, 2, 3, 4], [2, 2, 3, 4, 5]] {
        for v in e {
            b.extend(v.to_le_bytes());
        }
    }
    b.extend(b"\n$EndElements\n");
    let p = write("bin41.msh", b);
    check_two_tets(read_mesh(&p).unwrap(), [[0, 1, 2, 3], [1, 2, 3, 4]]);
}

#[test]
fn legacy_vtk_ascii_unstructured_and_polydata() {
    let s =
        "# vtk DataFile Version 3.0\ntwo tets\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 5 double\n\
0 0 0 1 0 0 0 1 0\n0 0 1 1 1 1\nCELLS 3 13\n4 0 1 2 3\n4 1 2 3 4\n2 0 4\nCELL_TYPES 3\n10\n10\n3\n\
POINT_DATA 5\nSCALARS s float 1\nLOOKUP_TABLE default\n0 1 2 3 4\n";
    let p = write("two.vtk", s);
    check_two_tets(read_mesh(&p).unwrap(), [[0, 1, 2, 3], [1, 2, 3, 4]]);

    // Version 5.1 OFFSETS/CONNECTIVITY layout.
    let s = "# vtk DataFile Version 5.1\ntwo tets\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 5 float\n\
0 0 0 1 0 0 0 1 0 0 0 1 1 1 1\nCELLS 3 8\nOFFSETS vtktypeint64\n0 4 8\nCONNECTIVITY vtktypeint64\n0 1 2 3 1 2 3 4\n\
CELL_TYPES 2\n10\n10\n";
    check_two_tets(
        read_mesh(&write("two51.vtk", s)).unwrap(),
        [[0, 1, 2, 3], [1, 2, 3, 4]],
    );

    // POLYDATA with a quad, split by a fan.
    let s = "# vtk DataFile Version 3.0\nquad\nASCII\nDATASET POLYDATA\nPOINTS 4 float\n0 0 0 1 0 0 1 1 0 0 1 0\n\
POLYGONS 1 5\n4 0 1 2 3\n";
    let m = tri(read_mesh(&write("quad.vtk", s)).unwrap());
    assert_eq!(m.tris, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn legacy_vtk_binary() {
    let mut b: Vec<u8> =
        b"# vtk DataFile Version 3.0\nbin\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 5 double\n"
            .to_vec();
    for p in P5 {
        for c in p {
            b.extend(c.to_be_bytes());
        }
    }
    b.extend(b"\nCELLS 2 10\n");
    for v in [4i32, 0, 1, 2, 3, 4, 1, 2, 3, 4] {
        b.extend(v.to_be_bytes());
    }
    b.extend(b"\nCELL_TYPES 2\n");
    for v in [10i32, 10] {
        b.extend(v.to_be_bytes());
    }
    b.push(b'\n');
    let p = write("bin.vtk", b);
    check_two_tets(read_mesh(&p).unwrap(), [[0, 1, 2, 3], [1, 2, 3, 4]]);
}

fn b64(bytes: &[u8]) -> String {
    const A: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in bytes.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(A[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

#[test]
fn xml_vtu_ascii_and_base64_uint64() {
    let s = r#"<?xml version="1.0"?>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
  <UnstructuredGrid>
    <Piece NumberOfPoints="5" NumberOfCells="2">
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii">
          0 0 0 1 0 0 0 1 0 0 0 1 1 1 1
        </DataArray>
      </Points>
      <Cells>
        <DataArray type="Int32" Name="connectivity" format="ascii">0 1 2 3 1 2 3 4</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">4 8</DataArray>
        <DataArray type="UInt8" Name="types" format="ascii">10 10</DataArray>
      </Cells>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"#;
    check_two_tets(
        read_mesh(&write("ascii.vtu", s)).unwrap(),
        [[0, 1, 2, 3], [1, 2, 3, 4]],
    );

    // What an XML reader must take and the hand-written tokenizer did not:
    // a CDATA section (its data was skipped with it), character references
    // in an attribute (left escaped), a comment inside an array's numbers
    // (read as a number); and a comment holding markup, and a DOCTYPE.
    let s = r#"<?xml version="1.0"?>
<!DOCTYPE VTKFile>
<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">
  <!-- a piece: <Piece NumberOfPoints="1"> </Piece> -->
  <UnstructuredGrid>
    <Piece NumberOfPoints="5" NumberOfCells="2">
      <Points>
        <DataArray type="Float32" NumberOfComponents="3" format="ascii"><![CDATA[
          0 0 0 1 0 0 0 1 0 0 0 1 1 1 1
        ]]></DataArray>
      </Points>
      <Cells>
        <DataArray type="Int32" Name="&#99;onnectivity" format="ascii">0 1 2 3 1 2 3 4</DataArray>
        <DataArray type="Int32" Name="offsets" format="ascii">4 <!-- then --> 8</DataArray>
        <DataArray type="UInt8" Name="t&#x79;pes" format="ascii">10 10</DataArray>
      </Cells>
    </Piece>
  </UnstructuredGrid>
</VTKFile>
"#;
    check_two_tets(
        read_mesh(&write("xml_features.vtu", s)).unwrap(),
        [[0, 1, 2, 3], [1, 2, 3, 4]],
    );

    // format="binary", header_type UInt64, uncompressed.
    let arr = |payload: Vec<u8>| {
        let mut b = (payload.len() as u64).to_le_bytes().to_vec();
        b.extend(payload);
        b64(&b)
    };
    let pts: Vec<u8> = P5.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    let conn: Vec<u8> = [0i64, 1, 2, 3, 1, 2, 3, 4]
        .iter()
        .flat_map(|c| c.to_le_bytes())
        .collect();
    let offs: Vec<u8> = [4i64, 8].iter().flat_map(|c| c.to_le_bytes()).collect();
    let s = format!(
        r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" header_type="UInt64">
<UnstructuredGrid><Piece NumberOfPoints="5" NumberOfCells="2">
<Points><DataArray type="Float64" NumberOfComponents="3" format="binary">{}</DataArray></Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="binary">{}</DataArray>
<DataArray type="Int64" Name="offsets" format="binary">{}</DataArray>
<DataArray type="UInt8" Name="types" format="binary">{}</DataArray>
</Cells></Piece></UnstructuredGrid></VTKFile>"#,
        arr(pts),
        arr(conn),
        arr(offs),
        arr(vec![10, 10])
    );
    check_two_tets(
        read_mesh(&write("b64.vtu", s)).unwrap(),
        [[0, 1, 2, 3], [1, 2, 3, 4]],
    );
}

#[test]
fn obj_small() {
    let s = "# two triangles\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0.5\nvn 0 0 1\ng a\nusemtl\tDefault\nf 1//1 2//1 3//1\ng b\nf -4 -2 -1\n";
    let m = tri(read_mesh(&write("two.obj", s)).unwrap());
    assert_eq!(m.nodes.len(), 4);
    assert!(close(m.nodes[3], [0.0, 1.0, 0.5]));
    assert_eq!(m.tris, vec![[0, 1, 2], [0, 2, 3]]);
    // A quad face is split by a fan.
    let s = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2/2 3/3 4/4\n";
    let m = tri(read_mesh(&write("quad.obj", s)).unwrap());
    assert_eq!(m.tris, vec![[0, 1, 2], [0, 2, 3]]);
}

#[test]
fn stl_ascii_and_binary_weld() {
    let s = "solid two\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n   vertex 1 1 0\n  endloop\n endfacet\n\
 facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 1 0\n   vertex 0 1 0.25\n  endloop\n endfacet\nendsolid two\n";
    let m = tri(read_mesh(&write("two.stl", s)).unwrap());
    assert_eq!(m.nodes.len(), 4);
    assert_eq!(m.tris, vec![[0, 1, 2], [0, 2, 3]]);
    assert!(close(m.nodes[3], [0.0, 1.0, 0.25]));

    // Binary, with a header that starts with "solid" as many exporters write.
    let mut b = vec![b' '; 80];
    b[..11].copy_from_slice(b"solid trick");
    b.extend(2u32.to_le_bytes());
    for t in [
        [[0f32, 0., 0.], [1., 0., 0.], [1., 1., 0.]],
        [[0., 0., 0.], [1., 1., 0.], [-0., 1., 0.]],
    ] {
        b.extend([0u8; 12]);
        for v in t {
            for c in v {
                b.extend(c.to_le_bytes());
            }
        }
        b.extend([0u8; 2]);
    }
    let m = tri(read_mesh(&write("bin.stl", b)).unwrap());
    assert_eq!(m.nodes.len(), 4);
    assert_eq!(m.tris, vec![[0, 1, 2], [0, 2, 3]]);
}

// ---------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------

#[test]
fn missing_file_and_unknown_extension() {
    let p = tmp("nothing-here.msh");
    match read_mesh(&p) {
        Err(MeshError::Io { path, .. }) => assert_eq!(path, p),
        other => panic!("expected Io error, got {other:?}"),
    }
    assert!(err(&p).contains("nothing-here.msh"));
    let p = write("mesh.ply", "ply\n");
    match read_mesh(&p) {
        Err(MeshError::UnsupportedFormat { extension, .. }) => assert_eq!(extension, "ply"),
        other => panic!("expected UnsupportedFormat, got {other:?}"),
    }
    assert_err_mentions(&p, &["ply"]);
}

#[test]
fn truncated_files() {
    let s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n5\n1 0 0 0\n2 1 0 0\n3 0 1";
    assert_err_mentions(&write("trunc.msh", s), &["end of file"]);
    let s = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n";
    assert_err_mentions(&write("trunc41.msh", s), &["end of file"]);
    let s = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 5 float\n0 0 0 1 0 0\n";
    assert_err_mentions(
        &write("trunc.vtk", s),
        &["end of file", "point coordinates"],
    );
    let s = "solid x\n facet normal 0 0 1\n  outer loop\n   vertex 0 0 0\n   vertex 1 0 0\n";
    assert_err_mentions(&write("trunc.stl", s), &["end of file", "facet 0"]);
    let mut b = vec![0u8; 80];
    b.extend(3u32.to_le_bytes());
    b.extend([0u8; 70]);
    assert_err_mentions(&write("truncbin.stl", b), &["3 triangles", "truncated"]);
    // XML cut in the middle.
    let real = std::fs::read(meshes_dir().join(
        "vmtk_abdominal_aorta_bifurcation/test_vmtksurfacedecimation_test_default_params.vtp",
    ))
    .unwrap();
    assert_err_mentions(
        &write("trunc.vtp", &real[..real.len() / 2]),
        &["end of file"],
    );
    // Raw appended binary cut short.
    let real = std::fs::read(meshes_dir().join("svfsi_pipe_wall_tet/wall_inlet.vtp")).unwrap();
    let _ = err(&write("trunc_raw.vtp", &real[..real.len() - 500]));
    // Empty OBJ.
    assert_err_mentions(&write("empty.obj", ""), &["no tetrahedra or triangles"]);
}

#[test]
fn index_out_of_range() {
    let s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n\
$Elements\n2\n1 4 0 1 2 3 4\n2 4 0 1 2 3 9\n$EndElements\n";
    assert_err_mentions(
        &write("oob.msh", s),
        &["element 1", "node tag 9", "line 14"],
    );
    let s = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n\
$Elements\n1 2 1 2\n3 1 4 2\n1 1 2 3 4\n2 1 2 3 7\n$EndElements\n";
    assert_err_mentions(
        &write("oob41.msh", s),
        &["element 1", "node tag 7", "line 20"],
    );
    let s = "# vtk DataFile Version 3.0\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\n\
CELLS 2 10\n4 0 1 2 3\n4 0 1 2 4\nCELL_TYPES 2\n10 10\n";
    assert_err_mentions(&write("oob.vtk", s), &["cell 1", "point 4", "4 points"]);
    let s = r#"<VTKFile type="PolyData" version="0.1">
<PolyData><Piece NumberOfPoints="3" NumberOfPolys="2">
<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">0 0 0 1 0 0 0 1 0</DataArray></Points>
<Polys><DataArray type="Int64" Name="connectivity" format="ascii">0 1 2 0 2 5</DataArray>
<DataArray type="Int64" Name="offsets" format="ascii">3 6</DataArray></Polys>
</Piece></PolyData></VTKFile>"#;
    assert_err_mentions(&write("oob.vtp", s), &["cell 1", "point 5"]);
    let s = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n";
    assert_err_mentions(&write("oob.obj", s), &["face 1", "vertex 4", "line 5"]);
    let s = "v 0 0 0\nf 1 2 0\n";
    assert_err_mentions(&write("zero.obj", s), &["face 0", "line 2"]);
}

#[test]
fn garbage_is_an_error_not_a_panic() {
    let bytes: Vec<u8> = (0..4000u32)
        .map(|i| (i.wrapping_mul(2654435761) >> 24) as u8)
        .collect();
    for ext in ["msh", "vtk", "vtu", "vtp", "stl", "obj"] {
        let p = write(&format!("garbage.{ext}"), &bytes);
        let _ = read_mesh(&p); // must not panic
    }
    let s = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n1\n1 0 0 x\n$EndNodes\n";
    assert_err_mentions(&write("badnum.msh", s), &["line 6", "'x'"]);
}

// ---------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------

#[test]
fn write_vtu_round_trip() {
    let nodes: Vec<Vec3> = P5
        .iter()
        .map(|p| Vec3::new(p[0], p[1], p[2]) * 0.1234567890123)
        .collect();
    let tets = [[0usize, 1, 2, 3], [1, 2, 3, 4]];
    let disp: Vec<Vec3> = (0..5).map(|i| Vec3::new(i as f64, -1.0, 1e-9)).collect();
    let p = tmp("frame_0000.vtu");
    write_vtu(
        &p,
        &nodes,
        CellsRef::Tets(&tets),
        &[("displacement", &disp), ("velocity", &disp)],
    )
    .unwrap();
    let m = tet(read_mesh(&p).unwrap());
    assert_eq!(m.nodes, nodes, "Float64 points must be exact");
    assert_eq!(m.tets, tets.to_vec());

    let tris = [[0usize, 1, 2], [1, 3, 2]];
    let q = p.with_file_name("frame_0001.vtu");
    write_vtu(&q, &nodes[..4], CellsRef::Tris(&tris), &[]).unwrap();
    let back = read_mesh(&q).unwrap();
    let m = tri(back.clone());
    assert_eq!(m.tris, tris.to_vec());
    // CellsRef::of round-trips a mesh read from disk.
    let r = p.with_file_name("again.vtu");
    write_vtu(&r, back.nodes(), CellsRef::of(&back), &[]).unwrap();
    assert_eq!(tri(read_mesh(&r).unwrap()).tris, tris.to_vec());

    // Bad input is refused.
    assert!(write_vtu(&r, &nodes[..3], CellsRef::Tris(&tris), &[]).is_err());
    assert!(write_vtu(&r, &nodes, CellsRef::Tets(&tets), &[("d", &disp[..2])]).is_err());

    let pvd = p.with_file_name("series.pvd");
    write_pvd(
        &pvd,
        &[
            (0.0, Path::new("frame_0000.vtu")),
            (0.001, Path::new("frame_0001.vtu")),
        ],
    )
    .unwrap();
    let text = std::fs::read_to_string(&pvd).unwrap();
    assert!(text.contains("type=\"Collection\""));
    assert!(text.contains("file=\"frame_0001.vtu\""));
    assert!(text.contains("timestep=\"1e-3\""), "{text}");
}

#[test]
fn corrupted_real_files_do_not_panic() {
    // Truncations and byte flips of small real files (and of small written
    // ones) must give errors or meshes, never panics.
    let mut files: Vec<(String, Vec<u8>)> = [
        "svfsi_pipe_wall_tet/wall_inlet.vtp",
        "vmtk_abdominal_aorta_bifurcation/aorta-centerline.vtp",
        "beamadapter_vessels/carotids.stl",
    ]
    .iter()
    .map(|f| {
        (
            f.rsplit('.').next().unwrap().to_string(),
            std::fs::read(meshes_dir().join(f)).unwrap(),
        )
    })
    .collect();
    let nodes: Vec<Vec3> = P5.iter().map(|p| Vec3::new(p[0], p[1], p[2])).collect();
    let p = tmp("small.vtu");
    write_vtu(
        &p,
        &nodes,
        CellsRef::Tets(&[[0, 1, 2, 3], [1, 2, 3, 4]]),
        &[],
    )
    .unwrap();
    files.push(("vtu".into(), std::fs::read(&p).unwrap()));
    for (ext, text) in [
        ("msh", "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n$Elements\n1\n1 4 0 1 2 3 4\n$EndElements\n"),
        ("msh", "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 4 1 4\n3 1 0 4\n1\n2\n3\n4\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n$EndNodes\n$Elements\n1 1 1 1\n3 1 4 1\n1 1 2 3 4\n$EndElements\n"),
        ("vtk", "# vtk DataFile Version 5.1\nt\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 float\n0 0 0 1 0 0 0 1 0 0 0 1\nCELLS 2 4\nOFFSETS vtktypeint64\n0 4\nCONNECTIVITY vtktypeint64\n0 1 2 3\nCELL_TYPES 1\n10\n"),
        ("obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3 4\nf -1 -2 -3\n"),
        ("stl", "solid a\nfacet normal 0 0 1\nouter loop\nvertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\nendloop\nendfacet\nendsolid a\n"),
    ] {
        files.push((ext.to_string(), text.as_bytes().to_vec()));
    }
    let mut state = 12345u64;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 33) as usize
    };
    for (ext, bytes) in &files {
        let p = tmp(&format!("corrupt.{ext}"));
        for k in 0..60 {
            let mut b = bytes.clone();
            if k % 2 == 0 {
                b.truncate(rnd() % bytes.len());
            } else {
                for _ in 0..8 {
                    let i = rnd() % b.len();
                    b[i] = rnd() as u8;
                }
            }
            std::fs::write(&p, &b).unwrap();
            if let Ok(m) = read_mesh(&p) {
                indices_in_range(&m);
            }
        }
    }
}

/// Issue 14: a zlib array whose header announces more than the mesh it
/// describes holds, or more than its bytes can inflate to (a "zip bomb"),
/// is refused before anything is inflated, naming the file and the sizes;
/// before, a 262 KB file took 1 GB of memory on its way to an error, and
/// an honest 1000:1 bomb could still take 1000× its size.
#[test]
fn a_zlib_array_announcing_more_than_it_can_inflate_is_refused_before_inflating() {
    use std::io::Write;
    // 64 KiB of zeros, compressed: ~100 bytes.
    let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::best());
    z.write_all(&[0u8; 65536]).unwrap();
    let block = z.finish().unwrap();
    let file = |name: &str, announced: u32, points: u64| {
        // One block (UInt32 header: blocks, block size, last block size,
        // compressed size).
        let mut b = Vec::new();
        for w in [1u32, announced, announced, block.len() as u32] {
            b.extend(w.to_le_bytes());
        }
        b.extend(&block);
        let s = format!(
            r#"<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" compressor="vtkZLibDataCompressor">
<UnstructuredGrid><Piece NumberOfPoints="{points}" NumberOfCells="2">
<Points><DataArray type="Float64" NumberOfComponents="3" format="binary">{}</DataArray></Points>
<Cells>
<DataArray type="Int64" Name="connectivity" format="ascii">0 1 2 3 1 2 3 4</DataArray>
<DataArray type="Int64" Name="offsets" format="ascii">4 8</DataArray>
<DataArray type="UInt8" Name="types" format="ascii">10 10</DataArray>
</Cells></Piece></UnstructuredGrid></VTKFile>"#,
            b64(&b)
        );
        let path = write(name, s);
        read_mesh(&path).unwrap_err().to_string()
    };
    // 1 GiB announced for 5 points (120 bytes of Float64 × 3).
    let e = file("bomb.vtu", 1 << 30, 5);
    assert!(e.contains("bomb.vtu"), "{e}");
    assert!(
        e.contains("announces 1073741824 bytes, expected 120"),
        "{e}"
    );
    // What the block really inflates to (650:1, within zlib's ratio), but
    // still more than 5 points.
    let e = file("honest_bomb.vtu", 65536, 5);
    assert!(e.contains("announces 65536 bytes, expected 120"), "{e}");
    // A header and a point count that agree on 1 GiB, from 100 bytes: past
    // what zlib can make of them.
    let points = (1u64 << 30) / 24;
    let e = file("big_bomb.vtu", (points * 24) as u32, points);
    assert!(e.contains("big_bomb.vtu"), "{e}");
    assert!(e.contains("1032:1"), "{e}");
}
