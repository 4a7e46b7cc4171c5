//! Wall properties from the mesh (`[material]` `{ array, scale }`): the
//! arrays a mesh file carries are read on the right nodes and elements
//! (files written by meshio, an independent writer, and Gmsh ASCII files
//! written to the format's specification), and the physics they give
//! matches analytic answers: a bar of two moduli in series, a membrane
//! strip of two thicknesses in series, the mass of two densities. Bad
//! arrays are refused by file, array, element and value.

use crate::common;

use std::path::{Path, PathBuf};
use std::process::Command;
use vesselsim::mesh::{Mesh, TetMesh};
use vesselsim::physics::linalg::CgSettings;
use vesselsim::physics::statics::solve_static;
use vesselsim::scene;
use vesselsim::{Real, Vec3};
use vesselsim_io::mesh::{read_mesh_file, MeshFile};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vesselsim-props-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const CG: CgSettings = CgSettings {
    max_iterations: 20_000,
    tolerance: 1e-12,
};

/// Writes `spec` through `tests/python/write_mesh_data.py` (meshio) and
/// returns the files it wrote.
fn meshio_write(spec: &serde_json::Value, dir: &Path, stem: &str) -> Vec<PathBuf> {
    let input = dir.join(format!("{stem}.json"));
    std::fs::write(&input, spec.to_string()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/python/write_mesh_data.py");
    let run = Command::new("python3")
        .arg(script)
        .arg(&input)
        .arg(dir.join(stem))
        .output()
        .expect("python3 runs");
    assert!(
        run.status.success(),
        "meshio could not write the mesh (pip install -r tests/requirements.txt): {}",
        String::from_utf8_lossy(&run.stderr)
    );
    String::from_utf8(run.stdout)
        .unwrap()
        .lines()
        .map(PathBuf::from)
        .collect()
}

/// The point value the tests give node `p`: distinct at every node.
fn field(p: Vec3) -> Real {
    1.0 + p.x + 2.0 * p.y + 3.0 * p.z
}

fn array<'a>(arrays: &'a [vesselsim_io::mesh::DataArray], name: &str) -> &'a [Real] {
    &arrays
        .iter()
        .find(|a| a.name == name)
        .unwrap_or_else(|| panic!("no array '{name}'"))
        .values
}

/// Point data lands on its nodes and cell data on its elements, in every
/// format, with the file's triangles (which a tetrahedral mesh drops) and
/// their values dropped with them, and a 3-component array kept whole.
#[test]
fn arrays_written_by_meshio_are_read_on_their_nodes_and_elements() {
    let block = common::box_tet([3, 2, 2], [3.0, 2.0, 2.0]);
    let faces = block.boundary_faces();
    let spec = serde_json::json!({
        "points": block.nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        // The triangles come first, so a reader that kept their cell
        // numbers for the tetrahedra would read the wrong values.
        "cells": [["triangle", faces], ["tetra", block.tets]],
        "point_data": {
            "stiffness": block.nodes.iter().map(|&p| field(p)).collect::<Vec<_>>(),
            "direction": block.nodes.iter().map(|p| [p.x, -p.y, 2.0 * p.z]).collect::<Vec<_>>(),
        },
        "cell_data": {
            "thickness": [
                vec![-1.0; faces.len()],
                (0..block.tets.len()).map(|e| 100.0 + e as Real).collect::<Vec<_>>(),
            ],
        },
    });
    let dir = temp_dir("meshio");
    let files = meshio_write(&spec, &dir, "block");
    assert_eq!(files.len(), 5, "{files:?}");
    for file in files {
        let MeshFile { mesh, arrays, .. } = read_mesh_file(&file).unwrap();
        let Mesh::Tet(t) = &mesh else {
            panic!("{}: not read as tetrahedra", file.display())
        };
        assert_eq!(t.nodes.len(), block.nodes.len(), "{}", file.display());
        assert_eq!(t.tets, block.tets, "{}", file.display());
        // meshio's ASCII .vtu prints 12 significant digits; binary is exact.
        let tol = 1e-10;
        let stiffness = array(&arrays.point_data, "stiffness");
        for (i, p) in block.nodes.iter().enumerate() {
            let want = field(*p);
            assert!(
                (stiffness[i] - want).abs() <= tol * want,
                "{}: node {i}: {} against {want}",
                file.display(),
                stiffness[i]
            );
        }
        let direction = arrays
            .point_data
            .iter()
            .find(|a| a.name == "direction")
            .unwrap();
        assert_eq!(direction.components, 3, "{}", file.display());
        let last = block.nodes.len() - 1;
        let p = block.nodes[last];
        assert!((direction.values[3 * last + 2] - 2.0 * p.z).abs() < tol);
        let thickness = array(&arrays.cell_data, "thickness");
        assert_eq!(thickness.len(), block.tets.len(), "{}", file.display());
        for (e, &v) in thickness.iter().enumerate() {
            let want = 100.0 + e as Real;
            assert!(
                (v - want).abs() <= tol * want,
                "{}: element {e}: {v} against {want}",
                file.display()
            );
        }
    }
}

