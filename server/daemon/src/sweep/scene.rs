//! Each sweep point's scene, built as data (a `serde_json` value
//! serialised by the `toml` crate): no scene text is assembled by hand.

use super::problem::*;
use serde_json::{json, Value};
use vesselsim::Real;

/// The sweep's tube generator.
pub(super) fn tube(wall: Real, length: Real, cells: [usize; 3], order: u8) -> Value {
    let [a, l, t] = cells;
    json!({
        "kind": "tube-tet", "inner_radius": 0.003, "wall": wall, "length": length,
        "around": a, "along": l, "through": t, "order": order,
    })
}

/// A scene built as data, as the scene file's TOML: every scene the sweep
/// runs goes through the same parser as a user's.
pub(super) fn scene_toml(scene: &Value) -> String {
    toml::to_string(scene).expect("a scene of tables, numbers and strings is TOML")
}

/// What a sweep point runs: problem, model, grid mesh, solver, time step,
/// and the refinement of a reduced model's fine mesh.
#[derive(Debug, Clone, Copy)]
pub(super) struct PointSpec<'a> {
    pub(super) problem: Problem,
    pub(super) model: &'a str,
    pub(super) mesh: [usize; 3],
    pub(super) solver: Solver,
    pub(super) dt: Real,
    pub(super) reduced_refinement: usize,
}

pub(super) fn scene_text(spec: PointSpec) -> String {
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

/// The response curves' scene: the 18×12×1 tube of Young's modulus `e`
/// (Pa) under a force `f` (N) on one node (moved to the outer wall at
/// mid-length once built).
pub(super) fn response_scene(model: &str, e: Real, f: Real) -> String {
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
pub(super) fn scaling_scene(model: &str, cells: [usize; 3]) -> String {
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
