//! The quadratic tetrahedra we write (`.vtu`, VTK cell type 24) are read
//! by VTK itself — the library ParaView is built on, from PyPI, not our
//! code (`tests/python/read_vtu.py`, VTK pinned in `tests/requirements.txt`):
//! every cell a quadratic tetra, the nodes and the displacement as we
//! wrote them, and the volume VTK integrates over them.
//!
//! VTK 9.7's `vtkIntegrateAttributes` splits each quadratic tetra into
//! eight linear ones through its mid-edge nodes, in VTK's own node order.
//! With our mid-edge nodes on the true circles of the wall, those pieces
//! fill exactly the ring between two 36-gons (18 cells around, a node at
//! every half cell): `(N/2) sin(2π/N) (b² − a²) L`, N = 36, to round-off.
//! A mid-edge node on the chord instead (the 18-gon) is 1.5 % off, and one
//! in the wrong slot of VTK's order overlaps or inverts pieces.
use serde_json::Value;
use std::process::Command;

#[test]
fn vtk_reads_our_quadratic_tetrahedra_with_their_volume_and_displacement() {
    let root = vesselsim_tests::workspace_root();
    let mut sim =
        vesselsim_io::load_scene(&root.join("config/scenes/tet_fem_linear_p2_468.toml")).unwrap();
    for _ in 0..20 {
        sim.step().unwrap();
    }
    let path = std::env::temp_dir().join(format!("vesselsim-p2-{}.vtu", std::process::id()));
    let disp = sim.displacements();
    vesselsim_io::mesh::write_vtu(
        &path,
        sim.mesh.nodes(),
        vesselsim_io::mesh::CellsRef::of(&sim.mesh),
        &[("displacement", &disp)],
    )
    .unwrap();
    let out = Command::new("python3")
        .arg(root.join("tests/python/read_vtu.py"))
        .arg(&path)
        .output()
        .expect("python3 runs");
    std::fs::remove_file(&path).ok();
    assert!(
        out.status.success(),
        "VTK could not read the file (install it: pip install -r tests/requirements.txt): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        r["points"].as_u64().unwrap() as usize,
        sim.mesh.nodes().len()
    );
    assert_eq!(
        r["cells"].as_u64().unwrap() as usize,
        sim.mesh.num_elements()
    );
    assert_eq!(r["types"], serde_json::json!([24]), "{r}");
    let (a, b, l, n) = (0.003_f64, 0.0036_f64, 0.03, 36.0);
    let ring = 0.5 * n * (2.0 * std::f64::consts::PI / n).sin() * (b * b - a * a) * l;
    let volume = r["volume"].as_f64().unwrap();
    assert!(
        (volume - ring).abs() < 1e-9 * ring,
        "VTK's volume {volume:e} m³ against the 36-gon ring's {ring:e} m³"
    );
    let ours = sim.max_displacement();
    let theirs = r["max_displacement"].as_f64().unwrap();
    assert!(
        ours > 0.0 && (theirs - ours).abs() <= 1e-6 * ours,
        "{theirs} vs {ours}"
    );
}
