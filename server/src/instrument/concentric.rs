//! Two instruments one inside the other through the same introducer — a
//! guidewire in a catheter — each pushed and turned on its own, the inner
//! sliding in the outer's bore.
//!
//! The coupling is staggered, each seeing the other where the last step
//! left it: the outer steps with the inner's nodes as obstacles inside
//! its bore ([`WireInBore`]), then the inner steps against the outer's
//! bore where it now is ([`Bore`]); each resolves the overlap with its
//! own implicit penalty, so nothing is handed over as a force computed
//! elsewhere. Either step refused, both go back.

use super::bore::{Bore, WireInBore};
use super::deployment::{Deployed, Joints};
use super::implicit_rod::{RodIntegration, RodStepError, RodStepReport, Unloaded};
use super::lumen::Lumen;
use crate::Real;

/// A guidewire in a catheter.
#[derive(Debug, Clone)]
pub struct Concentric {
    pub outer: Deployed,
    pub inner: Deployed,
    bore_radius: Real,
    wire_radius: Real,
}

impl Concentric {
    /// The pair; the inner's section must fit the outer's bore.
    pub fn new(outer: Deployed, inner: Deployed) -> Result<Concentric, String> {
        let bore = 0.5 * outer.spec().section.inner_diameter;
        let wire = 0.5 * inner.spec().section.outer_diameter;
        if !(wire < bore) {
            return Err(format!(
                "the inner instrument's outer diameter {} m does not fit the outer's bore of {} m",
                2.0 * wire,
                2.0 * bore
            ));
        }
        Ok(Concentric {
            outer,
            inner,
            bore_radius: bore,
            wire_radius: wire,
        })
    }

    /// One step of both: the outer, then the inner in its bore.
    pub fn step(
        &mut self,
        outer: Joints,
        inner: Joints,
        params: &RodIntegration,
        lumen: &dyn Lumen,
    ) -> Result<(RodStepReport, RodStepReport), RodStepError> {
        self.outer.set_joints(outer);
        let wire = WireInBore {
            wire: self.inner.rod(),
            clearance: self.bore_radius - self.wire_radius,
        };
        let outer_report = self
            .outer
            .advance(params, lumen, Some(&wire), &mut Unloaded)?;
        self.inner.set_joints(inner);
        let bore = Bore {
            outer: self.outer.rod(),
            radius: self.bore_radius,
        };
        let inner_report = match self
            .inner
            .advance(params, lumen, Some(&bore), &mut Unloaded)
        {
            Ok(r) => r,
            Err(e) => {
                self.outer.undo();
                return Err(e);
            }
        };
        Ok((outer_report, inner_report))
    }

    /// Back to before the last step that stood (the wall's step after it
    /// was refused): both instruments.
    pub fn undo(&mut self) {
        self.outer.undo();
        self.inner.undo();
    }
}
