//! `vesseld sweep`: the speed–accuracy trade, measured. A grid of model ×
//! mesh resolution × solver × time step on four standard vessel problems,
//! each point's single-thread step rate and its error against a reference:
//!
//! - **pressure**: a thick tube (b = 2a, ten radii long, ends clamped) under
//!   1 kPa inside, 0.1 s after the load with strong damping; error: the
//!   inner wall's radial displacement at mid-length against Lamé's plane
//!   strain solution (analytic);
//! - **indent**: the reference tube pushed in at one spot of its outer
//!   wall by a bell-shaped traction (radius 1.2 mm, 33 kPa at its centre:
//!   50 mN on a flat wall); error: the RMS over the first 50 ms of the
//!   displacement history at the mid-wall point under the bell's centre
//!   against the reference run;
//! - **drag**: the tube as a cantilever (one end clamped) dragged sideways
//!   by a uniform shear traction of 0.1 N on its free rim's annulus — a
//!   large deflection with large rotation; error: the history of the mean
//!   displacement of eight mid-wall points on the free rim over 100 ms
//!   against the reference run;
//! - **felt**: the reference tube's lumen wall pressed 0.3 mm by a 1 mm
//!   catheter tip (2 N/mm penalty, a 0.5 mm contact patch) over 40 ms and
//!   held 10 ms; error: the RMS over the 50 ms of the force the tool feels
//!   against the reference run's, relative to its largest.
//!
//! Models: each engine model on linear tetrahedra; `-p2` the same on
//! quadratic ones (same cells); `fem-corotational-frozen(-p2)` the
//! corotational forces with the rest stiffness as the implicit matrix
//! (factored once: a linear model's step cost); `reduced-p2` the linear FEM of a P2 mesh
//! with twice the cells each way, reduced to 48 modes and its loads'
//! static shapes, shown on the grid mesh (`[reduced]`; its offline stage is
//! cached, not timed); `reduced-stvk-p2` the same fine mesh's St
//! Venant–Kirchhoff model projected exactly on 12 modes, the static
//! shapes and the modal derivatives of the lowest four and of the loads'
//! shapes (non-linear: large rotations).
//!
//! The reference is the mesh-converged model: corotational FEM on
//! quadratic tetrahedra on a finer mesh than any grid point's (30×20×2),
//! its exact tangent, CG to 1e-10, run at each point's own time step. A
//! point's `error` is against it: what the mesh and the model cost, at the
//! rate the point runs (the issue's "within 5 % of a mesh-converged model
//! at 1 kHz"). The time step's own cost is reported beside it:
//! `error_fine_dt` is against the same reference at dt = 0.25 ms, and the
//! report gives the reference's own distance between the two. Results: a
//! CSV, a Markdown table and one SVG plot per problem (error against step
//! rate, one series per model, the Pareto front of all points with each
//! point labelled, and the 1 kHz line).

use crate::svg::{self, Series};
use anyhow::{Context, Result};
use serde_json::{json, Value};
use std::path::Path;
use std::time::Instant;
use vesselsim::collision::BarycentricMapping;
use vesselsim::mesh::Mesh;
use vesselsim::scene;
use vesselsim::sim::Simulation;
use vesselsim::{Real, Vec3};

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Problem {
    Pressure,
    Indent,
    Drag,
    Felt,
}

/// Every problem, in the reports' order.
pub const PROBLEMS: [Problem; 4] = [
    Problem::Pressure,
    Problem::Indent,
    Problem::Drag,
    Problem::Felt,
];

