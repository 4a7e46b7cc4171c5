//! An instrument deployed through an introducer: only the part past the
//! entry is simulated, the proximal node held at the entry and turned
//! about its axis, and the discretisation follows the insertion. Pushing
//! in lengthens the first element (its rest length grows, and its push
//! moves the wire on); past 1.5 elements it is split on its chord, below
//! half an element it is joined to the next (SOFA BeamAdapter's
//! deployment, with material nodes beyond the entry and one spatial node
//! at it). The joints are the robot's: insertion (m past the entry) and
//! rotation (rad about the entry's axis), and what the drive feels at
//! them, the axial force and torque it applies.

use nalgebra::UnitQuaternion;

use super::implicit_rod::{RodEuler, RodIntegration, RodLoad, RodStepError, RodStepReport};
use super::lumen::Lumen;
use super::rod::{InstrumentSpec, Rod};
use super::wall_contact::{AgainstLumen, ContactStiffness, LumenContact};
use crate::{Real, Vec3};

/// Where an instrument enters the vessel, and which way (unit).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Introducer {
    pub entry: Vec3,
    pub direction: Vec3,
}

/// The drive's joints: insertion (m) and rotation (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Joints {
    pub insertion: Real,
    pub rotation: Real,
}

/// What the drive applies to the instrument at its joints: the axial
/// force (N, > 0 pushing in) and the torque about the axis (N·m), what the
/// slave's sensors measure (CRTK's `measured_jf`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointEffort {
    pub force: Real,
    pub torque: Real,
}

/// Nodes of an instrument of `length` wholly inserted in elements of
/// `element_length`, with room for the entry's split.
fn most_nodes(length: Real, element_length: Real) -> usize {
    (length / element_length).ceil() as usize + 3
}

/// One instrument in the vessel.
#[derive(Debug, Clone)]
pub struct Deployed {
    spec: InstrumentSpec,
    introducer: Introducer,
    element_length: Real,
    /// The entry frame at rotation 0 (`d3` along the direction).
    frame: UnitQuaternion<Real>,
    joints: Joints,
    rod: Rod,
    contact: LumenContact,
    /// Contact with the bore of the instrument this one lies in, if any.
    bore_contact: LumenContact,
    euler: RodEuler,
    /// The state before the step, restored when a step is refused.
    backup: Option<Box<Backup>>,
}

#[derive(Debug, Clone)]
struct Backup {
    rod: Rod,
    contact: LumenContact,
    bore_contact: LumenContact,
    joints: Joints,
}

impl Deployed {
    /// The shortest insertion that is simulated: a quarter element (a
    /// shorter first element would be stiffer than the step can hold).
    pub fn shortest_insertion(&self) -> Real {
        0.25 * self.element_length
    }

    /// The instrument inserted `insertion` metres, straight along the
    /// introducer, in elements of `element_length`.
    pub fn new(
        spec: InstrumentSpec,
        introducer: Introducer,
        element_length: Real,
        insertion: Real,
        contact: ContactStiffness,
    ) -> Result<Deployed, String> {
        if !(insertion >= 0.25 * element_length && insertion <= spec.length) {
            return Err(format!(
                "insertion {insertion} m: expected {} to {} m (a quarter element to the instrument's length)",
                0.25 * element_length,
                spec.length
            ));
        }
        let direction = introducer.direction.normalize();
        let whole = (insertion / element_length).floor() as usize;
        let rest = insertion - whole as Real * element_length;
        // The first element takes the remainder, joined to the next when it
        // is under half an element.
        let elements = if rest < 0.5 * element_length && whole > 0 {
            whole
        } else {
            whole + 1
        };
        let mut rod = Rod::straight_part(
            &spec,
            spec.length - insertion,
            introducer.entry,
            direction,
            element_length,
            elements,
        );
        rod.reserve(most_nodes(spec.length, element_length));
        rod.clamp(0);
        let frame = rod.orientations()[0];
        Ok(Deployed {
            spec,
            introducer: Introducer {
                entry: introducer.entry,
                direction,
            },
            element_length,
            frame,
            joints: Joints {
                insertion,
                rotation: 0.0,
            },
            rod,
            contact: LumenContact::new(contact),
            bore_contact: LumenContact::new(contact),
            euler: RodEuler::new(),
            backup: None,
        })
    }

    pub fn rod(&self) -> &Rod {
        &self.rod
    }

    /// The most nodes the rod can have: every element of its whole length
    /// inserted (storage is reserved for them).
    pub fn most_nodes(&self) -> usize {
        most_nodes(self.spec.length, self.element_length)
    }

