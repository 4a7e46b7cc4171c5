//! The `vesseld` binary as a user runs it: `run --json` reports what the
//! engine-core issue names, `--output` writes a readable .vtu, `check`
//! validates, bad input exits non-zero with a message, and a run that goes
//! non-finite stops, says at which step, and exits 1.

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
    std::env::temp_dir().join(format!("vesselsim-cli-{}-{name}", std::process::id()))
}

#[test]
fn run_json_reports_the_named_fields() {
    let out_vtu = temp("out.vtu");
    let out = vesseld()
        .args(["run", "--scene"])
        .arg(config("scenes/tet_tensor_mass_468.toml"))
        .args(["--steps", "40", "--json", "--output"])
        .arg(&out_vtu)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    for key in [
        "scene",
        "model",
        "element_kind",
        "nodes",
        "elements",
        "dofs",
        "steps",
        "dt",
        "wall_s",
        "steps_per_s",
        "step_us",
        "cg_iterations",
        "max_displacement_m",
        "probes",
        "kinetic_energy",
        "elastic_energy",
        "finite",
        "linear_solver",
    ] {
        assert!(j.get(key).is_some(), "missing {key} in {j}");
    }
    assert_eq!(j["model"], "tensor-mass");
    assert_eq!(j["element_kind"], "tetrahedron");
    assert_eq!(j["nodes"], 468);
    assert_eq!(j["elements"], 1296);
    assert_eq!(j["steps"], 40);
    assert_eq!(j["finite"], true);
    assert!(j["step_us"]["p50"].as_f64().unwrap() > 0.0);
    assert!(j["step_us"]["p99"].as_f64().unwrap() >= j["step_us"]["p50"].as_f64().unwrap());
    // 2 kPa pushes the inner wall outward: the probe at (+r, 0, L/2) moves +x.
    let dx = j["probes"]["mid_inner"][0].as_f64().unwrap();
    assert!(dx > 1e-6, "probe dx = {dx}");
    assert!(j["max_displacement_m"].as_f64().unwrap() >= dx);
    // The .vtu holds the rest mesh; ParaView warps it by `displacement`.
    let mesh = vesselsim_io::mesh::read_mesh(&out_vtu).expect("written .vtu reads back");
    assert_eq!(mesh.nodes().len(), 468);
    let text = std::fs::read(&out_vtu).unwrap();
    assert!(String::from_utf8_lossy(&text).contains("Name=\"displacement\""));
}

#[test]
fn until_static_stops_when_the_wall_is_at_rest() {
    let out = vesseld()
        .args(["run", "--scene"])
        .arg(config("scenes/tet_tensor_mass_468.toml"))
        .args(["--until-static", "1e-4", "--steps", "5000", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["reached_static"], true, "{j}");
    assert!(j["steps"].as_u64().unwrap() < 5000);
}

#[test]
fn check_reports_what_would_be_built() {
    let out = vesseld()
        .args(["check", "--scene"])
        .arg(config("scenes/default.toml"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let s = String::from_utf8_lossy(&out.stdout);
    assert!(
        s.contains("468 nodes") && s.contains("tensor-mass") && s.contains("72 fixed"),
        "{s}"
    );
}

#[test]
fn bad_scene_exits_with_a_named_error() {
    let path = temp("bad.toml");
    std::fs::write(&path, "[mesh]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.01, around = 12, along = 4 }\n[material]\nyoung_modulus = 5e5\npoisson_ratio = 0.45\ndensity = 1060\ncolour = 3\n[model]\nkind = \"tensor-mass\"\n").unwrap();
    for cmd in ["check", "run"] {
        let out = vesseld()
            .args([cmd, "--scene"])
            .arg(&path)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains("bad.toml") && e.contains("colour"), "{e}");
    }
    // A missing scene, and a scene whose mesh file is missing: the file
    // named, and the cause said once (the whole chain is printed).
    let mesh = temp("missing-mesh.toml");
    std::fs::write(&mesh, "[mesh]\nfile = \"nowhere.msh\"\n[material]\nyoung_modulus = 5e5\npoisson_ratio = 0.45\ndensity = 1060\n[model]\nkind = \"tensor-mass\"\n").unwrap();
    for (scene, name) in [(temp("absent.toml"), "absent.toml"), (mesh, "nowhere.msh")] {
        let out = vesseld()
            .args(["run", "--scene"])
            .arg(&scene)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2));
        let e = String::from_utf8_lossy(&out.stderr);
        assert!(e.contains(name), "{e}");
        assert_eq!(e.matches("No such file").count(), 1, "{e}");
    }
}

