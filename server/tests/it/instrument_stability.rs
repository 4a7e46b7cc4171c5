//! The instrument's stability grid (`vesselsim::instrument::extremes`):
//! every case stands at its extreme.

use vesselsim::instrument::extremes::{instrument_grid, InstrumentOutcome};

#[test]
fn a_guidewire_stays_stable_at_every_extreme_of_the_grid() {
    // EI over three decades, dt to 5 ms, insertion to 0.2 m/s, μ to 0.5:
    // no step refused, every force finite, the tip in the lumen, for a
    // simulated second each (at the reference 5 cm/s the tip is through the
    // bend by then).
    let cases = instrument_grid(1.0);
    for c in &cases {
        eprintln!("{c:?}");
    }
    for c in &cases {
        assert_eq!(c.outcome, InstrumentOutcome::Stable, "{c:?}");
    }
}