impl Problem {
    pub fn name(self) -> &'static str {
        match self {
            Problem::Pressure => "pressure",
            Problem::Indent => "indent",
            Problem::Drag => "drag",
            Problem::Felt => "felt",
        }
    }
    fn duration(self) -> Real {
        match self {
            Problem::Pressure => 0.1,
            Problem::Indent | Problem::Felt => 0.05,
            Problem::Drag => 0.1,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Solver {
    Cg(Real),
    /// CG capped at this many iterations (tolerance 0).
    CgCap(usize),
    Direct,
    /// CG to a tolerance, preconditioned by multigrid on the tube's grid.
    Multigrid(Real),
}

impl Solver {
    fn name(self) -> String {
        match self {
            Solver::Cg(t) => format!("cg tol {t:e}"),
            Solver::CgCap(n) => format!("cg {n} it"),
            Solver::Direct => "direct".into(),
            Solver::Multigrid(t) => format!("cg+multigrid tol {t:e}"),
        }
    }
    /// Its entries of the scene's `[solver]`.
    fn table(self) -> Value {
        match self {
            Solver::Cg(t) => json!({"linear": "cg", "tolerance": t, "max_iterations": 2000}),
            Solver::CgCap(n) => json!({"linear": "cg", "tolerance": 0.0, "max_iterations": n}),
            Solver::Direct => json!({"linear": "cholesky"}),
            Solver::Multigrid(t) => json!({
                "linear": "cg", "preconditioner": "multigrid", "tolerance": t, "max_iterations": 2000
            }),
        }
    }
}

#[derive(Debug)]
pub struct Family {
    /// The problems run, in the reports' order.
    pub problems: Vec<Problem>,
    pub models: Vec<&'static str>,
    /// (around, along, through) per problem size class.
    pub meshes: Vec<[usize; 3]>,
    pub solvers: Vec<Solver>,
    pub dts: Vec<Real>,
    /// The reference runs' mesh ([`REF_MESH`] unless a quick run or a
    /// test asks for a cheaper one); their model is [`reference_model`]'s.
    pub reference: [usize; 3],
    /// How many times finer, each way, the fine P2 mesh of the reduced
    /// models is than the grid mesh they are shown on (2; 1 in a quick
    /// run, whose reduced models then reduce the P2 mesh of the grid's
    /// own cells, so that their offline stage takes seconds).
    pub reduced_refinement: usize,
    /// The reference's fine time step, of `error_fine_dt` ([`FINE_DT`];
    /// twice it in a quick run).
    pub fine_dt: Real,
}

/// A family file (`vesseld sweep --family F.toml`):
///
/// ```toml
/// problems = ["indent", "drag"]          # optional: all four when absent
/// models = ["tensor-mass", "fem-corotational"]
/// meshes = [[12, 8, 1], [18, 12, 1]]      # around, along, through
/// solvers = ["cg:1e-6", "cap:5", "direct", "multigrid:1e-6"] # CG to a tolerance, CG capped,
///                                        # direct, CG with multigrid to a tolerance
/// dts = [1e-3, 5e-4]
/// ```
#[derive(Debug, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct FamilyFile {
    problems: Option<Vec<String>>,
    models: Vec<String>,
    meshes: Vec<[usize; 3]>,
    solvers: Vec<String>,
    dts: Vec<Real>,
}

impl Family {
    /// Reads a family file; errors name the file, the field and the value.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let f: FamilyFile = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
        let problems = match &f.problems {
            None => PROBLEMS.to_vec(),
            Some(names) => {
                let mut out = Vec::new();
                for n in names {
                    let p = PROBLEMS.iter().find(|p| p.name() == n).ok_or_else(|| {
                        anyhow::anyhow!(
                            "{}: problems: {n:?}; expected some of {:?}",
                            path.display(),
                            PROBLEMS.map(Problem::name)
                        )
                    })?;
                    out.push(*p);
                }
                anyhow::ensure!(
                    !out.is_empty(),
                    "{}: problems: empty; expected some of {:?} (or no entry for all)",
                    path.display(),
                    PROBLEMS.map(Problem::name)
                );
                out
            }
        };
        let mut models = Vec::new();
        for m in &f.models {
            let k = MODELS.iter().find(|k| *k == m).ok_or_else(|| {
                anyhow::anyhow!(
                    "{}: models: {m:?}; expected one of {MODELS:?}",
                    path.display()
                )
            })?;
            models.push(*k);
        }
        let mut solvers = Vec::new();
        // A relative tolerance: 0 < TOL < 1.
        let tolerance = |t: &str| t.parse::<Real>().ok().filter(|t| *t > 0.0 && *t < 1.0);
        for s in &f.solvers {
            let parsed = if s == "direct" {
                Some(Solver::Direct)
            } else if let Some(t) = s.strip_prefix("cg:") {
                tolerance(t).map(Solver::Cg)
            } else if let Some(t) = s.strip_prefix("multigrid:") {
                tolerance(t).map(Solver::Multigrid)
            } else if let Some(n) = s.strip_prefix("cap:") {
                n.parse::<usize>()
                    .ok()
                    .filter(|n| *n > 0)
                    .map(Solver::CgCap)
            } else {
                None
            };
            solvers.push(parsed.ok_or_else(|| {
                anyhow::anyhow!("{}: solvers: {s:?}; expected \"direct\", \"cg:TOL\", \"multigrid:TOL\" (0 < TOL < 1) or \"cap:N\"", path.display())
            })?);
        }
        for m in &f.meshes {
            anyhow::ensure!(
                m[0] >= 6 && m[1] >= 2 && m[2] >= 1 && m[0] * m[1] * m[2] <= 200_000,
                "{}: meshes: {m:?}; expected around >= 6, along >= 2, through >= 1",
                path.display()
            );
        }
        for &dt in &f.dts {
            anyhow::ensure!(
                dt > 0.0 && dt <= 0.01,
                "{}: dts: {dt}; expected 0 < dt <= 0.01 s",
                path.display()
            );
        }
        anyhow::ensure!(
            !(models.is_empty() || f.meshes.is_empty() || solvers.is_empty() || f.dts.is_empty()),
            "{}: every list (models, meshes, solvers, dts) needs at least one entry",
            path.display()
        );
        Ok(Family {
            problems,
            models,
            meshes: f.meshes,
            solvers,
            dts: f.dts,
            reference: REF_MESH,
            reduced_refinement: 2,
            fine_dt: FINE_DT,
        })
    }

    /// The smoke run a user tries first (`--quick`): every model kind —
    /// linear and quadratic elements, the frozen corotational matrix, the
    /// reduced linear and StVK models — on a mesh coarser than the full
    /// grid's, direct solves at 1 ms, against a quadratic reference on the
    /// full grid's coarsest cells ([`QUICK_REF_MESH`]: finer than the
    /// quick grid's each way, so every point's error is the mesh's and the
    /// model's, not the reference's), its fine time step 0.5 ms.
    pub fn quick() -> Self {
        Family {
            problems: PROBLEMS.to_vec(),
            models: MODELS.to_vec(),
            meshes: vec![[8, 6, 1]],
            solvers: vec![Solver::Direct],
            dts: vec![1e-3],
            reference: QUICK_REF_MESH,
            reduced_refinement: 1,
            fine_dt: 2.0 * FINE_DT,
        }
    }
    /// Every model on three meshes, four solvers and three time steps.
    pub fn full() -> Self {
        Family {
            problems: PROBLEMS.to_vec(),
            models: MODELS.to_vec(),
            meshes: vec![[12, 8, 1], [18, 12, 1], [24, 16, 2]],
            solvers: vec![
                Solver::CgCap(5),
                Solver::Cg(1e-3),
                Solver::Cg(1e-6),
                Solver::Direct,
            ],
            dts: vec![5e-4, 1e-3, 2e-3],
            reference: REF_MESH,
            reduced_refinement: 2,
            fine_dt: FINE_DT,
        }
    }
}

/// The models a sweep can run (see the module's doc).
pub const MODELS: [&str; 13] = [
    "tensor-mass",
    "tensor-mass-stvk",
    "fem-linear",
    "fem-corotational",
    "fem-corotational-frozen",
    "fem-corotational-frozen-p2",
    "mass-spring",
    "fem-linear-p2",
    "fem-corotational-p2",
    "fem-stvk",
    "fem-stvk-p2",
    "reduced-p2",
    "reduced-stvk-p2",
];

/// The reference runs' mesh.
const REF_MESH: [usize; 3] = [30, 20, 2];

/// The quick run's reference mesh (P2): finer than its grid mesh each way.
pub const QUICK_REF_MESH: [usize; 3] = [12, 8, 1];

/// The reference run's model for problem `p`: quadratic corotational FEM,
/// except on the drag, where linear corotational tetrahedra stay: the
/// drag's 0.1 N spread evenly over the free rim's nodes puts a P2 rim's
/// corner nodes under point forces that invert its elements within
/// 60 steps (measured on 24×16×2: step 56), a load that is consistent
/// for linear tetrahedra only.
fn reference_model(_p: Problem) -> &'static str {
    "fem-corotational-p2"
}

/// A sweep model's engine model kind, element order, whether it is the
/// reduced model of a finer P2 mesh, and whether its implicit matrix is
/// the frozen rest stiffness (`fem-corotational-frozen`).
fn model_parts(model: &str) -> (&str, u8, bool, bool) {
    match model {
        "reduced-p2" => return ("fem-linear", 1, true, false),
        "reduced-stvk-p2" => return ("fem-stvk", 1, true, false),
        _ => {}
    }
    let (m, order) = match model.strip_suffix("-p2") {
        Some(m) => (m, 2),
        None => (model, 1),
    };
    match m.strip_suffix("-frozen") {
        Some(kind) => (kind, order, false, true),
        None => (m, order, false, false),
    }
}

