//! The stability grid (`vesselsim::stability`), run in full at a bounded
//! number of steps, each step judged by the engine's one guard:
//! - implicit Euler never breaks down (no value becomes non-finite, no
//!   linear solve fails) on any model, element kind or extreme;
//! - at lumen pressures up to 16 kPa with the pressure as shipped, every
//!   model on both element kinds keeps every step and stays bounded, and
//!   up to 40 kPa nothing grows without bound;
//! - the viscoelastic walls (a Prony series on linear and corotational
//!   FEM) are in every row as the elastic models are;
//! - the grid does find explicit Euler's limits (it is refused at the
//!   large steps), and the following pressure on a linear model that the
//!   build warns about, so the test can fail.

use vesselsim::guard::Divergence;
use vesselsim::stability::{grid, implicit_breakdowns, Case, Outcome, PRESSURE_AXIS};

/// The lumen pressure rows' simulated time here: 150 steps at 1 ms. The
/// published table runs them for 0.3 s, and every step it refused there
/// came by step 94 (`docs/stability.md`: the latest, a corotational wall
/// inverting at 40 kPa); the wall settles in about 0.1 s.
const PRESSURE_S: f64 = 0.15;

#[test]
fn implicit_models_never_break_down_and_shipped_pressures_are_stable() {
    let cases = grid(60, PRESSURE_S, |_, _| {});
    let broken = implicit_breakdowns(&cases);
    assert!(broken.is_empty(), "{broken:#?}");
    let shipped: Vec<_> = cases
        .iter()
        .filter(|c| c.axis == PRESSURE_AXIS && c.value.ends_with("default"))
        .collect();
    assert_eq!(
        shipped.len(),
        2 * 5 * 6 + 6 + 2 * 2 * 6,
        "every element, model and pressure, the reduced model's and the viscoelastic wall's"
    );
    // Up to 16 kPa (120 mmHg, an ordinary systolic pressure) every model
    // as shipped keeps every step and stays bounded. Above, up to 40 kPa,
    // a step may be refused only because an element inverted (the model
    // leaving its range: measured for mass-spring on the one-layer solid
    // tube from 24 kPa), never because anything grew without bound.
    let ordinary = |c: &&&Case| {
        let kpa: f64 = c.value.split(' ').next().unwrap().parse().unwrap();
        kpa <= 16.0
    };
    let unstable: Vec<_> = shipped
        .iter()
        .filter(ordinary)
        .filter(|c| c.outcome != Outcome::Stable)
        .collect();
    assert!(unstable.is_empty(), "{unstable:#?}");
    let blown: Vec<_> = shipped
        .iter()
        .filter(|c| {
            !matches!(
                c.outcome,
                Outcome::Stable
                    | Outcome::Refused {
                        why: Divergence::Inverted { .. },
                        ..
                    }
            )
        })
        .collect();
    assert!(blown.is_empty(), "{blown:#?}");
    // The following pressure on a linear model, which the build warns
    // about, is what the grid must catch: refused at 16 kPa.
    let follow_linear: Vec<_> = cases
        .iter()
        .filter(|c| {
            c.axis == PRESSURE_AXIS
                && c.value == "16 kPa, follow"
                && (c.model == "tensor-mass" || c.model == "fem-linear")
        })
        .collect();
    assert_eq!(follow_linear.len(), 4);
    assert!(
        follow_linear
            .iter()
            .all(|c| matches!(c.outcome, Outcome::Refused { .. })),
        "{follow_linear:#?}"
    );
    let explicit_large_dt = cases
        .iter()
        .filter(|c| c.integrator == "explicit-euler" && c.axis == "dt (s)" && c.value == "1e-1");
    assert!(
        explicit_large_dt.clone().count() == 14
            && explicit_large_dt
                .clone()
                .all(|c| c.outcome != Outcome::Stable),
        "explicit Euler at dt = 0.1 s should fail: {:#?}",
        explicit_large_dt.collect::<Vec<_>>()
    );
}
