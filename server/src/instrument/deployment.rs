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
    euler: RodEuler,
    /// The state before the step, restored when a step is refused.
    backup: Option<(Rod, LumenContact, Joints)>,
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
        rod.reserve((spec.length / element_length).ceil() as usize + 3);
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
            euler: RodEuler::new(),
            backup: None,
        })
    }

    pub fn rod(&self) -> &Rod {
        &self.rod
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

    /// One step with the joints moved to `joints` (the caller has bounded
    /// their travel and rates): the first element is resized, split or
    /// joined, the entry node turned, and the rod stepped against the
    /// lumen and `extra`. A refused step leaves everything as it was.
    pub fn step(
        &mut self,
        joints: Joints,
        params: &RodIntegration,
        lumen: &dyn Lumen,
        extra: &mut dyn RodLoad,
    ) -> Result<RodStepReport, RodStepError> {
        match &mut self.backup {
            Some((rod, contact, j)) => {
                rod.clone_from(&self.rod);
                contact.clone_from(&self.contact);
                *j = self.joints;
            }
            None => self.backup = Some((self.rod.clone(), self.contact.clone(), self.joints)),
        }
        self.move_joints(joints);
        let mut load = (
            AgainstLumen {
                contact: &mut self.contact,
                lumen,
            },
            extra,
        );
        let stepped = self.euler.step(&mut self.rod, params, &mut load);
        if stepped.is_err() {
            if let Some((rod, contact, j)) = &self.backup {
                self.rod.clone_from(rod);
                self.contact.clone_from(contact);
                self.joints = *j;
            }
        }
        stepped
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
        }
        while self.rod.arc(1) - from < 0.5 * h && self.rod.nodes() > 2 {
            self.rod.merge_base(&self.spec);
            self.contact.node_removed(1);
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
