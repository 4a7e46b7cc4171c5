//! The stability grid: every model on both element kinds, with both
//! integrators, pushed to the extremes one axis at a time around the
//! reference tube (468-node tetrahedral / 252-node membrane, ends clamped,
//! 2 kPa in the lumen and a 50 mN push at mid-wall):
//!
//! - time step 1e-5 … 0.1 s;
//! - Young's modulus 1e3 … 1e9 Pa;
//! - Poisson's ratio 0 … 0.499;
//! - a 50 N push on one node, enough to turn elements inside out;
//! - a 0.2 mm tool at the stiffest contact a scene allows, driven through
//!   the wall at 0.5 m/s.
//!
//! Membranes carry discrete-shell bending here (a point load on a bare
//! membrane node is a mechanism: no first-order stiffness).
//!
//! Each case runs a fixed number of steps and is judged **stable** when the
//! state stays finite and bounded (no node beyond the tube's length, 30 mm,
//! from its rest place; no node faster than 10 m/s at the end), **bounded
//! but wrong** when finite yet beyond those bounds, or **diverged** when it
//! went non-finite. `vesseld stability` writes the table
//! (`docs/stability.md`); the tests assert that every implicit case stays
//! finite and that the grid does find where explicit Euler fails.

use crate::guard::Divergence;
use crate::scene::{build, NoFiles};
use crate::Real;

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outcome {
    Stable,
    /// Finite but beyond the bounds.
    Unbounded,
    /// The guard refused step `step` (the one check every driver of the
    /// engine runs: non-finite, too fast, inverted, failed solve,
    /// implausible contact); the case stops there.
    Refused {
        step: u64,
        why: Divergence,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    pub model: &'static str,
    pub element: &'static str,
    pub integrator: &'static str,
    /// Which axis was pushed and to what.
    pub axis: &'static str,
    pub value: String,
    pub outcome: Outcome,
    pub max_displacement_m: Real,
    /// Largest node speed at the end (m/s).
    pub final_speed_m_s: Real,
}

pub const MODELS: [&str; 5] = [
    "tensor-mass",
    "tensor-mass-stvk",
    "fem-linear",
    "fem-corotational",
    "mass-spring",
];
pub const INTEGRATORS: [&str; 2] = ["implicit-euler", "explicit-euler"];
/// The reduced model's row (issue 16): linear FEM on the reference tube
/// refined to 36×24×2 (2 700 nodes), reduced to 16 modes plus its loads'
/// static shapes, shown on the reference tube.
pub const REDUCED: &str = "reduced";
/// The viscoelastic wall's rows (issue 17): linear and corotational FEM
/// with a two-term Prony series, one term fast (10 ms) and one slow (1 s),
/// half the modulus relaxing.
pub const VISCOELASTIC: &str = "fem-linear-viscoelastic";
pub const VISCOELASTIC_COROTATIONAL: &str = "fem-corotational-viscoelastic";
const PRONY: &str = "prony = [{ fraction = 0.3, tau = 0.01 }, { fraction = 0.2, tau = 1.0 }]";
const REDUCED_SECTION: &str = "[reduced]\nmodes = 16\n[reduced.fine]\ngenerate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 36, along = 24, through = 2 }\n";
pub const DTS: [Real; 5] = [1e-5, 1e-4, 1e-3, 1e-2, 0.1];
pub const YOUNGS: [Real; 4] = [1e3, 1e5, 1e7, 1e9];
pub const POISSONS: [Real; 5] = [0.0, 0.3, 0.45, 0.49, 0.499];

/// The default load of every case but the pressure rows: 2 kPa on every
/// boundary face, dead.
const BASE_LOAD: &str = "[[load]]\nkind = \"pressure\"\nvalue = 2.0e3\nfollow = false\n";

#[allow(clippy::too_many_arguments)]
fn scene(
    element: &str,
    model: &str,
    integrator: &str,
    dt: Real,
    e: Real,
    nu: Real,
    load: &str,
    extra: &str,
) -> String {
    let mesh = match element {
        "tetrahedron" => "generate = { kind = \"tube-tet\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 18, along = 12, through = 1 }",
        _ => "generate = { kind = \"tube-tri\", inner_radius = 0.003, wall = 0.0006, length = 0.03, around = 12, along = 20 }",
    };
    // Membranes carry shell bending: without it a point load on a node of
    // the faceted tube meets no first-order stiffness (a mechanism).
    let bending = element == "triangle";
    let (model, reduced) = if model == REDUCED {
        ("fem-linear", REDUCED_SECTION)
    } else {
        (model, "")
    };
    let (model, prony) = match model {
        VISCOELASTIC => ("fem-linear", PRONY),
        VISCOELASTIC_COROTATIONAL => ("fem-corotational", PRONY),
        _ => (model, ""),
    };
    format!(
        r#"
[mesh]
{mesh}

[material]
young_modulus = {e:e}
poisson_ratio = {nu}
density = 1060.0
thickness = 0.0006
{prony}

[model]
kind = "{model}"
bending = {bending}

[solver]
integrator = "{integrator}"
tolerance = 1e-6
max_iterations = 300
dt = {dt:e}
rayleigh_mass = 20.0

[[fixed]]
select = {{ open_ends = true }}

{load}
{extra}
{reduced}
"#
    )
}

/// The push at mid-wall: a force on the nodes near (3.3 mm, 0, 15 mm).
fn push(newtons: Real) -> String {
    format!(
        "[[load]]\nkind = \"force\"\nvalue = [{newtons:e}, 0.0, 0.0]\nselect = {{ sphere = {{ center = [0.0033, 0.0, 0.015], radius = 0.0008 }} }}\n"
    )
}

/// The physiological rows: lumen pressures (Pa) from none through
/// systolic (16 kPa = 120 mmHg) to severe hypertension and beyond (40 kPa
/// = 300 mmHg).
pub const PRESSURES: [Real; 6] = [0.0, 2e3, 8e3, 16e3, 24e3, 40e3];
/// The load options of a pressure: as shipped (no `follow`: the model
/// kind's default), following, dead.
pub const PRESSURE_OPTIONS: [(&str, Option<bool>); 3] = [
    ("default", None),
    ("follow", Some(true)),
    ("dead", Some(false)),
];
pub const PRESSURE_AXIS: &str = "lumen pressure";
/// Simulated time of a pressure case (s): the wall settles in ~0.1 s at
/// the grid's damping, and an unstable load has long grown by then.
pub const PRESSURE_DURATION_S: Real = 0.3;

/// A pressure `p` on the lumen: the inner faces of the solid tube, every
/// face of the membrane (wound towards the lumen).
fn lumen_pressure(element: &str, p: Real, follow: Option<bool>) -> String {
    let select = match element {
        "tetrahedron" => "select = { cylinder = { point = [0.0, 0.0, 0.0], axis = [0.0, 0.0, 1.0], r_min = 0.0, r_max = 0.00301 } }\n",
        _ => "",
    };
    let follow = match follow {
        None => String::new(),
        Some(f) => format!("follow = {f}\n"),
    };
    format!("[[load]]\nkind = \"pressure\"\nvalue = {p:e}\n{follow}{select}")
}

fn tool() -> String {
    format!(
        "[tool]\nshape = \"sphere\"\nradius = 0.0002\nstiffness = {:e}\n",
        crate::scene::config::MAX_CONTACT_STIFFNESS
    )
}

/// Runs one case for `steps` steps (the tool, when there is one, moves out
/// from the axis through the wall at 0.5 m/s).
fn run(text: &str, steps: u64, with_tool: bool) -> (Outcome, Real, Real) {
    let mut sim = match build("stability", text, &NoFiles) {
        Ok(s) => s,
        Err(e) => panic!("stability grid scene does not build: {e}"),
    };
    let mut max_d: Real = 0.0;
    for k in 0..steps {
        if with_tool {
            let x = (0.5 * sim.time).min(0.006);
            sim.set_tool_pose([x, 0.0, 0.015], [1.0, 0.0, 0.0, 0.0]);
        }
        if let Err(why) = sim.step() {
            return (
                Outcome::Refused { step: k + 1, why },
                max_d.max(sim.max_displacement()),
                sim.max_speed(),
            );
        }
        max_d = max_d.max(sim.max_displacement());
    }
    let speed = sim.max_speed();
    let bounded = max_d < 0.03 && speed < 10.0;
    (
        if bounded {
            Outcome::Stable
        } else {
            Outcome::Unbounded
        },
        max_d,
        speed,
    )
}

/// One case to run: element, model, integrator, axis, value, scene text,
/// dt, whether the tool moves.
type Spec = (
    &'static str,
    &'static str,
    &'static str,
    &'static str,
    String,
    String,
    Real,
    bool,
);

/// The whole grid; `steps` per case (and at least 0.02 s of simulated time
/// for the tool cases, so the tool does reach and cross the wall, and
/// `pressure_s` of simulated time for the lumen pressure rows:
/// [`PRESSURE_DURATION_S`] in the published table).
pub fn grid(steps: u64, pressure_s: Real, mut progress: impl FnMut(usize, usize)) -> Vec<Case> {
    let mut specs: Vec<Spec> = Vec::new();
    let mut combos: Vec<(&'static str, &'static str, &'static str)> = Vec::new();
    for element in ["tetrahedron", "triangle"] {
        for model in MODELS {
            for integrator in INTEGRATORS {
                combos.push((element, model, integrator));
            }
        }
    }
    // The reduced model ([`REDUCED`]) has one integrator and a solid wall.
    combos.push(("tetrahedron", REDUCED, "implicit-euler"));
    // The viscoelastic wall ([`VISCOELASTIC`]) on both elements and both
    // integrators.
    for element in ["tetrahedron", "triangle"] {
        for model in [VISCOELASTIC, VISCOELASTIC_COROTATIONAL] {
            for integrator in INTEGRATORS {
                combos.push((element, model, integrator));
            }
        }
    }
    for (element, model, integrator) in combos {
        let base = |dt: Real, e: Real, nu: Real, extra: &str| {
            scene(element, model, integrator, dt, e, nu, BASE_LOAD, extra)
        };
        for dt in DTS {
            specs.push((
                element,
                model,
                integrator,
                "dt (s)",
                format!("{dt:e}"),
                base(dt, 5e5, 0.45, &push(0.05)),
                dt,
                false,
            ));
        }
        for e in YOUNGS {
            specs.push((
                element,
                model,
                integrator,
                "E (Pa)",
                format!("{e:e}"),
                base(1e-3, e, 0.45, &push(0.05)),
                1e-3,
                false,
            ));
        }
        for nu in POISSONS {
            specs.push((
                element,
                model,
                integrator,
                "ν",
                format!("{nu}"),
                base(1e-3, 5e5, nu, &push(0.05)),
                1e-3,
                false,
            ));
        }
        specs.push((
            element,
            model,
            integrator,
            "load",
            "50 N on one spot".into(),
            base(1e-3, 5e5, 0.45, &push(50.0)),
            1e-3,
            false,
        ));
        specs.push((
            element,
            model,
            integrator,
            "load",
            "tool through the wall at 0.5 m/s".into(),
            base(1e-3, 5e5, 0.45, &tool()),
            1e-3,
            true,
        ));
        if integrator != "implicit-euler" {
            // Explicit Euler fails at dt = 1 ms already (the dt
            // rows): the physiological rows are for the real-time
            // integrator.
            continue;
        }
        for p in PRESSURES {
            for (option, follow) in PRESSURE_OPTIONS {
                if model == REDUCED && follow == Some(true) {
                    // Its loads are dead loads at rest: a
                    // following pressure is refused at build.
                    continue;
                }
                specs.push((
                    element,
                    model,
                    integrator,
                    PRESSURE_AXIS,
                    format!("{:.0} kPa, {option}", p * 1e-3),
                    scene(
                        element,
                        model,
                        integrator,
                        1e-3,
                        5e5,
                        0.45,
                        &lumen_pressure(element, p, follow),
                        "",
                    ),
                    1e-3,
                    false,
                ));
            }
        }
    }
    let total = specs.len();
    specs
        .into_iter()
        .enumerate()
        .map(
            |(i, (element, model, integrator, axis, value, text, dt, with_tool))| {
                progress(i, total);
                let n = if with_tool {
                    steps.max((0.02 / dt).ceil() as u64)
                } else if axis == PRESSURE_AXIS {
                    steps.max((pressure_s / dt).ceil() as u64)
                } else {
                    steps
                };
                let (outcome, max_displacement_m, final_speed_m_s) = run(&text, n, with_tool);
                Case {
                    model,
                    element,
                    integrator,
                    axis,
                    value,
                    outcome,
                    max_displacement_m,
                    final_speed_m_s,
                }
            },
        )
        .collect()
}

/// The Markdown report of a grid, dated `date`.
pub fn report(cases: &[Case], steps: u64, date: &str) -> String {
    let mut s = String::new();
    s.push_str("# Stability at the extremes\n\n");
    s.push_str(&format!(
        "Generated on {date} by `vesseld stability --steps {steps} --out docs/stability.md` (see\n\
         `server/src/stability.rs` for the cases). Each case: the reference tube (468-node solid,\n\
         252-node membrane with bending; ends clamped, 2 kPa dead-load pressure on every boundary\n\
         face, a 50 mN push at mid-wall unless the row says otherwise), one parameter pushed to an\n\
         extreme, {steps} steps. The *lumen pressure* rows (implicit Euler) instead load only the\n\
         lumen, at 0 to 40 kPa (120 mmHg is 16 kPa), with the pressure as shipped (`default`: no\n\
         `follow` given, which is a dead load on the linear models and a following one on the\n\
         others), following (`follow`) or dead (`dead`), for {PRESSURE_DURATION_S} s of simulated time.\n\
         Every step is judged by the guard that every driver of the engine runs (`vesseld run`,\n\
         `sweep`, this grid, the server). **ok**: every step kept, and bounded (no node more than\n\
         30 mm from rest, none faster than 10 m/s at the end); **unbounded**: every step kept but\n\
         beyond that, with the largest displacement and the final speed; **refused@k (why)**: the\n\
         guard refused step k — a non-finite value, a node faster than 10 m/s, an inverted\n\
         tetrahedron, a failed linear solve or an implausible contact — and the case stopped there\n\
         (in the server that step is rolled back and reported as FAULT).\n\n"
    ));
    for element in ["tetrahedron", "triangle"] {
        for integrator in INTEGRATORS {
            s.push_str(&format!("## {element} meshes, {integrator}\n\n"));
            // The models this element and integrator ran, in the grid's
            // order (the reduced model: tetrahedra, implicit Euler).
            let mut models: Vec<&str> = Vec::new();
            for c in cases
                .iter()
                .filter(|c| c.element == element && c.integrator == integrator)
            {
                if !models.contains(&c.model) {
                    models.push(c.model);
                }
            }
            s.push_str("| axis | value |");
            for m in &models {
                s.push_str(&format!(" {m} |"));
            }
            s.push_str("\n|---|---|");
            for _ in &models {
                s.push_str("---|");
            }
            s.push('\n');
            let rows: Vec<(&str, &str)> = {
                let mut r: Vec<(&str, &str)> = Vec::new();
                for c in cases
                    .iter()
                    .filter(|c| c.element == element && c.integrator == integrator)
                {
                    if !r.iter().any(|(a, v)| *a == c.axis && *v == c.value) {
                        r.push((c.axis, &c.value));
                    }
                }
                r
            };
            for (axis, value) in rows {
                s.push_str(&format!("| {axis} | {value} |"));
                for &m in &models {
                    let cell = cases
                        .iter()
                        .find(|c| {
                            c.element == element
                                && c.integrator == integrator
                                && c.model == m
                                && c.axis == axis
                                && c.value == value
                        })
                        .map(|c| match c.outcome {
                            Outcome::Stable => "ok".to_string(),
                            Outcome::Unbounded => format!(
                                "unbounded ({:.1e} m, {:.1e} m/s)",
                                c.max_displacement_m, c.final_speed_m_s
                            ),
                            Outcome::Refused { step, why } => {
                                format!("refused@{step} ({})", why.short())
                            }
                        })
                        // Not a case of this model (a following pressure
                        // on the reduced one is refused at build).
                        .unwrap_or_else(|| "—".into());
                    s.push_str(&format!(" {cell} |"));
                }
                s.push('\n');
            }
            s.push('\n');
        }
    }
    s.push_str("## Summary\n\n");
    for integrator in INTEGRATORS {
        let all: Vec<&Case> = cases
            .iter()
            .filter(|c| c.integrator == integrator)
            .collect();
        let kept = all
            .iter()
            .filter(|c| !matches!(c.outcome, Outcome::Refused { .. }))
            .count();
        let ok = all.iter().filter(|c| c.outcome == Outcome::Stable).count();
        s.push_str(&format!(
            "- {integrator}: {kept} of {} cases had every step kept, {ok} of them bounded.\n",
            all.len()
        ));
    }
    let pressure: Vec<&Case> = cases.iter().filter(|c| c.axis == PRESSURE_AXIS).collect();
    let shipped_ok = pressure
        .iter()
        .filter(|c| c.value.ends_with("default") && c.outcome == Outcome::Stable)
        .count();
    let shipped = pressure
        .iter()
        .filter(|c| c.value.ends_with("default"))
        .count();
    s.push_str(&format!(
        "- lumen pressure 0–40 kPa as shipped (pressure `default`): {shipped_ok} of {shipped} cases ok.\n"
    ));
    s.push_str(
        "\nReading the table. Implicit Euler never produces a non-finite value on the grid (a test\n\
         asserts it): where a case is refused, the model has left its range and the guard stops it\n\
         before anything overflows. 50 N on one spot drives the wall past 10 m/s in the first step.\n\
         A *following*\n\
         pressure on a linear model (tensor-mass, linear FEM) is refused from ordinary pressures up:\n\
         the load turns with every wrinkle of the wall while the model lacks the geometric stiffness\n\
         of the wall's tension that holds it physically, so the wrinkles grow without bound; that is\n\
         why a pressure on a linear model is a dead load unless `follow = true` is asked for (and\n\
         the build warns then). On the non-linear models (StVK, corotational, mass-spring) the\n\
         following pressure is their default; StVK and corotational FEM hold it without a\n\
         load-stiffness term over the whole range, 0–40 kPa, on both element kinds. Mass-spring on\n\
         the one-layer solid tube has no stiffness against a change of volume and inverts elements\n\
         from 24 kPa (180 mmHg), followed or dead: past ordinary pressures it is out of its range\n\
         there, and the guard says so. At E = 1 kPa the 2 kPa pressure is twice the\n\
         modulus. Explicit Euler is conditionally stable: it survives only the smallest steps (and\n\
         fails faster for stiffer or less compressible material, as its limit ~2/ω_max says); it is\n\
         kept for comparison, never for the real-time loop. The tool driven through the wall at\n\
         0.5 m/s at the stiffest allowed contact stays bounded with implicit Euler on every model\n\
         but mass-spring on the solid tube, whose elements invert under the tip.\n",
    );
    s
}

/// The implicit cases where the integrator itself broke down — a value
/// that became non-finite or a linear solve that failed — as opposed to a
/// model leaving its range (too fast, inverted), which the guard refuses
/// before anything overflows.
pub fn implicit_breakdowns(cases: &[Case]) -> Vec<&Case> {
    cases
        .iter()
        .filter(|c| {
            c.integrator == "implicit-euler"
                && matches!(
                    c.outcome,
                    Outcome::Refused {
                        why: Divergence::NonFinite { .. }
                            | Divergence::Solver { .. }
                            | Divergence::NonFiniteContact,
                        ..
                    }
                )
        })
        .collect()
}