/// Gmsh ASCII, 2.2 and 4.1, as the format's documentation writes data:
/// node and element tags that are neither 1-based nor in order, a
/// `$NodeData` that leaves a node out (read as NaN there), and time and
/// step tags.
#[test]
fn gmsh_ascii_node_and_element_data_follow_their_tags() {
    let v41 = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n\
$Nodes\n1 5 10 50\n3 1 0 5\n50\n40\n30\n20\n10\n\
0 0 0\n1 0 0\n0 1 0\n0 0 1\n1 1 1\n$EndNodes\n\
$Elements\n2 3 7 9\n2 1 2 1\n8 50 40 30\n3 1 4 2\n9 50 40 30 20\n7 40 30 20 10\n$EndElements\n\
$NodeData\n1\n\"E\"\n1\n0.5\n3\n2\n1\n4\n10 5.5\n20 4.5\n40 2.5\n50 1.5\n$EndNodeData\n\
$ElementData\n1\n\"t\"\n1\n0.0\n3\n0\n1\n3\n7 0.002\n8 9\n9 0.001\n$EndElementData\n";
    let v22 = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n\
$Nodes\n5\n50 0 0 0\n40 1 0 0\n30 0 1 0\n20 0 0 1\n10 1 1 1\n$EndNodes\n\
$Elements\n3\n8 2 2 0 1 50 40 30\n9 4 2 0 1 50 40 30 20\n7 4 2 0 1 40 30 20 10\n$EndElements\n\
$NodeData\n1\n\"E\"\n1\n0.5\n3\n2\n1\n4\n10 5.5\n20 4.5\n40 2.5\n50 1.5\n$EndNodeData\n\
$ElementData\n1\n\"t\"\n1\n0.0\n3\n0\n1\n3\n7 0.002\n8 9\n9 0.001\n$EndElementData\n";
    let dir = temp_dir("gmsh");
    for (name, text) in [("v41.msh", v41), ("v22.msh", v22)] {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        let MeshFile { mesh, arrays, .. } = read_mesh_file(&path).unwrap();
        assert_eq!(mesh.num_elements(), 2, "{name}");
        // Nodes in file order: tags 50, 40, 30, 20, 10; tag 30 has no value.
        let e = array(&arrays.point_data, "E");
        assert_eq!(&e[..2], &[1.5, 2.5], "{name}");
        assert!(e[2].is_nan(), "{name}: a node the view leaves out is NaN");
        assert_eq!(&e[3..], &[4.5, 5.5], "{name}");
        // Tetrahedra in file order: tags 9 then 7; the triangle's 9 is dropped.
        assert_eq!(array(&arrays.cell_data, "t"), &[0.001, 0.002], "{name}");
    }
}

