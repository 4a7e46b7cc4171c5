//! `vesseld mesh wall` as a user runs it: a real segmented carotid surface
//! (mm) becomes a wall whose Gmsh file meshio (an independent reader, from
//! PyPI) reads with every physical group and the volume we reported; a
//! scene clamps it by rim name; a surface that cannot be given a wall
//! exits non-zero with the reason.

use std::path::{Path, PathBuf};
use std::process::Command;

fn vesseld() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vesseld"))
}

fn config(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../config")
        .join(path)
}

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vesselsim-meshwall-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

/// The number after `key` in `text` (e.g. "wall: 123 nodes" → 123 for "wall:").
fn number_after(text: &str, key: &str) -> f64 {
    let at = text
        .find(key)
        .unwrap_or_else(|| panic!("no '{key}' in:\n{text}"))
        + key.len();
    text[at..]
        .split_whitespace()
        .next()
        .and_then(|t| t.trim_end_matches([',', '°']).parse().ok())
        .unwrap_or_else(|| panic!("no number after '{key}' in:\n{text}"))
}

#[test]
fn a_carotid_surface_becomes_a_wall_meshio_reads() {
    let out = temp("carotid.msh");
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(config("meshes/beamadapter_vessels/carotids.stl"))
        .args([
            "--unit",
            "mm",
            "--thickness",
            "0.0005",
            "--target-edge",
            "0.0015",
        ])
        .args(["--layers", "2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout).to_string();
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    // Three open rims (SOURCE.txt: common carotid in, internal and external out).
    assert!(
        stdout.contains("rim_2:") && !stdout.contains("rim_3:"),
        "{stdout}"
    );
    let nodes = number_after(&stdout, "wall:") as u64;
    let tets = number_after(&stdout, "nodes,") as u64;
    let vertices = number_after(&stdout, "triangles,") as u64;
    let volume = number_after(&stdout, "volume");
    let read = Command::new("python3")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/python/read_msh.py"))
        .arg(&out)
        .output()
        .expect("python3 runs");
    assert!(
        read.status.success(),
        "meshio could not read the file (pip install -r tests/requirements.txt): {}",
        String::from_utf8_lossy(&read.stderr)
    );
    let r: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    assert_eq!(r["points"].as_u64().unwrap(), nodes, "{r}");
    let tetra: u64 = r["blocks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|b| b[0] == "tetra")
        .map(|b| b[1].as_u64().unwrap())
        .sum();
    assert_eq!(tetra, tets, "{r}");
    let g = &r["groups"];
    for name in ["rim_0", "rim_1", "rim_2", "inner", "outer", "wall"] {
        assert!(
            g[name].as_u64().unwrap_or(0) > 0,
            "group {name} missing: {r}"
        );
    }
    // Each surface vertex has one node on each side and three across (2 layers).
    assert_eq!(g["inner"].as_u64().unwrap(), vertices, "{r}");
    assert_eq!(g["outer"].as_u64().unwrap(), vertices, "{r}");
    assert_eq!(g["wall"].as_u64().unwrap(), nodes, "{r}");
    // meshio's volume from the coordinates: what we printed, to its 4
    // decimals (mm³) and the text round trip.
    let theirs = r["volume"].as_f64().unwrap();
    assert!(
        (theirs - volume).abs() < 1e-3 * volume,
        "{theirs} vs {volume}"
    );

    // A scene clamps the wall by its rims' names and checks.
    let scene = temp("carotid.toml");
    std::fs::write(
        &scene,
        r#"[mesh]
file = "carotid.msh"
unit = "mm"
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "fem-corotational"
[[fixed]]
select = { group = "rim_0" }
[[fixed]]
select = { group = "rim_1" }
[[fixed]]
select = { group = "rim_2" }
[[load]]
kind = "pressure"
value = 1.0e3
select = { surface = "inner" }
"#,
    )
    .unwrap();
    let check = vesseld()
        .args(["check", "--scene"])
        .arg(&scene)
        .output()
        .unwrap();
    assert!(
        check.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&check.stdout),
        String::from_utf8_lossy(&check.stderr)
    );
}

#[test]
fn surfaces_that_cannot_have_a_wall_exit_non_zero_with_why() {
    // A volume mesh already has its wall.
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(config("meshes/svfsi_pipe_wall_tet/mesh-complete.mesh.vtu"))
        .args(["--unit", "cm", "--thickness", "0.001", "--out"])
        .arg(temp("never.msh"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("mesh-complete.mesh.vtu") && err.contains("volume mesh"),
        "{err}"
    );

    // A bad target edge is refused for a membrane as for a wall.
    let run = vesseld()
        .args([
            "mesh",
            "wall",
            "--membrane",
            "--target-edge=-0.001",
            "--surface",
        ])
        .arg(config("meshes/beamadapter_vessels/carotids.stl"))
        .args(["--unit", "mm", "--out"])
        .arg(temp("never3.msh"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("target edge") && err.contains("positive"),
        "{err}"
    );

    // Three triangles on one edge.
    let stl = temp("fin.stl");
    std::fs::write(
        &stl,
        "solid fin
facet normal 0 0 1
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0.5 1 0
endloop
endfacet
facet normal 0 0 -1
outer loop
vertex 1 0 0
vertex 0 0 0
vertex 0.5 -1 0
endloop
endfacet
facet normal 0 1 0
outer loop
vertex 0 0 0
vertex 1 0 0
vertex 0.5 0 1
endloop
endfacet
endsolid fin
",
    )
    .unwrap();
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(&stl)
        .args(["--thickness", "0.1", "--out"])
        .arg(temp("fin.msh"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("fin.stl") && err.contains("three or more triangles"),
        "{err}"
    );
    assert!(!temp("fin.msh").exists(), "a refused wall wrote a file");
}

/// A VTK PolyData lumen in mm with a `Thickness` point array in mm: the
/// wall takes its thickness from the array (`--thickness-array`, scaled
/// by `--thickness-scale` to metres), vertex by vertex.
#[test]
fn the_thickness_can_come_from_a_point_array() {
    let (around, along, r, len) = (24usize, 12usize, 3.0f64, 12.0f64);
    let law = |z: f64| 0.3 + 0.05 * z;
    let mut points = String::new();
    let mut thickness = String::new();
    for j in 0..=along {
        for i in 0..around {
            let a = 2.0 * std::f64::consts::PI * i as f64 / around as f64;
            let z = len * j as f64 / along as f64;
            points.push_str(&format!("{} {} {} ", r * a.cos(), r * a.sin(), z));
            thickness.push_str(&format!("{} ", law(z)));
        }
    }
    let mut conn = String::new();
    let mut offsets = String::new();
    let mut k = 0;
    for j in 0..along {
        for i in 0..around {
            let at = |i: usize, j: usize| j * around + i % around;
            for t in [
                [at(i, j), at(i + 1, j), at(i + 1, j + 1)],
                [at(i, j), at(i + 1, j + 1), at(i, j + 1)],
            ] {
                conn.push_str(&format!("{} {} {} ", t[0], t[1], t[2]));
                k += 3;
                offsets.push_str(&format!("{k} "));
            }
        }
    }
    let n_points = around * (along + 1);
    let n_polys = 2 * around * along;
    let vtp = format!(
        r#"<?xml version="1.0"?>
<VTKFile type="PolyData" version="0.1" byte_order="LittleEndian">
  <PolyData>
    <Piece NumberOfPoints="{n_points}" NumberOfPolys="{n_polys}">
      <PointData Scalars="Thickness">
        <DataArray type="Float64" Name="Thickness" format="ascii">{thickness}</DataArray>
      </PointData>
      <Points>
        <DataArray type="Float64" NumberOfComponents="3" format="ascii">{points}</DataArray>
      </Points>
      <Polys>
        <DataArray type="Int64" Name="connectivity" format="ascii">{conn}</DataArray>
        <DataArray type="Int64" Name="offsets" format="ascii">{offsets}</DataArray>
      </Polys>
    </Piece>
  </PolyData>
</VTKFile>
"#
    );
    let surface = temp("lumen.vtp");
    std::fs::write(&surface, vtp).unwrap();
    let out = temp("graded.msh");
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(&surface)
        .args([
            "--unit",
            "mm",
            "--thickness-array",
            "Thickness",
            "--thickness-scale",
            "1e-3",
        ])
        .args(["--layers", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let (mesh, groups) = vesselsim_io::mesh::read_mesh_groups(&out).unwrap();
    let nodes = mesh.nodes();
    let inner = &groups.iter().find(|g| g.name == "inner").unwrap().nodes;
    assert_eq!(inner.len(), n_points);
    // One layer: node v + n is vertex v's outer copy; the tube is straight,
    // so it sits the local thickness out radially (file precision: 1e-9 mm).
    for &v in inner {
        let (p, q) = (nodes[v], nodes[v + n_points]);
        assert!(
            ((q - p).norm() - law(p.z)).abs() < 1e-9,
            "vertex {v}: {p:?} → {q:?}"
        );
    }
    // A name the file lacks is an error naming what it has.
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(&surface)
        .args(["--thickness-array", "WallThickness", "--out"])
        .arg(temp("never2.msh"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(
        err.contains("WallThickness") && err.contains("Thickness"),
        "{err}"
    );
}

/// Issue 36: the shipped carotid without `--target-edge` was refused with
/// "intersects itself near (0.8378980755805969, -45.88941192626953, …);
/// repair the segmentation first", while the command's own remesh makes
/// a valid wall of it. The refusal now names the option that mends it and
/// gives the point in the surface's unit with a person's precision; the
/// suggested option is then checked to work.
#[test]
fn a_self_intersecting_lumen_is_told_which_remesh_mends_it() {
    let out = temp("carotid-no-remesh.msh");
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(config("meshes/beamadapter_vessels/carotids.stl"))
        .args(["--unit", "mm", "--thickness", "0.0006", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&run.stderr).to_string();
    assert_eq!(run.status.code(), Some(2), "{err}");
    assert!(!out.exists(), "a refused wall wrote a file");
    assert!(
        err.contains("carotids.stl") && err.contains("intersects itself near ("),
        "{err}"
    );
    // The point: three coordinates, each at most six significant digits
    // (four of the largest, in mm), and the unit named.
    let point = err
        .split("near (")
        .nth(1)
        .unwrap()
        .split(')')
        .next()
        .unwrap();
    let coordinates: Vec<&str> = point.split(", ").collect();
    assert_eq!(coordinates.len(), 3, "{err}");
    for c in &coordinates {
        let digits = c.chars().filter(char::is_ascii_digit).count();
        assert!(digits <= 6 && c.parse::<f64>().is_ok(), "{c} in {err}");
    }
    assert!(err.contains(&format!("{point}) mm")), "{err}");
    // The remedy, and that it mends: the suggested value makes the wall.
    let suggested = err
        .split("--target-edge ")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no --target-edge suggested: {err}"));
    assert!(
        suggested.parse::<f64>().is_ok_and(|v| v > 0.0 && v < 0.01),
        "{err}"
    );
    let run = vesseld()
        .args(["mesh", "wall", "--surface"])
        .arg(config("meshes/beamadapter_vessels/carotids.stl"))
        .args([
            "--unit",
            "mm",
            "--thickness",
            "0.0006",
            "--target-edge",
            suggested,
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        run.status.success() && out.exists(),
        "--target-edge {suggested}, as suggested, failed: {}",
        String::from_utf8_lossy(&run.stderr)
    );
    let _ = std::fs::remove_file(&out);
}