/// A grid mesh's cells for problem `p`: the pressure problem's tube is
/// twice as long and five times as thick, so it gets more cells along and
/// twice the layers.
fn cells(p: Problem, mesh: [usize; 3]) -> [usize; 3] {
    match p {
        Problem::Pressure => [mesh[0], (mesh[1] as f64 * 1.25) as usize, 2 * mesh[2]],
        _ => mesh,
    }
}

/// The sweep's tube generator.
fn tube(wall: Real, length: Real, cells: [usize; 3], order: u8) -> Value {
    let [a, l, t] = cells;
    json!({
        "kind": "tube-tet", "inner_radius": 0.003, "wall": wall, "length": length,
        "around": a, "along": l, "through": t, "order": order,
    })
}

/// A scene built as data, as the scene file's TOML: every scene the sweep
/// runs goes through the same parser as a user's.
fn scene_toml(scene: &Value) -> String {
    toml::to_string(scene).expect("a scene of tables, numbers and strings is TOML")
}

/// What a sweep point runs: problem, model, grid mesh, solver, time step,
/// and the refinement of a reduced model's fine mesh.
#[derive(Debug, Clone, Copy)]
struct PointSpec<'a> {
    problem: Problem,
    model: &'a str,
    mesh: [usize; 3],
    solver: Solver,
    dt: Real,
    reduced_refinement: usize,
}

fn scene_text(spec: PointSpec) -> String {
    let PointSpec {
        problem: p,
        model,
        mesh,
        solver,
        dt,
        reduced_refinement,
    } = spec;
    let (kind, order, reduced, frozen) = model_parts(model);
    let (wall, length) = match p {
        Problem::Pressure => (0.003, 0.06),
        _ => (0.0006, 0.03),
    };
    let cells = cells(p, mesh);
    let mut solver = solver.table();
    solver["dt"] = dt.into();
    solver["rayleigh_mass"] = if p == Problem::Pressure { 100.0 } else { 20.0 }.into();
    let open_ends = json!({"open_ends": true});
    let mut scene = json!({
        "mesh": {"generate": tube(wall, length, cells, order)},
        "material": {"young_modulus": 5.0e5, "poisson_ratio": 0.3, "density": 1060.0},
        "model": {"kind": kind, "frozen_matrix": frozen},
        "solver": solver,
        "fixed": [{"select": if p == Problem::Drag {
            json!({"box": {"min": [-1.0, -1.0, -1e-6], "max": [1.0, 1.0, 1e-6]}})
        } else {
            open_ends
        }}],
    });
    match p {
        Problem::Pressure => {
            scene["load"] = json!([{
                "kind": "pressure", "value": 1.0e3, "follow": false,
                "select": {"cylinder": {"point": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0], "r_max": 0.0030001}},
            }])
        }
        Problem::Indent => {
            scene["load"] = json!([{
                "kind": "traction", "value": [-indent_peak(), 0.0, 0.0],
                "bell": {"center": [OUTER, 0.0, 0.015], "radius": INDENT_RADIUS},
                "select": {"cylinder": {
                    "point": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 1.0], "r_min": OUTER - 1e-7, "r_max": 1.0,
                }},
            }])
        }
        Problem::Drag => {
            scene["load"] = json!([{
                "kind": "traction", "value": [drag_shear(), 0.0, 0.0],
                "select": {"box": {"min": [-1.0, -1.0, 0.029999], "max": [1.0, 1.0, 0.030001]}},
            }])
        }
        Problem::Felt => {
            scene["tool"] = json!({
                "shape": "sphere", "radius": 0.001, "stiffness": 2000.0, "patch_radius": 0.0005,
            })
        }
    }
    if reduced {
        // The non-linear model's online cost grows as its rank⁴: fewer
        // modes, and the derivatives of the lowest four and of the load.
        let mut basis = if kind == "fem-stvk" {
            json!({"modes": 12, "derivatives": 4})
        } else {
            json!({"modes": 48})
        };
        basis["fine"] = json!({
            "generate": tube(wall, length, cells.map(|c| reduced_refinement * c), 2)
        });
        scene["reduced"] = basis;
    }
    scene_toml(&scene)
}

/// The reference tube's outer radius (m): 3 mm lumen, 0.6 mm wall.
const OUTER: Real = 0.0036;
/// The indent's bell radius (m).
const INDENT_RADIUS: Real = 0.0012;
/// The indent's and the drag's total force (N).
const INDENT_FORCE: Real = 0.05;
const DRAG_FORCE: Real = 0.02;

/// The indent's peak traction (Pa): `3 F / (π R²)` puts [`INDENT_FORCE`]
/// on a flat wall (the bell carries `π R² / 3` of its peak).
fn indent_peak() -> Real {
    3.0 * INDENT_FORCE / (std::f64::consts::PI * INDENT_RADIUS * INDENT_RADIUS)
}

/// The drag's shear (Pa): [`DRAG_FORCE`] over the rim's annulus.
fn drag_shear() -> Real {
    DRAG_FORCE / (std::f64::consts::PI * (OUTER * OUTER - 0.003 * 0.003))
}

/// The largest fine model the sweep reduces: its offline stage stays
/// within a few minutes here (17.6k P2 nodes with the tool's residual:
/// 167 s).
const MAX_FINE_NODES: usize = 40_000;

/// The fine model's node count when `model` is `reduced-p2` and that is
/// more than [`MAX_FINE_NODES`].
fn too_fine_to_reduce(
    p: Problem,
    model: &str,
    mesh: [usize; 3],
    refinement: usize,
) -> Option<usize> {
    if !model_parts(model).2 {
        return None;
    }
    let [a, l, t] = cells(p, mesh);
    // P2 nodes of k times the cells: 2ka around, 2kl + 1 along, 2kt + 1
    // through.
    let k = 2 * refinement;
    let n = k * a * (k * l + 1) * (k * t + 1);
    (n > MAX_FINE_NODES).then_some(n)
}

/// The felt problem's tool centre at time `t`: from touching the lumen
/// wall (centre 1 mm inside it, at mid-length) to 0.3 mm into it over
/// 40 ms (smoothstep), then held.
fn felt_tool_at(t: Real) -> [Real; 3] {
    let s = (t / 0.04).clamp(0.0, 1.0);
    let ease = s * s * (3.0 - 2.0 * s);
    [0.002 + 0.0003 * ease, 0.0, 0.015]
}