/// Legacy VTK as its specification writes attributes: `SCALARS` with a
/// `LOOKUP_TABLE`, a dataset `FIELD` before the points, and a PolyData
/// whose `CELL_DATA` counts lines before polygons whatever order the file
/// lists them in.
#[test]
fn legacy_vtk_attributes_follow_vtk_cell_numbering() {
    let text = "# vtk DataFile Version 3.0\nstrip\nASCII\nDATASET POLYDATA\n\
FIELD FieldData 1\nTIME 1 1 double\n0.5\n\
POINTS 4 float\n0 0 0 1 0 0 1 1 0 0 1 0\n\
POLYGONS 2 8\n3 0 1 2\n3 0 2 3\n\
LINES 1 3\n2 0 1\n\
POINT_DATA 4\nSCALARS E float 1\nLOOKUP_TABLE default\n1 2 3 4\n\
CELL_DATA 3\nSCALARS t double\nLOOKUP_TABLE default\n7 0.25 0.5\n\
VECTORS v float\n1 0 0 0 1 0 0 0 1\n";
    let dir = temp_dir("legacy");
    let path = dir.join("strip.vtk");
    std::fs::write(&path, text).unwrap();
    let MeshFile { mesh, arrays, .. } = read_mesh_file(&path).unwrap();
    assert_eq!(mesh.num_elements(), 2);
    assert_eq!(array(&arrays.point_data, "E"), &[1.0, 2.0, 3.0, 4.0]);
    // Cell 0 is the line (dropped with its 7); the triangles are cells 1, 2.
    assert_eq!(array(&arrays.cell_data, "t"), &[0.25, 0.5]);
    // Data this reader cannot decode (a string FIELD array) does not cost
    // the mesh; a scene that asks for an array is told why it is missing.
    let strings = text.replace(
        "VECTORS v float\n1 0 0 0 1 0 0 0 1\n",
        "FIELD FieldData 1\nlabel 1 3 string\nline first second\n",
    );
    let odd = dir.join("strings.vtk");
    std::fs::write(&odd, strings).unwrap();
    let read = read_mesh_file(&odd).unwrap();
    assert_eq!(read.mesh.num_elements(), 2);
    assert!(read.arrays.unreadable.is_some(), "{:?}", read.arrays);
    let scene_text = format!(
        "[mesh]\nfile = \"{}\"\n[material]\nyoung_modulus = {{ array = \"label\" }}\npoisson_ratio = 0.3\ndensity = 1000.0\nthickness = 0.001\n[model]\nkind = \"fem-linear\"\n[solver]\ndt = 1e-3\n[[fixed]]\nselect = {{ all = true }}\n",
        odd.display()
    );
    let e = scene::build("odd.toml", &scene_text, &vesselsim_io::SceneDir::new(&dir))
        .err()
        .unwrap()
        .to_string();
    assert!(e.contains("could not be read"), "{e}");
    let v = arrays.cell_data.iter().find(|a| a.name == "v").unwrap();
    assert_eq!(v.components, 3);
    assert_eq!(v.values, [0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
}

/// A bar along x, half of modulus E1 and half of E2 (a cell array), held
/// at x = 0 and pulled by a traction p at x = L. With ν = 0 the field is
/// uniaxial stress in each half, piecewise linear in x, which linear and
/// quadratic tetrahedra represent exactly when the interface is a mesh
/// plane: the end moves p (L/2 / E1 + L/2 / E2).
#[test]
fn a_bar_of_two_moduli_in_series_stretches_as_its_springs_add() {
    let (l, w) = (0.02, 0.004);
    let (e1, e2, p) = (4.0e5, 1.2e6, 1000.0);
    let bar = common::box_tet([8, 2, 2], [l, w, w]);
    let centroid_x = |t: &[usize; 4]| t.iter().map(|&i| bar.nodes[i].x).sum::<Real>() / 4.0;
    // E in MPa in the file, so the scene's scale is exercised.
    let moduli: Vec<Real> = bar
        .tets
        .iter()
        .map(|t| if centroid_x(t) < l / 2.0 { e1 } else { e2 } * 1e-6)
        .collect();
    let mut p2_nodes = bar.nodes.clone();
    let mids = vesselsim::mesh::quadratic::elevate(&mut p2_nodes, &bar.tets, |a, b| {
        (bar.nodes[a] + bar.nodes[b]) * 0.5
    });
    let p2 = TetMesh::quadratic(
        p2_nodes.clone(),
        &vesselsim::mesh::quadratic::elements10(&bar.tets, &mids),
    );
    let dir = temp_dir("bar");
    for (stem, nodes, cell_type, cells) in [
        (
            "p1",
            &bar.nodes,
            "tetra",
            serde_json::to_value(&bar.tets).unwrap(),
        ),
        (
            "p2",
            &p2_nodes,
            "tetra10",
            serde_json::to_value(p2.elements10()).unwrap(),
        ),
    ] {
        let spec = serde_json::json!({
            "points": nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
            "cells": [[cell_type, cells]],
            "point_data": {},
            "cell_data": { "E_MPa": [moduli.clone()] },
        });
        let file = &meshio_write(&spec, &dir, stem)[0];
        let kinds: &[&str] = if stem == "p1" {
            &["fem-linear", "tensor-mass"]
        } else {
            &["fem-linear"]
        };
        for kind in kinds {
            let text = format!(
                r#"
[mesh]
file = "{file}"
[material]
young_modulus = {{ array = "E_MPa", scale = 1e6 }}
poisson_ratio = 0.0
density = 1000.0
[model]
kind = "{kind}"
[solver]
dt = 1e-3
[[fixed]]
select = {{ box = {{ min = [-1, -1, -1], max = [1e-9, 1, 1] }} }}
[[load]]
kind = "traction"
value = [{p}, 0, 0]
select = {{ box = {{ min = [{lo}, -1, -1], max = [1, 1, 1] }} }}
"#,
                file = file.display(),
                lo = l - 1e-9
            );
            let sim = scene::build("bar.toml", &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
            let mut x = sim.state.x.clone();
            let r = solve_static(&sim.system, &mut x, 1e-12, 4, CG);
            assert!(r.relative_residual < 1e-10, "{stem} {kind}: {r:?}");
            let want = p * (0.5 * l / e1 + 0.5 * l / e2);
            let rest = sim.mesh.nodes();
            let mut worst: Real = 0.0;
            for (i, q) in rest.iter().enumerate() {
                // The exact field: u_x = p x / E1 to L/2, then at 1/E2.
                let exact = if q.x <= l / 2.0 {
                    p * q.x / e1
                } else {
                    p * (0.5 * l / e1 + (q.x - 0.5 * l) / e2)
                };
                let u = x[i] - q;
                worst = worst.max((u.x - exact).abs()).max(u.y.abs()).max(u.z.abs());
            }
            // Exact up to the solve: CG to 1e-12 on a system of condition
            // ~1e4 leaves ~1e-8 of the answer; 1e-7 says "exact".
            assert!(
                worst < 1e-7 * want,
                "{stem} {kind}: worst node {worst:e} m off the series answer (end: {want:e} m)"
            );
        }
    }
}

/// A flat membrane strip along x, of thickness t1 then t2 (a cell
/// array), held at x = 0 and pulled by a total force F at x = L. With
/// ν = 0 each half is in uniaxial plane stress, piecewise linear in x and
/// exact on linear triangles: the end moves F / (E w) (L/2 / t1 + L/2 / t2),
/// and the strip's mass is ρ w L (t1 + t2) / 2.
#[test]
fn a_membrane_strip_of_two_thicknesses_stretches_as_its_springs_add() {
    let (l, w, n) = (0.02, 0.004, 10);
    let (t1, t2, e, f) = (2e-4, 6e-4, 1.0e6, 0.01);
    let mut nodes = Vec::new();
    for j in 0..=2 {
        for i in 0..=n {
            nodes.push(Vec3::new(
                l * i as Real / n as Real,
                w * j as Real / 2.0,
                0.0,
            ));
        }
    }
    let id = |i: usize, j: usize| j * (n + 1) + i;
    let mut tris = Vec::new();
    for j in 0..2 {
        for i in 0..n {
            tris.push([id(i, j), id(i + 1, j), id(i + 1, j + 1)]);
            tris.push([id(i, j), id(i + 1, j + 1), id(i, j + 1)]);
        }
    }
    let thickness: Vec<Real> = tris
        .iter()
        .map(|t| {
            let cx = t.iter().map(|&k| nodes[k].x).sum::<Real>() / 3.0;
            if cx < l / 2.0 {
                t1
            } else {
                t2
            }
        })
        .collect();
    let spec = serde_json::json!({
        "points": nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        "cells": [["triangle", tris]],
        "point_data": {},
        "cell_data": { "wall_thickness": [thickness] },
    });
    let dir = temp_dir("strip");
    let file = &meshio_write(&spec, &dir, "strip")[0];
    // Three nodes carry the end load: F/4, F/2, F/4 is the consistent
    // load of a uniform edge traction on two equal segments.
    let text = format!(
        r#"
[mesh]
file = "{file}"
[material]
young_modulus = {e}
poisson_ratio = 0.0
density = 1000.0
thickness = {{ array = "wall_thickness" }}
[model]
kind = "fem-linear"
[solver]
dt = 1e-3
[[fixed]]
select = {{ box = {{ min = [-1, -1, -1], max = [1e-9, 1, 1] }} }}
[[fixed]]
select = {{ all = true }}
axes = ["z"]
[[load]]
kind = "force"
value = [{q}, 0, 0]
select = {{ box = {{ min = [{lo}, -1, -1], max = [1, 1e-9, 1] }} }}
[[load]]
kind = "force"
value = [{half}, 0, 0]
select = {{ box = {{ min = [{lo}, {mid_lo}, -1], max = [1, {mid_hi}, 1] }} }}
[[load]]
kind = "force"
value = [{q}, 0, 0]
select = {{ box = {{ min = [{lo}, {top}, -1], max = [1, 1, 1] }} }}
"#,
        file = file.display(),
        q = f / 4.0,
        half = f / 2.0,
        lo = l - 1e-9,
        mid_lo = w / 2.0 - 1e-9,
        mid_hi = w / 2.0 + 1e-9,
        top = w - 1e-9,
    );
    let sim = scene::build("strip.toml", &text, &vesselsim_io::SceneDir::new(&dir)).unwrap();
    let mut x = sim.state.x.clone();
    let r = solve_static(&sim.system, &mut x, 1e-12, 4, CG);
    assert!(r.relative_residual < 1e-10, "{r:?}");
    let want = f / (e * w) * (0.5 * l / t1 + 0.5 * l / t2);
    let rest = sim.mesh.nodes();
    let mut worst: Real = 0.0;
    for (i, q) in rest.iter().enumerate() {
        let exact = if q.x <= l / 2.0 {
            f * q.x / (e * w * t1)
        } else {
            f / (e * w) * (0.5 * l / t1 + (q.x - 0.5 * l) / t2)
        };
        let u = x[i] - q;
        worst = worst.max((u.x - exact).abs()).max(u.y.abs());
    }
    assert!(
        worst < 1e-7 * want,
        "worst node {worst:e} m off the series answer (end: {want:e} m)"
    );
    // The masses follow the thickness: ρ w (t1 + t2) L / 2 in all.
    let mass: Real = sim.system.mass.iter().sum();
    let expected = 1000.0 * w * (t1 + t2) * l / 2.0;
    assert!(
        (mass - expected).abs() < 1e-12 * expected,
        "{mass} against {expected}"
    );
}

/// A point array gives each element the mean of its corners: a density
/// that is linear in x over a box has, element by element, the value at
/// its centroid, so the total mass is ρ at the box's centre times its
/// volume (the integral of a linear field); a point array of 0.5 with
/// scale 2e6 is E = 1e6 exactly, the same wall as the number.
#[test]
fn a_point_array_gives_each_element_its_corners_mean() {
    let (l, w) = (0.02, 0.004);
    let bar = common::box_tet([8, 2, 2], [l, w, w]);
    let rho = |p: &Vec3| 800.0 + 2.0e4 * p.x;
    let spec = serde_json::json!({
        "points": bar.nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        "cells": [["tetra", bar.tets]],
        "point_data": {
            "rho": bar.nodes.iter().map(rho).collect::<Vec<_>>(),
            "half": vec![0.5; bar.nodes.len()],
        },
        "cell_data": {},
    });
    let dir = temp_dir("point");
    let file = &meshio_write(&spec, &dir, "bar")[0];
    let scene_text = |young: &str| {
        format!(
            r#"
[mesh]
file = "{file}"
[material]
young_modulus = {young}
poisson_ratio = 0.3
density = {{ array = "rho" }}
[model]
kind = "fem-linear"
[solver]
dt = 1e-3
[[fixed]]
select = {{ box = {{ min = [-1, -1, -1], max = [1e-9, 1, 1] }} }}
[[load]]
kind = "gravity"
"#,
            file = file.display()
        )
    };
    let from_array = scene::build(
        "a.toml",
        &scene_text(r#"{ array = "half", scale = 2e6 }"#),
        &vesselsim_io::SceneDir::new(&dir),
    )
    .unwrap();
    let from_number = scene::build(
        "n.toml",
        &scene_text("1e6"),
        &vesselsim_io::SceneDir::new(&dir),
    )
    .unwrap();
    let mass: Real = from_array.system.mass.iter().sum();
    let expected = rho(&Vec3::new(l / 2.0, 0.0, 0.0)) * l * w * w;
    assert!(
        (mass - expected).abs() < 1e-12 * expected,
        "{mass} against {expected}"
    );
    // Same modulus, same forces at a displaced state, to rounding.
    let x: Vec<Vec3> = from_array
        .state
        .x
        .iter()
        .map(|p| p + Vec3::new(1e-4 * p.y, 2e-4 * p.x * p.x / l, 0.0))
        .collect();
    let mut fa = vec![Vec3::zeros(); x.len()];
    let mut fn_ = vec![Vec3::zeros(); x.len()];
    from_array.system.forces(&x, &mut fa);
    from_number.system.forces(&x, &mut fn_);
    let scale = common::norm(&fn_);
    let diff: Real = fa
        .iter()
        .zip(&fn_)
        .map(|(a, b)| (a - b).norm_squared())
        .sum::<Real>()
        .sqrt();
    assert!(diff < 1e-12 * scale, "{diff} of {scale}");
}

/// Every way an array can be wrong is refused before anything runs,
/// naming the scene, the field, the file and what was expected.
#[test]
fn bad_arrays_are_refused_by_name() {
    let block = common::box_tet([2, 1, 1], [2.0, 1.0, 1.0]);
    let n_tets = block.tets.len();
    let mut negative = vec![1.0; n_tets];
    negative[3] = -2.0;
    let spec = serde_json::json!({
        "points": block.nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        "cells": [["tetra", block.tets]],
        "point_data": {
            "vector": block.nodes.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
            "same": vec![1.0; block.nodes.len()],
        },
        "cell_data": { "negative": [negative], "same": [vec![1.0; n_tets]] },
    });
    let dir = temp_dir("bad");
    let file = meshio_write(&spec, &dir, "block")[0].clone();
    let scene_with = |young: &str, mesh: &str| {
        format!(
            "[mesh]\n{mesh}\n[material]\nyoung_modulus = {young}\npoisson_ratio = 0.3\ndensity = 1000.0\n[model]\nkind = \"fem-linear\"\n[solver]\ndt = 1e-3\n[[fixed]]\nselect = {{ box = {{ min = [-1, -1, -1], max = [1e-9, 9, 9] }} }}\n"
        )
    };
    let on_file = format!("file = \"{}\"", file.display());
    let refused = |young: &str, mesh: &str| match scene::build(
        "s.toml",
        &scene_with(young, mesh),
        &vesselsim_io::SceneDir::new(&dir),
    ) {
        Ok(_) => panic!("{young} was accepted"),
        Err(e) => e.to_string(),
    };
    let e = refused(r#"{ array = "missing" }"#, &on_file);
    assert!(
        e.contains("s.toml")
            && e.contains("material.young_modulus")
            && e.contains("'missing'")
            && e.contains("point 'vector'")
            && e.contains("cell 'negative'"),
        "{e}"
    );
    let e = refused(r#"{ array = "vector" }"#, &on_file);
    assert!(e.contains("3 components") && e.contains("block.vtu"), "{e}");
    let e = refused(r#"{ array = "negative", scale = 1e6 }"#, &on_file);
    assert!(
        e.contains("element 3") && e.contains("-2000000") && e.contains("'negative'"),
        "{e}"
    );
    let e = refused(r#"{ array = "same" }"#, &on_file);
    assert!(e.contains("2 arrays named 'same'"), "{e}");
    let e = refused(r#"{ array = "negative", scale = 0 }"#, &on_file);
    assert!(e.contains("material.young_modulus.scale"), "{e}");
    let e = refused(r#"{ array = "negative", scal = 2 }"#, &on_file);
    assert!(e.contains("young_modulus"), "{e}");
    let generated = r#"generate = { kind = "tube-tet", inner_radius = 0.003, wall = 0.0006, length = 0.02, around = 8, along = 2, through = 1 }"#;
    let e = refused(r#"{ array = "negative" }"#, generated);
    assert!(e.contains("generated mesh"), "{e}");
}
