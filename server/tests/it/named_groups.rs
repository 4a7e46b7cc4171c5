//! Selections by name in scenes: `{ group = "rim_1" }` and
//! `{ surface = "inner" }` on a generated tube (names found from its
//! geometry) and on a wall written by `mesh::wall` (names from its Gmsh
//! physical groups), used by `[[fixed]]`, `[[load]]` and `[[probe]]`.

use std::path::{Path, PathBuf};
use vesselsim::mesh::generate::{tube_tri, TubeSpec};
use vesselsim::mesh::wall::{self, Thickness, WallSpec};
use vesselsim::scene;
use vesselsim::{Real, Vec3};

const TUBE: &str = r#"
[mesh]
generate = { kind = "tube-tet", inner_radius = 0.003, wall = 0.0006, length = 0.01, around = 12, along = 4, through = 2 }
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "fem-corotational"
"#;

fn radius(p: &Vec3) -> Real {
    (p.x * p.x + p.y * p.y).sqrt()
}

fn probe<'a>(sim: &'a vesselsim::sim::Simulation, name: &str) -> &'a [usize] {
    &sim.probes.iter().find(|p| p.name == name).unwrap().nodes
}

/// On a generated tube the rims are its end annuli and inner/outer its
/// cylinders, by geometry.
#[test]
fn a_generated_tube_has_rims_inner_and_outer() {
    let text = format!(
        "{TUBE}
[[fixed]]
select = {{ group = \"rim_0\" }}
[[probe]]
name = \"in\"
select = {{ surface = \"inner\" }}
[[probe]]
name = \"out\"
select = {{ surface = \"outer\" }}
[[probe]]
name = \"r0\"
select = {{ group = \"rim_0\" }}
[[probe]]
name = \"r1\"
select = {{ group = \"rim_1\" }}
"
    );
    let sim = scene::build(
        "tube.toml",
        &text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    let x = sim.mesh.nodes();
    // 12 around × 5 along on each cylinder; 12 around × 3 through on each end.
    assert_eq!(probe(&sim, "in").len(), 60);
    assert!(probe(&sim, "in")
        .iter()
        .all(|&i| (radius(&x[i]) - 0.003).abs() < 1e-12));
    assert!(probe(&sim, "out")
        .iter()
        .all(|&i| (radius(&x[i]) - 0.0036).abs() < 1e-12));
    let (r0, r1) = (probe(&sim, "r0"), probe(&sim, "r1"));
    assert_eq!((r0.len(), r1.len()), (36, 36));
    let z0 = x[r0[0]].z;
    assert!(r0.iter().all(|&i| (x[i].z - z0).abs() < 1e-12));
    assert!(r1.iter().all(|&i| (x[i].z - z0).abs() > 0.009));
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vesselsim-groups-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A wall made by `mesh::wall` from a lumen surface in mm, written as
/// Gmsh, clamped at its rims and pressurised on its inner surface by name:
/// the pressure pushes the inner surface outward.
#[test]
fn a_made_wall_is_clamped_and_loaded_by_name() {
    let lumen = tube_tri(&TubeSpec {
        inner_radius: 3.0,
        wall: 0.0,
        length: 12.0,
        around: 16,
        along: 8,
        through: 1,
        bend_radius: None,
        order: 1,
    });
    let w = wall::build(
        &lumen,
        &WallSpec {
            thickness: Thickness::Uniform(0.6),
            layers: 2,
            order: 1,
            target_edge: None,
            point_arrays: Vec::new(),
        },
    )
    .unwrap();
    let dir = temp_dir("made");
    std::fs::write(
        dir.join("wall.msh"),
        vesselsim_io::mesh::gmsh_writer::wall_text(&w),
    )
    .unwrap();
    let text = r#"
[mesh]
file = "wall.msh"
unit = "mm"
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "fem-corotational"
[solver]
dt = 1e-3
[[fixed]]
select = { group = "rim_0" }
[[fixed]]
select = { group = "rim_1" }
[[load]]
kind = "pressure"
value = 2.0e3
select = { surface = "inner" }
[[probe]]
name = "inner"
select = { surface = "inner" }
"#;
    std::fs::write(dir.join("scene.toml"), text).unwrap();
    let mut sim = vesselsim_io::load_scene(&dir.join("scene.toml")).unwrap();
    let inner = probe(&sim, "inner").to_vec();
    assert_eq!(inner.len(), lumen.nodes.len());
    let rest = sim.mesh.nodes().to_vec();
    assert!(inner
        .iter()
        .all(|&i| (radius(&rest[i]) - 0.003).abs() < 1e-12));
    for _ in 0..50 {
        sim.step().unwrap();
    }
    // Mid-length inner nodes move outward; clamped rim nodes do not move.
    let mid: Vec<usize> = inner
        .iter()
        .copied()
        .filter(|&i| (rest[i].z - 0.006).abs() < 1e-9)
        .collect();
    assert!(!mid.is_empty());
    for &i in &mid {
        let dr = radius(&sim.state.x[i]) - radius(&rest[i]);
        assert!(dr > 0.0, "inner node {i} moved by {dr} m radially");
    }
    let rim: Vec<usize> = (0..rest.len())
        .filter(|&i| rest[i].z.abs() < 1e-12)
        .collect();
    assert!(rim.iter().all(|&i| sim.state.x[i] == rest[i]));
}

/// A name that is not there is an error naming the field and listing the
/// names there are.
#[test]
fn an_unknown_name_lists_the_known_ones() {
    let text = format!("{TUBE}\n[[fixed]]\nselect = {{ group = \"rim_7\" }}\n");
    let e = match scene::build(
        "tube.toml",
        &text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    ) {
        Ok(_) => panic!("rim_7 accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("fixed[0].select")
            && e.contains("rim_7")
            && e.contains("rim_0, rim_1, inner, outer"),
        "{e}"
    );
}