    pub fn spec(&self) -> &InstrumentSpec {
        &self.spec
    }

    pub fn contact(&self) -> &LumenContact {
        &self.contact
    }

    /// The joints where the last accepted step left them.
    pub fn joints(&self) -> Joints {
        self.joints
    }

    /// The distal tip's position and direction.
    pub fn tip(&self) -> (Vec3, Vec3) {
        let last = self.rod.nodes() - 1;
        (self.rod.positions()[last], self.rod.tangent(last))
    }

    /// The contact with the bore this instrument lies in.
    pub fn bore_contact(&self) -> &LumenContact {
        &self.bore_contact
    }

    /// One step with the joints moved to `joints` (the caller has bounded
    /// their travel and rates): [`Deployed::set_joints`] then
    /// [`Deployed::advance`] with no bore. A refused step leaves
    /// everything as it was.
    pub fn step(
        &mut self,
        joints: Joints,
        params: &RodIntegration,
        lumen: &dyn Lumen,
        extra: &mut dyn RodLoad,
    ) -> Result<RodStepReport, RodStepError> {
        self.set_joints(joints);
        self.advance(params, lumen, None, extra)
    }

    /// Keeps the state to go back to and moves the joints: the first
    /// element is resized, split or joined and the entry node turned.
    pub fn set_joints(&mut self, joints: Joints) {
        // Copied into the kept storage: no allocation once the first step
        // has made it.
        match &mut self.backup {
            Some(b) => {
                b.rod.clone_from(&self.rod);
                b.contact.clone_from(&self.contact);
                b.bore_contact.clone_from(&self.bore_contact);
                b.joints = self.joints;
            }
            None => {
                self.backup = Some(Box::new(Backup {
                    rod: self.rod.clone(),
                    contact: self.contact.clone(),
                    bore_contact: self.bore_contact.clone(),
                    joints: self.joints,
                }))
            }
        }
        self.move_joints(joints);
    }

    /// The step of the rod against the lumen, the bore it lies in (if
    /// any) and `extra`; refused, it goes back to before
    /// [`Deployed::set_joints`].
    pub fn advance(
        &mut self,
        params: &RodIntegration,
        lumen: &dyn Lumen,
        bore: Option<&dyn Lumen>,
        extra: &mut dyn RodLoad,
    ) -> Result<RodStepReport, RodStepError> {
        let wall = AgainstLumen {
            contact: &mut self.contact,
            lumen,
        };
        let stepped = match bore {
            Some(bore) => {
                let inside = AgainstLumen {
                    contact: &mut self.bore_contact,
                    lumen: bore,
                };
                self.euler
                    .step(&mut self.rod, params, &mut (wall, (inside, extra)))
            }
            None => self.euler.step(&mut self.rod, params, &mut (wall, extra)),
        };
        if stepped.is_err() {
            self.undo();
        }
        stepped
    }

    /// Back to the state before the last [`Deployed::set_joints`] (a step
    /// of a pair of instruments refused after this one's stood).
    pub fn undo(&mut self) {
        if let Some(b) = &self.backup {
            self.rod.clone_from(&b.rod);
            self.contact.clone_from(&b.contact);
            self.bore_contact.clone_from(&b.bore_contact);
            self.joints = b.joints;
        }
    }

    fn move_joints(&mut self, joints: Joints) {
        let insertion = joints
            .insertion
            .clamp(self.shortest_insertion(), self.spec.length);
        let from = self.spec.length - insertion;
        let h = self.element_length;
        while self.rod.arc(1) - from > 1.5 * h {
            self.rod.split_base(&self.spec, h);
            self.contact.node_inserted(1);
            self.bore_contact.node_inserted(1);
        }
        while self.rod.arc(1) - from < 0.5 * h && self.rod.nodes() > 2 {
            self.rod.merge_base(&self.spec);
            self.contact.node_removed(1);
            self.bore_contact.node_removed(1);
        }
        self.rod.set_base_arc(&self.spec, from);
        let turn = UnitQuaternion::from_scaled_axis(self.introducer.direction * joints.rotation);
        self.rod.drive(0, self.introducer.entry, turn * self.frame);
        self.joints = Joints {
            insertion,
            rotation: joints.rotation,
        };
    }

    /// What the drive applies at the joints now: minus the rod's elastic
    /// force and torque on the entry node, along the axis.
    pub fn effort(&self) -> JointEffort {
        let on_entry = self.rod.entry_load();
        JointEffort {
            force: -on_entry.fixed_rows::<3>(0).dot(&self.introducer.direction),
            torque: -on_entry.fixed_rows::<3>(3).dot(&self.introducer.direction),
        }
    }
}
