//! The stability grid (`vesselsim::stability`), run in full at a bounded
//! number of steps: every implicit case stays finite, on every model,
//! element kind and extreme; and the grid does find explicit Euler's
//! limits (it diverges at the large steps), so the test can fail.

use vesselsim::stability::{grid, Outcome};

#[test]
fn implicit_models_stay_finite_over_the_whole_grid() {
    let cases = grid(60, |_, _| {});
    let implicit_failures: Vec<_> = cases
        .iter()
        .filter(|c| {
            c.integrator == "implicit-euler" && matches!(c.outcome, Outcome::Diverged { .. })
        })
        .collect();
    assert!(implicit_failures.is_empty(), "{implicit_failures:#?}");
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
