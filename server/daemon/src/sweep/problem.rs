//! The sweep's problems and grid: the four vessel problems, their loads
//! and probes, the models, meshes and solvers a family spans.

use super::run::*;
use anyhow::{Context, Result};
use serde_json::{json, Value};
use std::path::Path;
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
    pub(super) fn duration(self) -> Real {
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
    pub(super) fn name(self) -> String {
        match self {
            Solver::Cg(t) => format!("cg tol {t:e}"),
            Solver::CgCap(n) => format!("cg {n} it"),
            Solver::Direct => "direct".into(),
            Solver::Multigrid(t) => format!("cg+multigrid tol {t:e}"),
        }
    }
    /// Its entries of the scene's `[solver]`.
    pub(super) fn table(self) -> Value {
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
pub(super) struct FamilyFile {
    pub(super) problems: Option<Vec<String>>,
    pub(super) models: Vec<String>,
    pub(super) meshes: Vec<[usize; 3]>,
    pub(super) solvers: Vec<String>,
    pub(super) dts: Vec<Real>,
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
pub(super) const REF_MESH: [usize; 3] = [30, 20, 2];

/// The quick run's reference mesh (P2): finer than its grid mesh each way.
pub const QUICK_REF_MESH: [usize; 3] = [12, 8, 1];

/// The reference run's model for problem `p`: quadratic corotational FEM,
/// except on the drag, where linear corotational tetrahedra stay: the
/// drag's 0.1 N spread evenly over the free rim's nodes puts a P2 rim's
/// corner nodes under point forces that invert its elements within
/// 60 steps (measured on 24×16×2: step 56), a load that is consistent
/// for linear tetrahedra only.
pub(super) fn reference_model(_p: Problem) -> &'static str {
    "fem-corotational-p2"
}

/// A sweep model's engine model kind, element order, whether it is the
/// reduced model of a finer P2 mesh, and whether its implicit matrix is
/// the frozen rest stiffness (`fem-corotational-frozen`).
pub(super) fn model_parts(model: &str) -> (&str, u8, bool, bool) {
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
pub(super) fn cells(p: Problem, mesh: [usize; 3]) -> [usize; 3] {
    match p {
        Problem::Pressure => [mesh[0], (mesh[1] as f64 * 1.25) as usize, 2 * mesh[2]],
        _ => mesh,
    }
}

/// The reference tube's outer radius (m): 3 mm lumen, 0.6 mm wall.
pub(super) const OUTER: Real = 0.0036;

/// The indent's bell radius (m).
pub(super) const INDENT_RADIUS: Real = 0.0012;

/// The indent's and the drag's total force (N).
pub(super) const INDENT_FORCE: Real = 0.05;

pub(super) const DRAG_FORCE: Real = 0.02;

/// The indent's peak traction (Pa): `3 F / (π R²)` puts [`INDENT_FORCE`]
/// on a flat wall (the bell carries `π R² / 3` of its peak).
pub(super) fn indent_peak() -> Real {
    3.0 * INDENT_FORCE / (std::f64::consts::PI * INDENT_RADIUS * INDENT_RADIUS)
}

/// The drag's shear (Pa): [`DRAG_FORCE`] over the rim's annulus.
pub(super) fn drag_shear() -> Real {
    DRAG_FORCE / (std::f64::consts::PI * (OUTER * OUTER - 0.003 * 0.003))
}

/// The largest fine model the sweep reduces: its offline stage stays
/// within a few minutes here (17.6k P2 nodes with the tool's residual:
/// 167 s).
pub(super) const MAX_FINE_NODES: usize = 40_000;

/// The fine model's node count when `model` is `reduced-p2` and that is
/// more than [`MAX_FINE_NODES`].
pub(super) fn too_fine_to_reduce(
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
pub(super) fn felt_tool_at(t: Real) -> [Real; 3] {
    let s = (t / 0.04).clamp(0.0, 1.0);
    let ease = s * s * (3.0 - 2.0 * s);
    [0.002 + 0.0003 * ease, 0.0, 0.015]
}

/// The points (rest positions, m) whose mean displacement the history
/// follows: fixed in space, so every mesh is read at the same place
/// (through its shape functions), not at whichever nodes it happens to
/// have near it.
pub(super) fn probe_points(p: Problem) -> Vec<Vec3> {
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