/// The points (rest positions, m) whose mean displacement the history
/// follows: fixed in space, so every mesh is read at the same place
/// (through its shape functions), not at whichever nodes it happens to
/// have near it.
fn probe_points(p: Problem) -> Vec<Vec3> {
    let mid = 0.5 * (0.003 + OUTER);
    match p {
        Problem::Indent => vec![Vec3::new(mid, 0.0, 0.015)],
        Problem::Drag => (0..8)
            .map(|k| {
                let a = k as Real * std::f64::consts::FRAC_PI_4;
                Vec3::new(mid * a.cos(), mid * a.sin(), 0.03)
            })
            .collect(),
        Problem::Pressure | Problem::Felt => Vec::new(),
    }
}

/// The nodes whose mean displacement the pressure history follows (the
/// felt problem follows the tool's force; its probe only has to exist).
fn probe_nodes(p: Problem, sim: &Simulation) -> Vec<usize> {
    let rest = sim.mesh.nodes();
    let pick = |f: &dyn Fn(&Vec3) -> bool| -> Vec<usize> {
        (0..rest.len()).filter(|&i| f(&rest[i])).collect()
    };
    match p {
        Problem::Pressure => {
            let n = pick(&|q| {
                ((q.x * q.x + q.y * q.y).sqrt() - 0.003).abs() < 1e-9 && (q.z - 0.03).abs() < 1e-9
            });
            if n.is_empty() {
                // Odd cell counts along: the ring nearest mid-length.
                let zc = rest
                    .iter()
                    .map(|q| q.z)
                    .min_by(|a, b| (a - 0.03).abs().total_cmp(&(b - 0.03).abs()))
                    .unwrap_or(0.03);
                pick(&|q| {
                    ((q.x * q.x + q.y * q.y).sqrt() - 0.003).abs() < 1e-9 && (q.z - zc).abs() < 1e-9
                })
            } else {
                n
            }
        }
        Problem::Felt | Problem::Indent | Problem::Drag => {
            pick(&|q| (q - Vec3::new(0.003, 0.0, 0.015)).norm() < 0.0012)
        }
    }
}

struct Run {
    steps_per_s: Real,
    /// (t, mean probe displacement, or the felt force) every millisecond
    /// of simulated time.
    history: Vec<(Real, Vec3)>,
    /// Pressure: mean radial displacement of the probe at the end.
    radial: Real,
    nodes: usize,
    finite: bool,
}

fn run(spec: PointSpec) -> Result<Run> {
    let PointSpec {
        problem: p,
        model,
        mesh,
        solver,
        dt,
        ..
    } = spec;
    let text = scene_text(spec);
    let mut sim = scene::build(
        &format!("sweep {} {model}", p.name()),
        &text,
        &vesselsim_io::SceneDir::new("."),
    )
    .with_context(|| format!("sweep scene {} {model} {mesh:?}", p.name()))?;
    let probe = probe_nodes(p, &sim);
    anyhow::ensure!(
        !probe.is_empty(),
        "sweep {}: no probe nodes on mesh {mesh:?}",
        p.name()
    );
    sim.prepare();
    let steps = (p.duration() / dt).round() as u64;
    let every = ((1e-3 / dt).round() as u64).max(1);
    let points = probe_points(p);
    let map = match &sim.mesh {
        Mesh::Tet(t) if !points.is_empty() => Some(BarycentricMapping::onto_tets(&points, t)),
        _ => None,
    };
    if let Some(m) = &map {
        // A point is inside every mesh of the family (mid-wall); one read
        // from outside would be extrapolated, not measured.
        anyhow::ensure!(
            m.max_outside < 1e-9,
            "sweep {}: a probe point lies {:e} m outside mesh {mesh:?}",
            p.name(),
            m.max_outside
        );
    }
    let mean = |sim: &Simulation| -> Vec3 {
        match &map {
            Some(m) => {
                (0..m.len())
                    .map(|i| m.point(i, &sim.state.x) - m.point(i, sim.mesh.nodes()))
                    .sum::<Vec3>()
                    / m.len() as Real
            }
            None => {
                probe
                    .iter()
                    .map(|&i| sim.state.x[i] - sim.mesh.nodes()[i])
                    .sum::<Vec3>()
                    / probe.len() as Real
            }
        }
    };
    let mut history = vec![(0.0, Vec3::zeros())];
    // Each step timed on its own: the rate reported is one over the median
    // step, which a burst of noise on this shared machine does not move.
    let mut times = vesselsim::batch::step_times();
    let mut finite = true;
    let felt = p == Problem::Felt;
    let follow = |sim: &Simulation| {
        if felt {
            sim.tool_sample().force
        } else {
            mean(sim)
        }
    };
    for k in 1..=steps {
        if felt {
            sim.set_tool_pose(felt_tool_at(sim.time + dt), [1.0, 0.0, 0.0, 0.0]);
        }
        let t0 = Instant::now();
        let stepped = sim.step();
        times.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
        if let Err(d) = stepped {
            // The guard refused a step: the point diverged (its error is
            // infinite), and the reason goes to the log.
            eprintln!(
                "… {model} {mesh:?} {} dt {dt:e} on {}: step {k} refused: {d}",
                solver.name(),
                p.name()
            );
            finite = false;
            break;
        }
        if k % every == 0 {
            history.push((sim.time, follow(&sim)));
        }
    }
    let median = vesselsim::batch::percentiles(&times).p50 * 1e-6;
    let radial = probe
        .iter()
        .map(|&i| {
            let q = sim.mesh.nodes()[i];
            let rd = Vec3::new(q.x, q.y, 0.0).normalize();
            (sim.state.x[i] - q).dot(&rd)
        })
        .sum::<Real>()
        / probe.len() as Real;
    Ok(Run {
        steps_per_s: 1.0 / median.max(1e-9),
        history,
        radial,
        nodes: sim.mesh.nodes().len(),
        finite: finite && sim.is_finite(),
    })
}

/// RMS over time of the history's distance from the reference, relative to
/// the reference's largest displacement.
fn history_error(h: &[(Real, Vec3)], reference: &[(Real, Vec3)]) -> Real {
    let scale = reference
        .iter()
        .map(|(_, u)| u.norm())
        .fold(0.0, Real::max)
        .max(1e-30);
    let at = |t: Real| -> Vec3 {
        let k = reference.partition_point(|(s, _)| *s < t);
        if k == 0 {
            return reference[0].1;
        }
        if k >= reference.len() {
            return reference[reference.len() - 1].1;
        }
        let (a, b) = (&reference[k - 1], &reference[k]);
        let w = (t - a.0) / (b.0 - a.0);
        a.1 * (1.0 - w) + b.1 * w
    };
    let sum: Real = h.iter().map(|(t, u)| (u - at(*t)).norm_squared()).sum();
    (sum / h.len().max(1) as Real).sqrt() / scale
}

