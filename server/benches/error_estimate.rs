//! `cargo bench -p vesselsim-server --bench error_estimate`: is the
//! reduced model's error estimate worth reading? Issue 34, item 2. On the
//! shipped `tet_reduced_p2_468_tool.toml` (48 modes of a 17.6k-node P2
//! tube, touched on the 468-node tube), cases nobody trained the basis
//! for — tool presses spread over the lumen wall at depths from 0.15 to
//! 1.2 mm (the basis holds no press at all: its dent is the residual
//! compliance of a unit patch load), `servo_cf` point forces normal to
//! the wall, and forces along it (axial, circumferential: directions no
//! load declares) — each run through the same ramp and hold by the
//! reduced model, with its estimate taken at the end, and by the fine
//! model in full (dynamic, direct solve, the scene's friction), whose
//! answer is the true error. Presses are judged by the felt force along
//! the contact normal, forces by the shape on the shown nodes.
//!
//! Writes `docs/error_estimate.csv` and `docs/error_estimate.svg` (the
//! scatter) and prints the Markdown table of BENCHMARKS.md, with the
//! correlation and the worst under-estimate. About 8 minutes; `-- TEXT`
//! runs only the cases whose name holds TEXT (and writes nothing).

use std::fmt::Write as _;
use std::path::Path;
use vesselsim::collision::BarycentricMapping;
use vesselsim::estimate::{EstimateInput, FineShadow};
use vesselsim::mesh::Mesh;
use vesselsim::scene::{self, config::LinearSolverKind};
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

const SCENE: &str = "../config/scenes/tet_reduced_p2_468_tool.toml";
/// Ramp, then hold (steps of 1 ms).
const RAMP: u64 = 40;
const STEPS: u64 = 80;

#[derive(Clone, Copy)]
enum Case {
    /// Tool centre pushed from touching the lumen (2 mm off the axis) to
    /// `depth` into the wall, at angle `theta` (rad) and height `z` (m).
    Press { theta: Real, z: Real, depth: Real },
    /// A force (N, in the wall's local frame: normal outward, along the
    /// axis, around) at the lumen point at `theta`, `z`.
    Force {
        theta: Real,
        z: Real,
        local: [Real; 3],
    },
}

impl Case {
    fn name(&self) -> String {
        match *self {
            Case::Press { theta, z, depth } => format!(
                "press {:.0}° z {:.0} mm, {:.2} mm deep",
                theta.to_degrees(),
                z * 1e3,
                depth * 1e3
            ),
            Case::Force { theta, z, local } => format!(
                "servo_cf {:.0}° z {:.0} mm, ({:.0}, {:.0}, {:.0}) mN n/axial/around",
                theta.to_degrees(),
                z * 1e3,
                local[0] * 1e3,
                local[1] * 1e3,
                local[2] * 1e3
            ),
        }
    }

    /// Drives `sim` at step `k` (1-based).
    fn drive(&self, sim: &mut Simulation, k: u64) {
        let s = (k as Real / RAMP as Real).min(1.0);
        let ease = s * s * (3.0 - 2.0 * s);
        match *self {
            Case::Press { theta, z, depth } => {
                let r = 0.002 + depth * ease;
                sim.set_tool_pose([r * theta.cos(), r * theta.sin(), z], [1.0, 0.0, 0.0, 0.0]);
            }
            Case::Force { theta, z, local } => {
                let (c, sn) = (theta.cos(), theta.sin());
                let (n, axial, around) = (Vec3::new(c, sn, 0.0), Vec3::z(), Vec3::new(-sn, c, 0.0));
                let f = (n * local[0] + axial * local[1] + around * local[2]) * ease;
                sim.system.applied.fill(Vec3::zeros());
                sim.apply_force_at(Vec3::new(0.003 * c, 0.003 * sn, z), f)
                    .expect("a surface to put the force on");
            }
        }
    }
}

fn cases() -> Vec<Case> {
    let mut out = Vec::new();
    let deg = |d: Real| d.to_radians();
    // 18 presses over the wall, 0.3 mm deep (the shipped probe's depth),
    // spread around (37.3° apart: every place within the coarse mesh's
    // 20° cells, not one place repeated by its symmetry) and along
    // (between and at its 2.5 mm rings).
    for (j, z) in [0.0083, 0.015, 0.0216].into_iter().enumerate() {
        for i in 0..6 {
            let t = 5.0 + 37.3 * i as Real + 6.1 * j as Real;
            out.push(Case::Press {
                theta: deg(t),
                z,
                depth: 0.0003,
            });
        }
    }
    // Depths from half to four times that, at two places.
    for (t, z) in [(15.0, 0.015), (250.0, 0.011)] {
        for depth in [0.00015, 0.0006, 0.0009, 0.0012] {
            out.push(Case::Press {
                theta: deg(t),
                z,
                depth,
            });
        }
    }
    // Normal point forces, 10–50 mN.
    for (t, z, f) in [
        (0.0, 0.015, 0.02),
        (100.0, 0.01, 0.05),
        (220.0, 0.02, 0.01),
        (310.0, 0.013, 0.03),
    ] {
        out.push(Case::Force {
            theta: deg(t),
            z,
            local: [-f, 0.0, 0.0],
        });
    }
    // Along the wall: directions no load declares.
    for (t, z, l) in [
        (30.0, 0.015, [0.0, 0.03, 0.0]),
        (160.0, 0.012, [0.0, 0.0, 0.03]),
        (260.0, 0.018, [-0.02, 0.02, 0.0]),
        (340.0, 0.009, [-0.02, 0.0, -0.02]),
    ] {
        out.push(Case::Force {
            theta: deg(t),
            z,
            local: l,
        });
    }
    out
}

