//! Two instruments one inside the other through the same introducer — a
//! guidewire in a catheter — each pushed and turned on its own, the inner
//! sliding in the outer's bore.
//!
//! The coupling is staggered: the outer steps first under the reaction
//! the inner put on its bore at the last step (kept at the outer's
//! material points, so it stays put while the outer's nodes are added or
//! removed at the entry), then the inner steps against the outer's bore
//! where it now is, and its bore contact's forces, reversed, become the
//! outer's reaction for the next step (with the torque of friction at the
//! bore's wall). A catheter is stiffer sideways than the bore's penalty
//! (EI/l³ ≈ 1.2·10⁵ N/m for a 5 F polymer catheter in 2 mm elements,
//! against 10⁴), so the lagged reaction moves it less than the
//! penetration that made it and the exchange settles; the test shows it
//! on that pair. A bore penalty near the catheter's own stiffness would
//! not be safe this way. Either step refused, both go back.

use nalgebra::Vector6;

use super::bore::Bore;
use super::deployment::{Deployed, Joints};
use super::implicit_rod::{DeadLoad, RodIntegration, RodStepError, RodStepReport, Unloaded};
use super::lumen::Lumen;
use crate::{Real, Vec3};

/// A force and torque on the outer instrument at a material point.
#[derive(Debug, Clone, Copy)]
struct Reaction {
    /// Arc length from the outer's proximal end (m).
    arc: Real,
    force: Vec3,
    torque: Vec3,
}

/// A guidewire in a catheter.
#[derive(Debug, Clone)]
pub struct Concentric {
    pub outer: Deployed,
    pub inner: Deployed,
    bore_radius: Real,
    reactions: Vec<Reaction>,
    outer_load: DeadLoad,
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
            reactions: Vec::new(),
            outer_load: DeadLoad::new(Vec::new()),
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
        self.load_outer();
        let outer_report = self
            .outer
            .advance(params, lumen, None, &mut self.outer_load)?;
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
        self.keep_reactions();
        Ok((outer_report, inner_report))
    }

    /// The kept reactions onto the outer's current nodes, split linearly
    /// between the two nodes of the element each falls in.
    fn load_outer(&mut self) {
        let rod = self.outer.rod();
        let loads = &mut self.outer_load.loads;
        loads.clear();
        loads.resize(rod.nodes(), Vector6::zeros());
        for r in &self.reactions {
            let Some(e) = (0..rod.nodes() - 1).find(|&e| rod.arc(e + 1) >= r.arc) else {
                continue;
            };
            let t = ((r.arc - rod.arc(e)) / (rod.arc(e + 1) - rod.arc(e))).clamp(0.0, 1.0);
            for (node, w) in [(e, 1.0 - t), (e + 1, t)] {
                let mut l = Vector6::zeros();
                l.fixed_rows_mut::<3>(0).copy_from(&(r.force * w));
                l.fixed_rows_mut::<3>(3).copy_from(&(r.torque * w));
                loads[node] += l;
            }
        }
    }

    /// The inner's bore forces, reversed, at the outer's material points.
    fn keep_reactions(&mut self) {
        self.reactions.clear();
        let bore = Bore {
            outer: self.outer.rod(),
            radius: self.bore_radius,
        };
        let inner = self.inner.rod();
        let forces = self.inner.bore_contact().forces();
        for (i, f) in forces.iter().enumerate().take(inner.nodes()) {
            if f.norm_squared() == 0.0 {
                continue;
            }
            let p = inner.positions()[i];
            let Some(on) = bore.nearest(&p) else { continue };
            let rod = self.outer.rod();
            let arc =
                rod.arc(on.segment) + (rod.arc(on.segment + 1) - rod.arc(on.segment)) * on.along;
            // Where the wire touches the bore's wall, from the centreline.
            let out = (p - on.point)
                .try_normalize(0.0)
                .unwrap_or_else(Vec3::zeros);
            let lever = out * self.bore_radius;
            self.reactions.push(Reaction {
                arc,
                force: -f,
                torque: lever.cross(&(-f)),
            });
        }
    }
}