pub struct Point {
    pub problem: Problem,
    pub model: &'static str,
    pub mesh: [usize; 3],
    pub nodes: usize,
    pub solver: Solver,
    pub dt: Real,
    pub steps_per_s: Real,
    /// Against the reference at the point's dt (or Lamé's answer).
    pub error: Real,
    /// Against the reference at the family's fine time step (or Lamé's
    /// answer).
    pub error_fine_dt: Real,
}

/// The reference's time step for `error_fine_dt` (s).
pub const FINE_DT: Real = 2.5e-4;

/// The reference model's own error from its time step: its history at
/// `dt` against its history at [`FINE_DT`].
pub struct TimeStepError {
    pub problem: Problem,
    pub dt: Real,
    pub error: Real,
}

/// A sweep's points and what the time step alone costs the reference.
pub struct Sweep {
    pub points: Vec<Point>,
    pub time_steps: Vec<TimeStepError>,
    /// The reference's fine time step (s).
    pub fine_dt: Real,
}

/// A problem's reference histories: at the family's fine time step, and
/// at each of its dts.
struct References {
    fine: Vec<(Real, Vec3)>,
    at: Vec<(Real, Vec<(Real, Vec3)>)>,
}

impl References {
    fn run(p: Problem, mesh: [usize; 3], dts: &[Real], fine_dt: Real) -> Result<Self> {
        let model = reference_model(p);
        let one = |dt: Real| -> Result<Vec<(Real, Vec3)>> {
            let t0 = Instant::now();
            let r = run(PointSpec {
                problem: p,
                model,
                mesh,
                solver: Solver::Cg(1e-10),
                dt,
                reduced_refinement: 1,
            })?;
            // A reference the guard stopped is no reference: the sweep
            // fails with the reason already logged.
            anyhow::ensure!(
                r.finite,
                "sweep {}: the reference run ({model} {mesh:?}, dt {dt:e}) was refused",
                p.name()
            );
            eprintln!(
                "… {} reference ({model} {mesh:?}, {} nodes, dt {dt:e}): {:.0} s",
                p.name(),
                r.nodes,
                t0.elapsed().as_secs_f64()
            );
            Ok(r.history)
        };
        let fine = one(fine_dt)?;
        let mut at = Vec::new();
        for &dt in dts {
            let h = if dt == fine_dt {
                fine.clone()
            } else {
                one(dt)?
            };
            at.push((dt, h));
        }
        Ok(References { fine, at })
    }

    fn at(&self, dt: Real) -> &[(Real, Vec3)] {
        self.at
            .iter()
            .find(|(d, _)| *d == dt)
            .map(|(_, h)| h.as_slice())
            .unwrap_or(&self.fine)
    }
}

impl Point {
    /// A short name of the configuration, for a plot's label.
    fn label(&self) -> String {
        let [a, l, t] = self.mesh;
        format!(
            "{} {a}×{l}×{t} {} {} ms",
            self.model,
            self.solver.name(),
            self.dt * 1e3
        )
    }
}

/// Runs the family; `progress(done, total)` after each point.
pub fn sweep(family: &Family, mut progress: impl FnMut(usize, usize)) -> Result<Sweep> {
    let problems = &family.problems;
    let total = problems.len()
        * family.models.len()
        * family.meshes.len()
        * family.solvers.len()
        * family.dts.len();
    let mut done = 0;
    let mut out = Vec::new();
    let mut time_steps = Vec::new();
    // Lamé plane strain at r = a for the thick tube.
    let (a, b, pr, e, nu) = (0.003, 0.006, 1.0e3, 5.0e5, 0.3);
    let lame = pr * a * a / (b * b - a * a) * (1.0 + nu) / e * ((1.0 - 2.0 * nu) * a + b * b / a);
    for &p in problems {
        let reference = match p {
            Problem::Pressure => None,
            _ => {
                let r = References::run(p, family.reference, &family.dts, family.fine_dt)?;
                for (dt, h) in &r.at {
                    time_steps.push(TimeStepError {
                        problem: p,
                        dt: *dt,
                        error: history_error(h, &r.fine),
                    });
                }
                Some(r)
            }
        };
        for &model in &family.models {
            for &mesh in &family.meshes {
                for &solver in &family.solvers {
                    for &dt in &family.dts {
                        if let Some(n) =
                            too_fine_to_reduce(p, model, mesh, family.reduced_refinement)
                        {
                            eprintln!(
                                "… {model} {mesh:?} on {}: skipped (its fine model would have {n} nodes; the sweep reduces at most {MAX_FINE_NODES})",
                                p.name()
                            );
                            done += 1;
                            progress(done, total);
                            continue;
                        }
                        let r = run(PointSpec {
                            problem: p,
                            model,
                            mesh,
                            solver,
                            dt,
                            reduced_refinement: family.reduced_refinement,
                        })?;
                        let (error, error_fine_dt) = if !r.finite {
                            (Real::INFINITY, Real::INFINITY)
                        } else {
                            match &reference {
                                None => {
                                    let e = (r.radial - lame).abs() / lame;
                                    (e, e)
                                }
                                Some(refs) => (
                                    history_error(&r.history, refs.at(dt)),
                                    history_error(&r.history, &refs.fine),
                                ),
                            }
                        };
                        out.push(Point {
                            problem: p,
                            model,
                            mesh,
                            nodes: r.nodes,
                            solver,
                            dt,
                            steps_per_s: r.steps_per_s,
                            error,
                            error_fine_dt,
                        });
                        done += 1;
                        progress(done, total);
                    }
                }
            }
        }
    }
    Ok(Sweep {
        points: out,
        time_steps,
        fine_dt: family.fine_dt,
    })
}

pub fn csv(points: &[Point]) -> String {
    crate::csv_out::table(
        &[
            "problem",
            "model",
            "around",
            "along",
            "through",
            "nodes",
            "solver",
            "dt_s",
            "steps_per_s",
            "error",
            "error_fine_dt",
        ],
        points.iter().map(|p| {
            vec![
                p.problem.name().to_string(),
                p.model.to_string(),
                p.mesh[0].to_string(),
                p.mesh[1].to_string(),
                p.mesh[2].to_string(),
                p.nodes.to_string(),
                p.solver.name().to_string(),
                format!("{:e}", p.dt),
                format!("{:.1}", p.steps_per_s),
                format!("{:.6e}", p.error),
                format!("{:.6e}", p.error_fine_dt),
            ]
        }),
    )
}