fn build(cfg: &scene::SceneConfig, fine: bool) -> Simulation {
    let mut cfg = cfg.clone();
    if fine {
        let r = cfg.reduced.take().unwrap();
        cfg.mesh = r.fine;
        cfg.visual = None;
        cfg.probe.clear();
        cfg.solver.linear = LinearSolverKind::Cholesky;
    }
    let mut sim =
        scene::build::build_config(SCENE, &cfg, &vesselsim_io::SceneDir::of(Path::new(SCENE)))
            .unwrap();
    sim.prepare();
    sim
}

/// The largest distance of the reduced model's shown nodes from the full
/// model's answer there.
fn shown_error(red: &Simulation, full: &Simulation, map: &BarycentricMapping) -> Real {
    (0..red.mesh.nodes().len())
        .map(|i| {
            let u: Vec3 = map
                .entries(i)
                .map(|(n, w)| (full.state.x[n as usize] - full.mesh.nodes()[n as usize]) * w)
                .sum();
            (red.state.x[i] - red.mesh.nodes()[i] - u).norm()
        })
        .fold(0.0, Real::max)
}

struct Row {
    name: String,
    press: bool,
    estimated: Real,
    true_error: Real,
    scale: Real,
}

fn pearson(x: &[Real], y: &[Real]) -> Real {
    let n = x.len() as Real;
    let (mx, my) = (x.iter().sum::<Real>() / n, y.iter().sum::<Real>() / n);
    let sxy: Real = x.iter().zip(y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: Real = x.iter().map(|a| (a - mx).powi(2)).sum();
    let syy: Real = y.iter().map(|b| (b - my).powi(2)).sum();
    sxy / (sxx * syy).sqrt()
}

/// The scatter: estimated against true relative error, the line y = x.
fn svg(rows: &[Row]) -> String {
    let (w, h, m) = (520.0, 440.0, 60.0);
    let top = rows
        .iter()
        .flat_map(|r| [r.estimated.abs() / r.scale, r.true_error.abs() / r.scale])
        .fold(0.0, Real::max)
        * 1.1;
    let px = |v: Real| m + (w - 1.5 * m) * v / top;
    let py = |v: Real| h - m - (h - 1.5 * m) * v / top;
    let mut s = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n");
    let _ = writeln!(
        s,
        "<line x1=\"{}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"#999\" stroke-dasharray=\"4 3\"/>",
        px(0.0),
        py(0.0),
        px(top),
        py(top)
    );
    let _ = writeln!(s, "<line x1=\"{m}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/><line x1=\"{m}\" y1=\"{}\" x2=\"{m}\" y2=\"{}\" stroke=\"black\"/>", py(0.0), px(top), py(0.0), py(0.0), py(top));
    for k in 0..=4 {
        let v = top * k as Real / 4.0;
        let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{:.1} %</text><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.1} %</text>", px(v), py(0.0) + 16.0, 100.0 * v, m - 6.0, py(v) + 4.0, 100.0 * v);
    }
    for r in rows {
        let (x, y) = (r.true_error.abs() / r.scale, r.estimated.abs() / r.scale);
        let colour = if r.press { "#c0392b" } else { "#2471a3" };
        let _ = writeln!(s, "<circle cx=\"{:.1}\" cy=\"{:.1}\" r=\"4\" fill=\"{colour}\"><title>{}</title></circle>", px(x), py(y), r.name);
    }
    let _ = writeln!(s, "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">true error (the fine model run in full)</text>", w / 2.0, h - 14.0);
    let _ = writeln!(s, "<text x=\"16\" y=\"{}\" transform=\"rotate(-90 16 {})\" text-anchor=\"middle\">estimated error</text>", h / 2.0, h / 2.0);
    let _ = writeln!(s, "<text x=\"{}\" y=\"24\"><tspan fill=\"#c0392b\">● tool presses: felt force</tspan>  <tspan fill=\"#2471a3\">● servo_cf forces: shape</tspan>  - - y = x</text>", m);
    s + "</svg>\n"
}

fn main() {
    let path = Path::new(SCENE);
    let cfg = scene::build::parse(SCENE, &std::fs::read_to_string(path).unwrap()).unwrap();
    // `-- TEXT`: only the cases whose name holds it (a rerun of some).
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let mut rows = Vec::new();
    for case in cases() {
        if !only.is_empty() && !only.iter().any(|o| case.name().contains(o.as_str())) {
            continue;
        }
        let mut red = build(&cfg, false);
        let mut full = build(&cfg, true);
        let mut shadow =
            FineShadow::build(SCENE, &cfg, &vesselsim_io::SceneDir::of(path), &red.mesh)
                .unwrap()
                .unwrap();
        let Mesh::Tet(fine) = &full.mesh else {
            unreachable!()
        };
        let map = BarycentricMapping::onto_tets(red.mesh.nodes(), fine);
        let mut input = EstimateInput::for_sim(&red);
        for k in 1..=STEPS {
            case.drive(&mut red, k);
            case.drive(&mut full, k);
            red.step().expect("the reduced model's step");
            full.step().expect("the full model's step");
            if k == RAMP {
                input.fill(&red, k);
                shadow.estimate(&input).expect("the check");
            }
        }
        input.fill(&red, STEPS);
        let e = shadow.estimate(&input).expect("the check");
        let row = match case {
            Case::Press { .. } => {
                let (fr, ff) = (red.tool_sample(), full.tool_sample());
                let n = ff.normal;
                let (felt, truth) = (fr.force.dot(&n), ff.force.dot(&n));
                Row {
                    name: case.name(),
                    press: true,
                    estimated: e.force.unwrap_or(0.0),
                    true_error: felt - truth,
                    scale: felt.abs().max(truth.abs()),
                }
            }
            Case::Force { .. } => {
                let largest = full
                    .state
                    .x
                    .iter()
                    .zip(full.mesh.nodes())
                    .map(|(a, b)| (a - b).norm())
                    .fold(0.0, Real::max);
                let truth = shown_error(&red, &full, &map);
                Row {
                    name: case.name(),
                    press: false,
                    estimated: e.displacement,
                    true_error: truth,
                    scale: largest.max(truth),
                }
            }
        };
        eprintln!(
            "{}: estimated {:+.3e}, true {:+.3e} ({:.2} % / {:.2} %)",
            row.name,
            row.estimated,
            row.true_error,
            100.0 * row.estimated.abs() / row.scale,
            100.0 * row.true_error.abs() / row.scale
        );
        rows.push(row);
    }
    let docs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs");
    if !only.is_empty() {
        return;
    }
    let mut csv = String::from("case,kind,estimated,true_error,scale\n");
    for r in &rows {
        let _ = writeln!(
            csv,
            "\"{}\",{},{:e},{:e},{:e}",
            r.name,
            if r.press { "press" } else { "force" },
            r.estimated,
            r.true_error,
            r.scale
        );
    }
    std::fs::write(docs.join("error_estimate.csv"), csv).unwrap();
    std::fs::write(docs.join("error_estimate.svg"), svg(&rows)).unwrap();
    println!("| case | estimated | true | estimated / true |\n|---|---:|---:|---:|");
    for r in &rows {
        let unit = if r.press { "mN" } else { "µm" };
        let k = if r.press { 1e3 } else { 1e6 };
        println!(
            "| {} | {:+.3} {unit} ({:.1} %) | {:+.3} {unit} ({:.1} %) | {:.2} |",
            r.name,
            k * r.estimated,
            100.0 * r.estimated.abs() / r.scale,
            k * r.true_error,
            100.0 * r.true_error.abs() / r.scale,
            r.estimated / r.true_error
        );
    }
    let est: Vec<Real> = rows.iter().map(|r| r.estimated.abs() / r.scale).collect();
    let tru: Vec<Real> = rows.iter().map(|r| r.true_error.abs() / r.scale).collect();
    let worst = rows
        .iter()
        .map(|r| (r.true_error.abs() - r.estimated.abs()) / r.scale)
        .fold(Real::NEG_INFINITY, Real::max);
    let worst_ratio = rows
        .iter()
        .map(|r| r.estimated.abs() / r.true_error.abs())
        .fold(Real::INFINITY, Real::min);
    let sign = rows
        .iter()
        .filter(|r| r.press)
        .filter(|r| r.estimated.signum() == r.true_error.signum())
        .count();
    println!(
        "\n{} cases; correlation of estimated and true relative error {:.3}; worst under-estimate {:.2} percentage points (smallest estimated / true {:.2}); presses with the error's sign right: {} of {}",
        rows.len(),
        pearson(&est, &tru),
        100.0 * worst,
        worst_ratio,
        sign,
        rows.iter().filter(|r| r.press).count()
    );
}
