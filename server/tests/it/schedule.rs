//! Moving clamps and load waveforms (`physics::schedule`), against analytic
//! answers: a block compressed between two frictionless plates is in
//! uniaxial stress (its shortening, its lateral bulge with ν, its
//! reaction E A ε), and a pulsed tube's radius follows the pressure as its
//! static compliance says. Bad motions and waveforms are refused by name.

use crate::common;

use std::path::{Path, PathBuf};
use vesselsim::scene;
use vesselsim::{Real, Vec3};
use vesselsim_io::mesh::{write_vtu, CellsRef};

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("vesselsim-schedule-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

const E: Real = 5.0e5;
const NU: Real = 0.45;

/// A 10 × 10 × 10 mm block of linear FEM between two plates (each holding
/// z only: frictionless), the top one pushed down 0.1 mm over 50 ms by a
/// motion file, then held. At rest the field is uniaxial stress, which
/// linear tetrahedra represent exactly: u_z = −ε z, the lateral strain
/// +ν ε, and the plate's force E A ε.
#[test]
fn a_block_between_moving_plates_is_in_uniaxial_stress() {
    let (h, delta) = (0.01, 1.0e-4);
    let block = common::box_tet([4, 4, 4], [h, h, h]);
    let dir = temp_dir("block");
    write_vtu(
        &dir.join("block.vtu"),
        &block.nodes,
        CellsRef::Tets(&block.tets),
        &[],
    )
    .unwrap();
    std::fs::write(
        dir.join("press.csv"),
        format!("# the top plate: down {delta} m in 50 ms, then held\nt,x,y,z\n0,0,0,0\n0.05,0,0,{}\n10,0,0,{}\n", -delta, -delta),
    )
    .unwrap();
    let text = format!(
        r#"
[mesh]
file = "block.vtu"
[material]
young_modulus = {E}
poisson_ratio = {NU}
density = 1060.0
[model]
kind = "fem-linear"
[solver]
dt = 1e-3
rayleigh_mass = 200.0
[[fixed]]
select = {{ box = {{ min = [-1, -1, -1e-9], max = [1, 1, 1e-9] }} }}
axes = ["z"]
[[fixed]]
select = {{ box = {{ min = [-1, -1, {top_lo}], max = [1, 1, {top_hi}] }} }}
axes = ["z"]
motion = {{ file = "press.csv" }}
"#,
        top_lo = h - 1e-9,
        top_hi = h + 1e-9
    );
    std::fs::write(dir.join("scene.toml"), text).unwrap();
    let mut sim = vesselsim_io::load_scene(&dir.join("scene.toml")).unwrap();
    for _ in 0..1500 {
        sim.step().unwrap();
    }
    let rest = sim.mesh.nodes().to_vec();
    let x = &sim.state.x;
    let eps = delta / h;
    // At rest after 1.45 s of hold (α = 200/s damps the block's slowest
    // mode, ~kHz, many times over): residual motion is far below 1e-6 of δ.
    let tol = 1e-6 * delta;
    let (mut worst_z, mut worst_lateral): (Real, Real) = (0.0, 0.0);
    let c = rest.len() / 2;
    for i in 0..rest.len() {
        let u = x[i] - rest[i];
        worst_z = worst_z.max((u.z + eps * rest[i].z).abs());
        // Relative to node c: the plates leave x and y rigid motions free.
        let du = u - (x[c] - rest[c]);
        let dx = rest[i] - rest[c];
        worst_lateral = worst_lateral
            .max((du.x - NU * eps * dx.x).abs())
            .max((du.y - NU * eps * dx.y).abs());
    }
    assert!(worst_z < tol, "u_z off uniaxial by {worst_z} m");
    assert!(
        worst_lateral < tol,
        "lateral bulge off ν ε by {worst_lateral} m"
    );
    // The top plate's force: the internal forces on its nodes, E A ε.
    let mut f = vec![Vec3::zeros(); rest.len()];
    sim.system.forces(x, &mut f);
    let top: Real = (0..rest.len())
        .filter(|&i| (rest[i].z - h).abs() < 1e-9)
        .map(|i| f[i].z)
        .sum();
    let expected = E * h * h * eps;
    assert!(
        (top - expected).abs() < 1e-5 * expected,
        "plate force {top} N against E A ε = {expected} N"
    );
}

const TUBE: &str = r#"
[mesh]
generate = { kind = "tube-tet", inner_radius = 0.003, wall = 0.0006, length = 0.02, around = 16, along = 6, through = 2 }
[material]
young_modulus = 5.0e5
poisson_ratio = 0.45
density = 1060.0
[model]
kind = "fem-linear"
[solver]
dt = 1e-3
rayleigh_mass = 100.0
[[fixed]]
select = { open_ends = true }
[[probe]]
name = "mid"
select = { box = { min = [0.0029, -0.0001, 0.0099], max = [0.0031, 0.0001, 0.0101] } }
"#;

/// The pulse at 60 beats/min is slow next to the wall's dynamics, so the
/// wall's radius follows the pressure through its static compliance,
/// measured here with the systolic pressure held.
#[test]
fn a_pulsed_tube_follows_the_pressure() {
    let (dia, sys) = (10.7e3, 16.0e3);
    let held = format!(
        "{TUBE}\n[[load]]\nkind = \"pressure\"\nvalue = {sys}\nselect = {{ cylinder = {{ point = [0, 0, 0], axis = [0, 0, 1], r_min = 0.0, r_max = 0.00301 }} }}\n"
    );
    let mut s = scene::build(
        "held.toml",
        &held,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    for _ in 0..600 {
        s.step().unwrap();
    }
    let node = s.probes[0].nodes[0];
    let rest = s.mesh.nodes()[node];
    let radial =
        |x: &Vec3| (x.x * x.x + x.y * x.y).sqrt() - (rest.x * rest.x + rest.y * rest.y).sqrt();
    let compliance = radial(&s.state.x[node]) / sys;
    assert!(compliance > 0.0);
    let pulsed = format!(
        "{TUBE}\n[[load]]\nkind = \"pressure\"\nselect = {{ cylinder = {{ point = [0, 0, 0], axis = [0, 0, 1], r_min = 0.0, r_max = 0.00301 }} }}\nwaveform = {{ pulse = {{ diastolic = {dia}, systolic = {sys}, heart_rate = 60 }} }}\n"
    );
    let mut p = scene::build(
        "pulsed.toml",
        &pulsed,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    )
    .unwrap();
    let pulse = vesselsim::physics::schedule::Pulse {
        diastolic: dia,
        systolic: sys,
        heart_rate: 60.0,
    };
    let mut worst: Real = 0.0;
    let mut peak: Real = 0.0;
    for step in 1..=2000 {
        p.step().unwrap();
        let t = step as Real * 1e-3;
        // After the first beat's start-up (the diastolic pressure arrives at once).
        if t > 1.0 {
            let dr = radial(&p.state.x[node]);
            peak = peak.max(dr);
            worst = worst.max((dr - compliance * pulse.pressure(t)).abs());
        }
    }
    // Quasi-static lag and the implicit step's damping: within 3 % of the
    // systolic displacement.
    let systolic = compliance * sys;
    assert!(
        worst < 0.03 * systolic,
        "radius off its static value by {worst} m (systolic {systolic} m)"
    );
    assert!(
        (peak - systolic).abs() < 0.03 * systolic,
        "peak {peak} m against {systolic} m"
    );
}

fn err(text: &str) -> String {
    match scene::build(
        "scene.toml",
        text,
        &vesselsim_io::SceneDir::new(Path::new(".")),
    ) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_motions_and_waveforms_are_refused_by_name() {
    let sel = "select = { cylinder = { point = [0, 0, 0], axis = [0, 0, 1], r_min = 0.0, r_max = 0.00301 } }";
    let cases = [
        (
            format!("{TUBE}[[load]]\nkind = \"pressure\"\nvalue = 1e3\n{sel}\nwaveform = {{ pulse = {{ diastolic = 1e3, systolic = 2e3, heart_rate = 60 }} }}\n"),
            "load[0].value",
        ),
        (
            format!("{TUBE}[[load]]\nkind = \"pressure\"\n{sel}\n"),
            "load[0].value",
        ),
        (
            format!("{TUBE}[[load]]\nkind = \"force\"\nvalue = [0, 0, 1e-3]\nwaveform = {{ pulse = {{ diastolic = 1e3, systolic = 2e3, heart_rate = 60 }} }}\n"),
            "load[0].waveform.pulse",
        ),
        (
            format!("{TUBE}[[load]]\nkind = \"pressure\"\n{sel}\nwaveform = {{ pulse = {{ diastolic = 1e3, systolic = 2e3, heart_rate = 0 }} }}\n"),
            "load[0].waveform.pulse.heart_rate",
        ),
        (
            format!("{TUBE}[[load]]\nkind = \"force\"\nvalue = [0, 0, 1e-3]\nwaveform = {{ file = \"no-such-file.csv\" }}\n"),
            "load[0].waveform.file",
        ),
        (
            format!("{TUBE}[[fixed]]\nselect = {{ all = true }}\nmotion = {{ velocity = [0, 0, 1], file = \"m.csv\" }}\n"),
            "fixed[1].motion",
        ),
        (
            format!("{TUBE}[[fixed]]\nselect = {{ all = true }}\nmotion = {{ velocity = [0, 0, 1e6] }}\n"),
            "fixed[1].motion.velocity",
        ),
        (
            format!("{TUBE}[[fixed]]\nselect = {{ all = true }}\nmotion = {{ file = \"no-such-trace.csv\" }}\n"),
            "fixed[1].motion.file",
        ),
    ];
    for (text, field) in cases {
        let e = err(&text);
        assert!(e.contains(field), "expected '{field}' in: {e}");
    }
}
