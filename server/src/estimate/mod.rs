//! How far off a model is, while it runs: the reduced model checked
//! against the fine model it approximates ([`FineShadow`]), off the
//! simulation thread, on a recent state.
//!
//! The check is quasi-static: the fine model is brought to equilibrium
//! under the reduced model's inputs of one step — the tool where the
//! reduced model's tool was, the loads at their scales then, the forces a
//! console or the instruments put on the wall carried to the fine mesh —
//! and its answer is compared with what the reduced model showed and
//! felt at that step. So it measures everything the reduced model gets
//! wrong at rest (the basis, the dent it adds in series, the coarse
//! surface the tool met, the coarse nodes' interpolation) and nothing of
//! its inertia: in a fast transient the two differ by their dynamics too.
//! Why this and not the fine model's residual at `X + Φq` mapped through
//! its compliance: that residual takes the reduced model's own contact
//! forces as given, so it cannot see a felt force that is wrong (the
//! error a surgeon meets); the fine model's own contact finds it
//! (measured: BENCHMARKS.md, *The error estimate*).
//!
//! A model that approximates nothing finer (a full model on its own mesh)
//! has no estimate, and says so ([`EstimateStatus::None`]).

mod input;
mod shadow;
mod tally;

pub use input::EstimateInput;
pub use shadow::FineShadow;
pub use tally::{BatchEstimate, EstimateReport};

use crate::Real;
use serde::Serialize;

/// One check of a reduced model against its fine model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ErrorEstimate {
    /// The step whose state and inputs were checked.
    pub tick: u64,
    #[serde(rename = "sim_time_s")]
    pub sim_time: Real,
    /// The largest distance between a shown (coarse) node and the fine
    /// model's answer there (m), and that over the larger of the fine
    /// answer's largest displacement and itself (at most 1).
    #[serde(rename = "displacement_m")]
    pub displacement: Real,
    pub displacement_relative: Real,
    /// The tool's felt force along the contact's normal against the fine
    /// model's (N, reduced minus fine), and its size over the larger of
    /// the two forces; none without a tool or when neither touches.
    #[serde(rename = "force_n")]
    pub force: Option<Real>,
    pub force_relative: Option<Real>,
    /// The fine model's force on the tool (N) along the same normal.
    #[serde(rename = "fine_force_n")]
    pub fine_force: Option<Real>,
}

/// What a run or a server can say about its model's error.
#[derive(Debug, Clone, PartialEq)]
pub enum EstimateStatus {
    /// The model approximates nothing finer, so nothing checks it: why.
    None(String),
    /// Its fine model is still being built, or no step has been checked.
    Pending,
    Ready(ErrorEstimate),
    /// The last check failed (the fine model's step was refused): why.
    Failed(String),
}

impl ErrorEstimate {
    /// Its numbers (for a report's `finite`).
    pub fn numbers(&self) -> impl Iterator<Item = Real> {
        [self.sim_time, self.displacement, self.displacement_relative]
            .into_iter()
            .chain(self.force)
            .chain(self.force_relative)
            .chain(self.fine_force)
    }
}

/// What the check measures, said wherever it is reported.
pub const FINE_STATIC: &str = "the reduced model against its fine model brought to equilibrium under the same step's tool pose, loads and forces: quasi-static (the reduced model's inertia is not in it); displacement on the shown nodes, force along the contact normal";

/// What a full model says of its own error.
pub const NO_ESTIMATE: &str = "this model approximates no finer model, so it has no error estimate (only [reduced] scenes are checked against their fine model)";
