//! Pressure means the lumen, whatever the winding (issue 14): a real
//! vessel surface shipped with the project (the BeamAdapter carotid, an
//! STL in millimetres), the same surface with every triangle reversed, and
//! one with every third triangle reversed (an inconsistent file), each a
//! bending membrane under 1 kPa in its lumen with its rims clamped.
//!
//! All three must inflate the vessel, by the same motion to round-off;
//! the inconsistent one is reported. Before, the reversed (outward-wound)
//! surface collapsed under the same pressure.

use std::io::Write;
use std::path::{Path, PathBuf};
use vesselsim::mesh::orient::{capped_volume, lumen_winding};
use vesselsim::mesh::Mesh;
use vesselsim::scene;
use vesselsim::Vec3;
use vesselsim_io::mesh::read_mesh;

fn carotid() -> (Vec<Vec3>, Vec<[usize; 3]>) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config/meshes/beamadapter_vessels/carotids.stl");
    match read_mesh(&path).unwrap() {
        Mesh::Tri(t) => (t.nodes, t.tris),
        Mesh::Tet(_) => panic!("a surface"),
    }
}

/// Writes the surface as OBJ (same coordinates, millimetres).
fn write_obj(name: &str, nodes: &[Vec3], tris: &[[usize; 3]]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("vesselsim-lumen-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&path).unwrap());
    for p in nodes {
        writeln!(f, "v {:.17e} {:.17e} {:.17e}", p.x, p.y, p.z).unwrap();
    }
    for t in tris {
        writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1).unwrap();
    }
    path
}

fn write_count(path: &Path) -> usize {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .filter(|l| l.starts_with("v "))
        .count()
}

/// 100 steps of 1 ms under 1 kPa (strong damping: near static), the
/// displacements and the build's warnings.
fn inflate(path: &Path, side: &str) -> (Vec<Vec3>, Vec<String>) {
    let text = format!(
        "[mesh]\nfile = \"{}\"\nunit = \"mm\"\n[material]\nyoung_modulus = 5.0e5\npoisson_ratio = 0.45\ndensity = 1060.0\nthickness = 0.0005\n[model]\nkind = \"tensor-mass\"\nbending = true\n[solver]\ndt = 1e-3\nrayleigh_mass = 200.0\n[[fixed]]\nselect = {{ open_ends = true }}\n[[load]]\nkind = \"pressure\"\nvalue = 1.0e3\n{side}",
        path.file_name().unwrap().to_str().unwrap()
    );
    let mut sim = scene::build(
        "carotid.toml",
        &text,
        &vesselsim_io::SceneDir::new(path.parent().unwrap()),
    )
    .unwrap();
    for _ in 0..100 {
        sim.step().expect("step refused");
    }
    // Node for node as written (nothing welded or dropped).
    assert_eq!(sim.mesh.nodes().len(), write_count(path));
    (sim.displacements(), sim.info.warnings.clone())
}

#[test]
fn a_lumen_pressure_inflates_a_real_surface_whatever_its_winding() {
    let (nodes, tris) = carotid();
    let reversed: Vec<[usize; 3]> = tris.iter().map(|t| [t[0], t[2], t[1]]).collect();
    let mixed: Vec<[usize; 3]> = tris
        .iter()
        .enumerate()
        .map(|(k, t)| if k % 3 == 0 { [t[0], t[2], t[1]] } else { *t })
        .collect();
    let (u, w) = inflate(&write_obj("as_shipped.obj", &nodes, &tris), "");
    let (u_rev, _) = inflate(&write_obj("reversed.obj", &nodes, &reversed), "");
    let (u_mixed, w_mixed) = inflate(&write_obj("mixed.obj", &nodes, &mixed), "");
    assert!(!w.iter().any(|w| w.contains("wound against")), "{w:?}");
    let reported = w_mixed
        .iter()
        .find(|w| w.contains("wound against"))
        .unwrap_or_else(|| panic!("{w_mixed:?}"));
    assert!(
        reported.contains(&format!("{} of {}", tris.len().div_ceil(3), tris.len())),
        "{reported}"
    );
    // The same motion to round-off: the elements are the same up to the
    // order of their corners.
    let scale = u.iter().map(|v| v.norm()).fold(0.0, f64::max);
    for other in [&u_rev, &u_mixed] {
        let diff = u
            .iter()
            .zip(other.iter())
            .map(|(a, b)| (a - b).norm())
            .fold(0.0, f64::max);
        assert!(diff <= 1e-9 * scale, "{diff:e} m against {scale:e} m");
    }
    // Inflated: the volume the capped surface encloses grew (its normals
    // turned towards the lumen, so the signed volume is negative).
    let winding = lumen_winding(&nodes, &tris);
    let inward: Vec<[usize; 3]> = tris
        .iter()
        .zip(&winding.flip)
        .map(|(t, &f)| if f { [t[0], t[2], t[1]] } else { *t })
        .collect();
    let rest: Vec<Vec3> = nodes.iter().map(|p| p * 1e-3).collect();
    let moved: Vec<Vec3> = rest.iter().zip(&u).map(|(p, d)| p + d).collect();
    let (v0, _) = capped_volume(&rest, &inward);
    let (v1, _) = capped_volume(&moved, &inward);
    assert!(v0 < 0.0, "lumen winding: {v0:e}");
    assert!(
        -v1 > -v0 * 1.001,
        "the lumen did not grow: {:e} → {:e} m³",
        -v0,
        -v1
    );
    // And from outside, the same pressure squeezes it.
    let (u_out, _) = inflate(&write_obj("outer.obj", &nodes, &tris), "side = \"outer\"\n");
    let squeezed: Vec<Vec3> = rest.iter().zip(&u_out).map(|(p, d)| p + d).collect();
    let (v2, _) = capped_volume(&squeezed, &inward);
    assert!(
        -v2 < -v0,
        "side = outer did not squeeze: {:e} → {:e} m³",
        -v0,
        -v2
    );
}
