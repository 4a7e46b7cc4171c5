//! Deterministic replay of the committed device traces.
//!
//! 1. The batch runner (`vesseld run --scene S --trace T`, here through
//!    the same library call) applies a trace against simulated time: two
//!    runs are bit-identical, and they match the committed golden values
//!    (`tests/golden/replay.json`). Tolerance 1e-6 relative: on this
//!    machine the runs are bit-identical; another x86-64 CPU may take other
//!    SIMD kernels in faer (chosen at run time) and round differently, and
//!    the damped wall keeps such differences at round-off × a modest
//!    condition number over a few thousand steps.
//! 2. The real server replays the same trace from `vessel-console`'s
//!    lockstep replay over loopback TCP and over iceoryx2 shared memory; the
//!    contact-force summary matches the golden batch values within 5 % of
//!    the mean force and 2 % of the steps, and the final displacement
//!    within 5 %: a pose that misses its step over
//!    a live transport lands one step late, which shifts a few samples.
//!
//! `VESSELSIM_BLESS=1 cargo test -p vesselsim-tests --test it replay::` rewrites
//! the golden file (after a deliberate physics change; say why in the
//! commit).

use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use vesselsim::batch::{run_with_trace, RunLimits};
use vesselsim_clients::connection::Connection;
use vesselsim_clients::console::{replay, Pacing, ReplayOptions};
use vesselsim_clients::proto::messages::Role;

const SCENE: &str = "tet_tensor_mass_468_tool.toml";
const TRACES: [&str; 2] = ["davinci_40_fast_roll.csv", "catheter_probe_468.csv"];

fn config(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../config")
        .join(path)
}

fn golden_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/replay.json")
}

fn batch(trace: &str) -> Value {
    let mut sim = vesselsim_io::load_scene(&config(&format!("scenes/{SCENE}"))).unwrap();
    let tr = vesselsim_io::trace::read(&config(&format!("traces/{trace}"))).unwrap();
    let steps = (tr.span().1 / sim.dt()).ceil() as u64;
    let r = run_with_trace(
        SCENE,
        &mut sim,
        RunLimits {
            steps,
            until_static: None,
        },
        Some(&tr),
        |_| {},
    );
    assert!(r.finite);
    let c = r.contact.expect("the scene has a tool");
    json!({
        "steps": r.steps,
        "steps_in_contact": c.steps_in_contact,
        "max_force_n": c.max_force_n,
        "mean_force_n": c.mean_force_n,
        "max_depth_m": c.max_depth_m,
        "final_max_displacement_m": r.max_displacement_m,
        "probe_mid_inner_m": r.probes["mid_inner"],
    })
}

fn close(a: &Value, b: &Value, rel: f64) -> bool {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            (x - y).abs() <= rel * x.abs().max(y.abs()) + 1e-300
        }
        (Value::Array(x), Value::Array(y)) => {
            let scale = x
                .iter()
                .chain(y)
                .filter_map(|v| v.as_f64())
                .fold(0.0, |m: f64, v| m.max(v.abs()));
            x.len() == y.len()
                && x.iter()
                    .zip(y)
                    .all(|(p, q)| (p.as_f64().unwrap() - q.as_f64().unwrap()).abs() <= rel * scale)
        }
        (Value::Object(x), Value::Object(y)) => {
            x.len() == y.len()
                && x.iter()
                    .all(|(k, v)| y.get(k).is_some_and(|w| close(v, w, rel)))
        }
        _ => a == b,
    }
}