/// One SVG per problem: error against step rate, a series per model and
/// the Pareto front.
pub fn plots(points: &[Point]) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for p in PROBLEMS {
        if !points.iter().any(|q| q.problem == p) {
            continue;
        }
        let here: Vec<&Point> = points
            .iter()
            .filter(|q| q.problem == p && q.error.is_finite())
            .collect();
        let mut models: Vec<&str> = here.iter().map(|q| q.model).collect();
        models.dedup();
        models.sort_unstable();
        models.dedup();
        let mut series: Vec<Series> = models
            .iter()
            .map(|m| Series {
                name: m.to_string(),
                points: here
                    .iter()
                    .filter(|q| q.model == *m)
                    .map(|q| (q.steps_per_s, q.error))
                    .collect(),
                line: false,
            })
            .collect();
        let all: Vec<(f64, f64)> = here.iter().map(|q| (q.steps_per_s, q.error)).collect();
        let front = svg::pareto(&all);
        // Each point of the front named by its configuration.
        let labels: Vec<(f64, f64, String)> = front
            .iter()
            .filter_map(|&(x, y)| {
                here.iter()
                    .find(|q| q.steps_per_s == x && q.error == y)
                    .map(|q| (x, y, q.label()))
            })
            .collect();
        series.push(Series {
            name: "Pareto front".into(),
            points: front,
            line: true,
        });
        out.push((
            format!("tradeoff_{}.svg", p.name()),
            svg::plot_marked(
                &format!("{}: error against step rate", p.name()),
                "steps per second (single thread)",
                "relative error",
                &series,
                &svg::Marks {
                    x_line: Some((1000.0, "1 kHz")),
                    labels: &labels,
                },
            ),
        ));
    }
    out
}

/// Today's date (UTC) as YYYY-MM-DD, from the system clock (the civil
/// calendar from days since 1970, Hinnant's algorithm: no date crate for
/// one line of a report).
pub fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs())
        .unwrap_or(0) as i64;
    let z = secs.div_euclid(86_400) + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + (m <= 2) as i64;
    format!("{y:04}-{m:02}-{d:02}")
}

pub fn markdown(sweep: &Sweep, command: &str) -> String {
    let points = &sweep.points;
    let mut s = String::new();
    s.push_str("# The speed–accuracy trade\n\n");
    s.push_str(&format!(
        "Generated on {} (UTC) by `{command}` on the project's shared 2-core VM (step rates are\nsingle-thread, one over the median step, and noisy: read ratios, not digits). See `server/daemon/src/sweep.rs` for the\nproblems and the reference runs. The figures: `tradeoff_pressure.svg`, `tradeoff_indent.svg`,\n`tradeoff_drag.svg`, `tradeoff_felt.svg` (error against step rate, one colour per model, the dashed line the\nPareto front with each of its points named, the vertical line 1 kHz); the numbers: `tradeoff.csv`.\n\n`error` is against the mesh-converged reference run at the point's own time step: what the mesh\nand the model cost at the rate the point runs. `at {} ms` is against the same reference at dt = {} ms:\nthat and the time step's cost together (each problem says what the time step alone costs the\nreference).\n\n",
        today(),
        sweep.fine_dt * 1e3,
        sweep.fine_dt * 1e3
    ));
    for p in PROBLEMS {
        if !points.iter().any(|q| q.problem == p) {
            continue;
        }
        s.push_str(&format!("## {}\n\n![{0}](tradeoff_{0}.svg)\n\n", p.name()));
        s.push_str(&format!("| model | mesh (around×along×through) | nodes | solver | dt (s) | steps/s | error | at {} ms |\n|---|---|---:|---|---:|---:|---:|---:|\n", sweep.fine_dt * 1e3));
        let here: Vec<&Point> = points.iter().filter(|q| q.problem == p).collect();
        let front: Vec<(f64, f64)> = svg::pareto(
            &here
                .iter()
                .map(|q| (q.steps_per_s, q.error))
                .collect::<Vec<_>>(),
        );
        for q in here {
            let on_front = front.contains(&(q.steps_per_s, q.error));
            s.push_str(&format!(
                "| {} | {}×{}×{} | {} | {} | {:e} | {:.0} | {}{:.2e}{} | {:.2e} |\n",
                q.model,
                q.mesh[0],
                q.mesh[1],
                q.mesh[2],
                q.nodes,
                q.solver.name(),
                q.dt,
                q.steps_per_s,
                if on_front { "**" } else { "" },
                q.error,
                if on_front { "**" } else { "" },
                q.error_fine_dt
            ));
        }
        s.push_str("\nBold: on the Pareto front (no faster configuration is more accurate).\n");
        for t in sweep.time_steps.iter().filter(|t| t.problem == p) {
            s.push_str(&format!(
                "The reference itself at dt = {} ms is {:.2e} off its run at {} ms.\n",
                t.dt * 1e3,
                t.error,
                sweep.fine_dt * 1e3
            ));
        }
        s.push('\n');
    }
    s
}

/// A named curve of (x, y) points.
pub type Curve = (String, Vec<(Real, Real)>);

/// Response curves, as the reference design measured them: the static
/// force–indentation curve at a wall node (the mid-length outer node at
/// +x, pushed inward) for each model and several Young's moduli. Linear
/// models give straight lines; non-linear ones curve.
/// The response curves' scene: the 18×12×1 tube of Young's modulus `e`
/// (Pa) under a force `f` (N) on one node (moved to the outer wall at
/// mid-length once built).
fn response_scene(model: &str, e: Real, f: Real) -> String {
    scene_toml(&json!({
        "mesh": {"generate": {
            "kind": "tube-tet", "inner_radius": 0.003, "wall": 0.0006, "length": 0.03,
            "around": 18, "along": 12, "through": 1,
        }},
        "material": {"young_modulus": e, "poisson_ratio": 0.45, "density": 1060.0},
        "model": {"kind": model},
        "fixed": [{"select": {"open_ends": true}}],
        "load": [{"kind": "force", "value": [-f, 0.0, 0.0], "select": {"nodes": [0]}}],
    }))
}

/// The scaling runs' scene: the tube of `cells` under pressure.
fn scaling_scene(model: &str, cells: [usize; 3]) -> String {
    let [around, along, through] = cells;
    scene_toml(&json!({
        "mesh": {"generate": {
            "kind": "tube-tet", "inner_radius": 0.003, "wall": 0.0006, "length": 0.03,
            "around": around, "along": along, "through": through,
        }},
        "material": {"young_modulus": 5.0e5, "poisson_ratio": 0.45, "density": 1060.0},
        "model": {"kind": model},
        "solver": {"dt": 1e-3, "rayleigh_mass": 20.0},
        "fixed": [{"select": {"open_ends": true}}],
        "load": [{"kind": "pressure", "value": 2.0e3, "follow": false}],
    }))
}