#[test]
fn a_run_that_blows_up_stops_and_says_where() {
    // Symplectic Euler at 1 ms is far beyond its stability limit (~10 µs).
    let path = temp("unstable.toml");
    let scene = std::fs::read_to_string(config("scenes/tet_tensor_mass_468.toml"))
        .unwrap()
        .replace(
            "integrator = \"implicit-euler\"",
            "integrator = \"explicit-euler\"",
        );
    std::fs::write(&path, scene).unwrap();
    let out = vesseld()
        .args(["run", "--scene"])
        .arg(&path)
        .args(["--steps", "100000", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["finite"], false);
    let at = j["failed_at_step"].as_u64().unwrap();
    // `steps` counts the steps kept; the refused one is the next.
    assert!(at > 0 && at < 100000 && j["steps"].as_u64().unwrap() + 1 == at);
    let why = j["failure"].as_str().expect("the reason, in the report");
    assert!(why.contains("m/s") || why.contains("inverted"), "{why}");
    // Every value the report states is the last good step's: finite, so
    // none is written as null.
    assert!(j["max_displacement_m"].as_f64().is_some_and(f64::is_finite));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains(&format!("step {at} refused")) && e.contains(why),
        "{e}"
    );
}

#[test]
fn shipped_daemon_config_parses_and_bad_settings_are_named() {
    // `serve --config` with the shipped file must get as far as listening;
    // a bad value must be refused with the file and field named.
    let bad = temp("bad-vesseld.toml");
    std::fs::write(&bad, "rate_hz = -5.0\n").unwrap();
    let out = vesseld()
        .args(["serve", "--config"])
        .arg(&bad)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("bad-vesseld.toml") && e.contains("rate_hz"),
        "{e}"
    );
    let unknown = temp("unknown-vesseld.toml");
    std::fs::write(&unknown, "listen_addr = \"127.0.0.1:1\"\n").unwrap();
    let out = vesseld()
        .args(["serve", "--config"])
        .arg(&unknown)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("listen_addr"));
    // A Zenoh configuration named while the bridge is off is a mistake,
    // not something to ignore.
    let idle = temp("zenoh-off-vesseld.toml");
    std::fs::write(&idle, "zenoh_config = \"config/zenoh.json5\"\n").unwrap();
    let out = vesseld()
        .args(["serve", "--no-shm", "--listen", "127.0.0.1:0", "--config"])
        .arg(&idle)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("zenoh_config") && e.contains("zenoh = true"),
        "{e}"
    );
    let text = std::fs::read_to_string(config("vesseld.toml")).unwrap();
    let parsed: toml::Table = toml::from_str(&text).expect("shipped config is TOML");
    assert_eq!(parsed["listen"].as_str(), Some("127.0.0.1:7878"));
}

#[test]
fn run_with_a_trace_reports_contact_and_is_deterministic() {
    let run = || {
        let out = vesseld()
            .args(["run", "--scene"])
            .arg(config("scenes/tet_tensor_mass_468_tool.toml"))
            .arg("--trace")
            .arg(config("traces/catheter_probe_468.csv"))
            .arg("--json")
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_slice::<serde_json::Value>(&out.stdout).expect("one JSON object")
    };
    let (a, b) = (run(), run());
    // The trace lasts 2 s at dt = 1 ms.
    assert_eq!(a["steps"], 2000);
    let c = &a["contact"];
    for key in [
        "steps_in_contact",
        "max_force_n",
        "mean_force_n",
        "max_depth_m",
    ] {
        assert!(c[key].is_number(), "contact.{key} missing: {c}");
    }
    // The probe touches the wall for part of the trace, not all of it.
    let steps = c["steps_in_contact"].as_u64().unwrap();
    assert!(steps > 200 && steps < 2000, "{steps} steps in contact");
    let (max, mean) = (
        c["max_force_n"].as_f64().unwrap(),
        c["mean_force_n"].as_f64().unwrap(),
    );
    assert!(max > 0.0 && mean > 0.0 && mean <= max);
    // Replay is deterministic: the same trace gives the same physics.
    assert_eq!(a["contact"], b["contact"]);
    assert_eq!(a["probes"], b["probes"]);

    // A scene without a tool refuses a trace, naming both.
    let out = vesseld()
        .args(["run", "--scene"])
        .arg(config("scenes/tet_tensor_mass_468.toml"))
        .arg("--trace")
        .arg(config("traces/catheter_probe_468.csv"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no [tool]") && err.contains("catheter_probe_468.csv"),
        "{err}"
    );
    // A broken trace names its file, line and column.
    let bad = temp("bad.csv");
    std::fs::write(
        &bad,
        "t,x,y,z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n0.001,0,zz,0,1,0,0,0\n",
    )
    .unwrap();
    let out = vesseld()
        .args(["run", "--scene"])
        .arg(config("scenes/tet_tensor_mass_468_tool.toml"))
        .arg("--trace")
        .arg(&bad)
        .output()
        .unwrap();
    std::fs::remove_file(&bad).ok();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.csv:3") && err.contains("column `y`"),
        "{err}"
    );
}