#[test]
fn batch_replay_is_bit_identical_and_matches_the_golden_values() {
    let mut all = serde_json::Map::new();
    for trace in TRACES {
        let (a, b) = (batch(trace), batch(trace));
        assert_eq!(a, b, "{trace}: two runs differ");
        all.insert(trace.to_string(), a);
    }
    let all = Value::Object(all);
    if std::env::var_os("VESSELSIM_BLESS").is_some() {
        std::fs::write(
            golden_path(),
            serde_json::to_string_pretty(&all).unwrap() + "\n",
        )
        .unwrap();
        return;
    }
    let golden: Value =
        serde_json::from_str(&std::fs::read_to_string(golden_path()).unwrap()).unwrap();
    for trace in TRACES {
        assert!(
            close(&all[trace], &golden[trace], 1e-6),
            "{trace}: {}\nvs golden {}",
            all[trace],
            golden[trace]
        );
    }
}

/// The real `vesseld`, built by `cargo test --workspace` next to this
/// test's executable (target/<profile>/).
struct Server {
    child: Child,
    addr: String,
    _out: BufReader<std::process::ChildStdout>,
}

impl Server {
    fn start(instance: &str) -> Server {
        let exe = std::env::current_exe().unwrap();
        let bin = exe
            .parent()
            .and_then(|d| d.parent())
            .map(|d| d.join(format!("vesseld{}", std::env::consts::EXE_SUFFIX)))
            .unwrap();
        assert!(
            bin.exists(),
            "{} missing: run the workspace's tests (cargo test --workspace) or cargo build -p vesselsim-daemon first",
            bin.display()
        );
        let mut child = Command::new(&bin)
            .args([
                "serve",
                "--listen",
                "127.0.0.1:0",
                "--instance",
                instance,
                "--scene",
            ])
            .arg(config(&format!("scenes/{SCENE}")))
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let (mut first, mut shm) = (String::new(), String::new());
        out.read_line(&mut first).unwrap();
        out.read_line(&mut shm).unwrap();
        assert!(shm.contains(instance), "no shared memory: {shm:?}");
        let addr = first
            .split_whitespace()
            .find(|w| w.starts_with("127.0.0.1:"))
            .unwrap_or_else(|| panic!("no address in {first:?}"))
            .to_string();
        Server {
            child,
            addr,
            _out: out,
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[test]
fn live_replay_over_tcp_and_shared_memory_matches_the_batch_run() {
    let trace = TRACES[0];
    let golden: Value =
        serde_json::from_str(&std::fs::read_to_string(golden_path()).unwrap()).unwrap();
    let g = &golden[trace];
    let tr = vesselsim_io::trace::read(&config(&format!("traces/{trace}"))).unwrap();
    for transport in ["tcp", "shm"] {
        let instance = format!("replay-{}-{transport}", std::process::id());
        let server = Server::start(&instance);
        let url = match transport {
            "tcp" => format!("tcp://{}", server.addr),
            _ => format!("shm://{instance}@{}", server.addr),
        };
        let mut conn = Connection::connect(&url, Role::Master, "replay-test").unwrap();
        let r = replay(
            &mut conn,
            &tr,
            &ReplayOptions {
                pacing: Pacing::Lockstep,
                repeat: false,
                duration_s: None,
                dt: 1e-3,
            },
            |_| {},
        )
        .unwrap();
        assert!(r.errors.is_empty(), "{transport}: {:?}", r.errors);
        let steps = g["steps"].as_u64().unwrap() as f64;
        let in_contact = g["steps_in_contact"].as_u64().unwrap() as f64;
        assert!(
            (r.steps_in_contact as f64 - in_contact).abs() <= 0.02 * steps,
            "{transport}: {} steps in contact vs {in_contact}",
            r.steps_in_contact
        );
        let mean = g["mean_force_n"].as_f64().unwrap();
        assert!(
            (r.mean_force_n - mean).abs() <= 0.05 * mean,
            "{transport}: mean force {} vs {mean}",
            r.mean_force_n
        );
        // The wall at the end of the trace: the largest node displacement
        // in the last frame against the batch run's final state, 5 %.
        let d = g["final_max_displacement_m"].as_f64().unwrap();
        assert!(
            (r.final_max_displacement_m - d).abs() <= 0.05 * d,
            "{transport}: final max displacement {} vs {d}",
            r.final_max_displacement_m
        );
    }
}