pub fn response_curves(models: &[&str], youngs: &[Real], forces: &[Real]) -> Result<Vec<Curve>> {
    use vesselsim::physics::linalg::CgSettings;
    use vesselsim::physics::statics::solve_static;
    let mut out = Vec::new();
    for &model in models {
        for &e in youngs {
            let mut curve = vec![(0.0, 0.0)];
            for &f in forces {
                let text = response_scene(model, e, f);
                let mut sim = scene::build(
                    "response",
                    &text,
                    &vesselsim_io::SceneDir::new(Path::new(".")),
                )?;
                // The outer node at +x, mid-length: move the load there.
                let node = sim
                    .mesh
                    .nodes()
                    .iter()
                    .enumerate()
                    .min_by(|a, b| {
                        let d = |p: &Vec3| (p - Vec3::new(0.0036, 0.0, 0.015)).norm();
                        d(a.1).total_cmp(&d(b.1))
                    })
                    .map(|(i, _)| i)
                    .unwrap_or(0);
                sim.system.loads.clear();
                sim.system.applied[node] = Vec3::new(-f, 0.0, 0.0);
                let mut x = sim.state.x.clone();
                let r = solve_static(
                    &sim.system,
                    &mut x,
                    1e-8,
                    30,
                    CgSettings {
                        max_iterations: 20_000,
                        tolerance: 1e-10,
                    },
                );
                let indent = -(x[node] - sim.mesh.nodes()[node]).x;
                if r.relative_residual.is_finite() && indent.is_finite() {
                    curve.push((indent * 1e3, f));
                }
            }
            out.push((format!("{model}, E = {:.0} kPa", e * 1e-3), curve));
        }
    }
    Ok(out)
}