/// `vesseld check` times a few steps against the serving rate: the
/// 468-node scene's step (hundreds of µs) cannot keep 100 kHz, and is
/// warned about; at 1 Hz it is not.
#[test]
fn check_times_the_scene_against_the_rate_it_is_to_be_served_at() {
    let scene = config("scenes/tet_tensor_mass_468.toml");
    let run = |rate: &str| {
        let out = vesseld()
            .args(["check", "--scene"])
            .arg(&scene)
            .args(["--rate-hz", rate, "--steps", "20"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{out:?}");
        (
            String::from_utf8_lossy(&out.stdout).to_string(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (stdout, stderr) = run("100000");
    assert!(stdout.contains("timing: 20 free steps, median"), "{stdout}");
    assert!(
        stderr.contains("longer than the period at 100000 Hz"),
        "{stderr}"
    );
    let (_, stderr) = run("1");
    assert!(!stderr.contains("period"), "{stderr}");
    // A rate that cannot be served is refused, naming it.
    let out = vesseld()
        .args(["check", "--scene"])
        .arg(&scene)
        .args(["--rate-hz", "0"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rate-hz 0"));
}

/// `vesseld multirate --scene SCENE --trace <the probe trace> EXTRA…`.
fn multirate(scene: &str, extra: &[&str]) -> std::process::Output {
    vesseld()
        .args(["multirate", "--scene"])
        .arg(config(scene))
        .arg("--trace")
        .arg(config("traces/catheter_probe_468.csv"))
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn multirate_replays_a_trace_and_reports_each_rate_against_one_kilohertz() {
    let out_dir = temp("multirate");
    let out = multirate(
        "scenes/tet_tensor_mass_468_tool.toml",
        &["--rates", "1000,250", "--out", out_dir.to_str().unwrap()],
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(out_dir.join("multirate.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2, "{csv}");
    let rms = |r: &Vec<&str>| r[7].parse::<f64>().unwrap();
    // 1 kHz physics is the reference replayed again: the same force at
    // every instant (replay is deterministic), so exactly zero error.
    assert_eq!(rows[0][2], "1000");
    assert_eq!(rms(&rows[0]), 0.0, "{csv}");
    // At 250 Hz the rendered force differs, but stays a force of the same
    // contact: more than nothing, less than the reference's peak.
    assert_eq!(rows[1][2], "250");
    assert!(rms(&rows[1]) > 1e-4 && rms(&rows[1]) < 1.0, "{csv}");
    // Every instant is written: 2 000 of them, and the plot.
    let history = std::fs::read_to_string(out_dir.join("multirate_0.csv")).unwrap();
    assert_eq!(history.lines().count(), 2001);
    assert!(std::fs::read_to_string(out_dir.join("multirate_0.svg"))
        .unwrap()
        .starts_with("<svg"));
    let _ = std::fs::remove_dir_all(&out_dir);

    // A rate that does not divide the haptic loop's is refused by name.
    let out = multirate("scenes/tet_tensor_mass_468_tool.toml", &["--rates", "300"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--rates 300") && err.contains("divides"),
        "{err}"
    );
    // A scene without a tool has no force to render.
    let out = multirate("scenes/tet_tensor_mass_468.toml", &[]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no [tool]"), "{err}");
}
