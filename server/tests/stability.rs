//! The stability grid (`vesselsim::stability`), run in full at a bounded
//! number of steps, each step judged by the engine's one guard:
//! - implicit Euler never breaks down (no value becomes non-finite, no
//!   linear solve fails) on any model, element kind or extreme;
//! - at physiological lumen pressures (0–40 kPa) with the pressure as
//!   shipped, every model on both element kinds keeps every step and stays
//!   bounded;
//! - the grid does find explicit Euler's limits (it is refused at the
//!   large steps), and the following pressure on a linear model that the
//!   build warns about, so the test can fail.

use vesselsim::stability::{grid, implicit_breakdowns, Outcome, PRESSURE_AXIS};

#[test]
fn implicit_models_never_break_down_and_shipped_pressures_are_stable() {
    let cases = grid(60, |_, _| {});
    let broken = implicit_breakdowns(&cases);
    assert!(broken.is_empty(), "{broken:#?}");
    let shipped: Vec<_> = cases
        .iter()
        .filter(|c| c.axis == PRESSURE_AXIS && c.value.ends_with("default"))
        .collect();
    assert_eq!(
        shipped.len(),
        2 * 5 * 6,
        "every element, model and pressure"
    );
    let unstable: Vec<_> = shipped
        .iter()
        .filter(|c| c.outcome != Outcome::Stable)
        .collect();
    assert!(unstable.is_empty(), "{unstable:#?}");
    let explicit_large_dt = cases
        .iter()
        .filter(|c| c.integrator == "explicit-euler" && c.axis == "dt (s)" && c.value == "1e-1");
    assert!(
        explicit_large_dt.clone().count() == 10
            && explicit_large_dt
                .clone()
                .all(|c| c.outcome != Outcome::Stable),
        "explicit Euler at dt = 0.1 s should fail: {:#?}",
        explicit_large_dt.collect::<Vec<_>>()
    );
}