/// Step time against node count for each model (single thread, CG with the
/// default preconditioner), and the fitted exponent of `time ∝ nodes^p`.
pub fn scaling(models: &[&str], sizes: &[[usize; 3]], steps: u64) -> Result<Vec<(Curve, Real)>> {
    let mut out = Vec::new();
    for &model in models {
        let mut pts = Vec::new();
        for &[around, along, through] in sizes {
            let text = scaling_scene(model, [around, along, through]);
            let mut sim = scene::build(
                "scaling",
                &text,
                &vesselsim_io::SceneDir::new(Path::new(".")),
            )?;
            eprintln!("… scaling {model}: {} nodes", sim.mesh.nodes().len());
            sim.prepare();
            sim.step()
                .map_err(|d| anyhow::anyhow!("scaling {model}: step refused: {d}"))?;
            // The 100k-node tube takes seconds a step for the non-linear
            // models: fewer samples there keep the run within minutes.
            let steps = if sim.mesh.nodes().len() > 50_000 {
                steps.min(5)
            } else {
                steps
            };
            let mut times = vesselsim::batch::step_times();
            for _ in 0..steps {
                let t0 = Instant::now();
                sim.step()
                    .map_err(|d| anyhow::anyhow!("scaling {model}: step refused: {d}"))?;
                times.saturating_record((t0.elapsed().as_nanos() as u64).max(1));
            }
            let median_us = vesselsim::batch::percentiles(&times).p50;
            pts.push((sim.mesh.nodes().len() as Real, median_us));
        }
        // Least squares on the logs.
        let n = pts.len() as Real;
        let (sx, sy) = pts
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p.0.ln(), b + p.1.ln()));
        let (mx, my) = (sx / n, sy / n);
        let (num, den) = pts.iter().fold((0.0, 0.0), |(a, b), p| {
            (
                a + (p.0.ln() - mx) * (p.1.ln() - my),
                b + (p.0.ln() - mx).powi(2),
            )
        });
        let exponent = if den > 0.0 { num / den } else { 0.0 };
        out.push(((model.to_string(), pts), exponent));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A point of the full sweep's kind (reduced models of a fine mesh
    /// twice as fine).
    fn spec(
        problem: Problem,
        model: &str,
        mesh: [usize; 3],
        solver: Solver,
        dt: Real,
    ) -> PointSpec<'_> {
        PointSpec {
            problem,
            model,
            mesh,
            solver,
            dt,
            reduced_refinement: 2,
        }
    }

    #[test]
    fn the_report_is_dated_today_by_the_system_clock() {
        // Against `date -u +%F` (a real clock, not a constant); a run across
        // midnight UTC may see the two differ, so both are read twice.
        let date = || {
            let out = std::process::Command::new("date")
                .args(["-u", "+%F"])
                .output()
                .expect("date runs");
            String::from_utf8(out.stdout).unwrap().trim().to_string()
        };
        let (a, ours, b) = (date(), today(), date());
        assert!(ours == a || ours == b, "{ours} vs {a} / {b}");
    }

    #[test]
    fn errors_fall_with_refinement_and_the_reports_name_every_point() {
        let family = Family {
            problems: PROBLEMS.to_vec(),
            models: vec!["fem-corotational"],
            meshes: vec![[8, 6, 1], [12, 8, 1]],
            solvers: vec![Solver::Direct],
            dts: vec![1e-3],
            // The references' kinds on quadratic elements of the finer
            // grid mesh's own cells (a mid-edge node between every two of
            // its corners: finer than both linear grid meshes), at twice
            // the fine time step: a fortieth of the shipped references'
            // cost, for the same comparison.
            reference: QUICK_REF_MESH,
            reduced_refinement: 2,
            fine_dt: 2.0 * FINE_DT,
        };
        let run = sweep(&family, |_, _| {}).unwrap();
        let points = &run.points;
        assert_eq!(points.len(), 8);
        for p in PROBLEMS {
            let e: Vec<Real> = points
                .iter()
                .filter(|q| q.problem == p)
                .map(|q| q.error)
                .collect();
            // The finer mesh is closer to the reference (Lamé, or the
            // finer-still corotational run): the measure can tell.
            assert!(e[1] < e[0], "{}: errors {e:?}", p.name());
            assert!(e.iter().all(|x| x.is_finite() && *x > 0.0));
        }
        // The reference's own time-step error, for each problem that has
        // a reference run: 1 ms against 0.25 ms is a real, finite
        // difference (implicit Euler damps what the finer step keeps).
        assert_eq!(run.time_steps.len(), 3);
        assert!(run
            .time_steps
            .iter()
            .all(|t| t.dt == 1e-3 && t.error.is_finite() && t.error > 0.0));
        let csv = csv(points);
        assert_eq!(csv.lines().count(), 9);
        let md = markdown(&run, "test");
        assert_eq!(md.matches("The reference itself at dt = 1 ms").count(), 3);
        assert!(md.contains("## felt") && md.matches("| fem-corotational |").count() == 8);
        let plots = plots(points);
        assert_eq!(plots.len(), 4);
        // Every plot has its front, the 1 kHz line, and the front's
        // points named (the finer mesh is on every front: it is the more
        // accurate of the two).
        for (name, s) in &plots {
            let shown = crate::svg::texts(s);
            assert!(s.starts_with("<svg"), "{name}");
            for t in ["Pareto front", "1 kHz", "fem-corotational 12×8×1 direct"] {
                assert!(
                    shown.iter().any(|s| s.contains(t)),
                    "{name}: {t} not in {shown:?}"
                );
            }
        }
    }

    #[test]
    fn every_scene_the_sweep_builds_is_one_the_scene_parser_accepts() {
        // Built as data and serialised: a misspelt key or a misplaced table
        // is refused by the parser (its schema denies unknown fields).
        let solvers = [
            Solver::Cg(1e-8),
            Solver::CgCap(20),
            Solver::Direct,
            Solver::Multigrid(1e-8),
        ];
        for p in PROBLEMS {
            for model in MODELS {
                for solver in solvers {
                    let text = scene_text(PointSpec {
                        problem: p,
                        model,
                        mesh: [12, 8, 1],
                        solver,
                        dt: 1e-3,
                        reduced_refinement: 2,
                    });
                    let parsed = scene::build::parse("sweep", &text);
                    assert!(
                        parsed.is_ok(),
                        "{} {model} {solver:?}: {parsed:?}\n{text}",
                        p.name()
                    );
                }
            }
        }
        // The response curves and the scaling runs take the plain kinds.
        for model in MODELS.map(|m| model_parts(m).0) {
            for text in [
                response_scene(model, 5e5, 0.01),
                scaling_scene(model, [18, 12, 1]),
            ] {
                let parsed = scene::build::parse("sweep", &text);
                assert!(parsed.is_ok(), "{model}: {parsed:?}\n{text}");
            }
        }
    }

    #[test]
    fn family_files_are_read_and_bad_entries_named() {
        let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/sweep_family.toml");
        let f = Family::load(&shipped).unwrap();
        assert_eq!(f.models, vec!["tensor-mass", "fem-corotational"]);
        assert_eq!(
            f.solvers,
            vec![Solver::CgCap(5), Solver::Cg(1e-6), Solver::Direct]
        );
        // The other shipped families name only models the sweep runs.
        let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config");
        let tradeoff = Family::load(&config.join("sweep_tradeoff.toml")).unwrap();
        assert!(tradeoff.models.contains(&"reduced-stvk-p2"));
        let stvk = Family::load(&config.join("sweep_reduced_stvk.toml")).unwrap();
        assert_eq!(stvk.models, vec!["reduced-stvk-p2"]);
        assert_eq!(stvk.problems.len(), 3);
        let bad =
            std::env::temp_dir().join(format!("vesselsim-family-{}.toml", std::process::id()));
        for (text, needle) in [
            ("problems = [\"poke\"]\nmodels = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "problems: \"poke\""),
            ("problems = []\nmodels = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "problems: empty"),
            ("models = [\"jelly\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "\"jelly\""),
            ("models = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"cg:2\"]\ndts = [1e-3]\n", "\"cg:2\""),
            ("models = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"multigrid:0\"]\ndts = [1e-3]\n", "\"multigrid:0\""),
            ("models = [\"fem-linear\"]\nmeshes = [[3, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n", "meshes"),
            ("models = [\"fem-linear\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1.0]\n", "dts: 1"),
        ] {
            std::fs::write(&bad, text).unwrap();
            let e = Family::load(&bad).unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("vesselsim-family"), "{e}");
        }
        // Multigrid as a grid entry: read, and the scene it writes builds
        // with multigrid in use.
        std::fs::write(
            &bad,
            "models = [\"tensor-mass\"]\nmeshes = [[36, 24, 2]]\nsolvers = [\"multigrid:1e-6\"]\ndts = [1e-3]\n",
        )
        .unwrap();
        let f = Family::load(&bad).unwrap();
        assert_eq!(f.solvers, vec![Solver::Multigrid(1e-6)]);
        // Quadratic and reduced models: the scenes they write say so.
        std::fs::write(
            &bad,
            "models = [\"fem-corotational-p2\", \"reduced-p2\"]\nmeshes = [[12, 8, 1]]\nsolvers = [\"direct\"]\ndts = [1e-3]\n",
        )
        .unwrap();
        let f = Family::load(&bad).unwrap();
        assert_eq!(f.models, vec!["fem-corotational-p2", "reduced-p2"]);
        assert_eq!(f.problems, PROBLEMS.to_vec());
        for p in PROBLEMS {
            let p2 = scene::build::parse(
                "p2",
                &scene_text(spec(
                    p,
                    "fem-corotational-p2",
                    [12, 8, 1],
                    Solver::Direct,
                    1e-3,
                )),
            )
            .unwrap();
            assert_eq!(p2.model.kind.name(), "fem-corotational");
            assert!(p2.reduced.is_none() && !p2.model.frozen_matrix);
            let frozen = scene::build::parse(
                "frozen",
                &scene_text(spec(
                    p,
                    "fem-corotational-frozen-p2",
                    [12, 8, 1],
                    Solver::Direct,
                    1e-3,
                )),
            )
            .unwrap();
            assert_eq!(frozen.model.kind.name(), "fem-corotational");
            assert!(frozen.model.frozen_matrix);
            assert!(format!("{:?}", frozen.mesh).contains("order: 2"));
            let r = scene::build::parse(
                "reduced",
                &scene_text(spec(p, "reduced-p2", [12, 8, 1], Solver::Direct, 1e-3)),
            )
            .unwrap();
            assert_eq!(r.model.kind.name(), "fem-linear");
            let fine = format!("{:?}", r.reduced.expect("a [reduced] section").fine);
            assert!(fine.contains("order: 2"), "{fine}");
            assert_eq!(r.tool.is_some(), p == Problem::Felt);
        }
        std::fs::remove_file(&bad).ok();
        let text = scene_text(spec(
            Problem::Indent,
            "tensor-mass",
            [36, 24, 2],
            Solver::Multigrid(1e-6),
            1e-3,
        ));
        let mut sim = scene::build(
            "family",
            &text,
            &vesselsim_io::SceneDir::new(Path::new(".")),
        )
        .unwrap();
        sim.prepare();
        sim.step().unwrap();
        assert_eq!(sim.integrator.solver_stats().preconditioner, "multigrid");
    }
}
