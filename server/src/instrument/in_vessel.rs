//! A scene's instruments in its deforming wall: each guidewire or
//! catheter (or a guidewire in a catheter) stepped against the wall's
//! collision surface, and the wall stepped against the instruments, two
//! ways, within one tick.
//!
//! The coupling is staggered, each side seeing the other as a rigid body
//! where it last was and resolving the overlap with its own implicit
//! penalty: the rods step against the wall at the tick's start; then the
//! wall steps with every node the rods pressed as a rigid obstacle at the
//! node's new place ([`ContactSet`], solved in the wall's implicit step
//! as the tool's contacts are), its depth the one whose penalty is the
//! force the rod felt, so the wall starts the step with exactly the
//! force the rod met and relieves it as it gives (a reduced wall adds no
//! series dent to these contacts: [`ContactSet::from_deformable`]). Nothing is exchanged
//! as an explicit spring: with the penalty `k`, a wall of stiffness
//! `k_w` and a rod of `k_r` at the contact, the exchange of one tick to
//! the next is a contraction by `k² / ((k + k_w)(k + k_r))` < 1 (quasi-
//! statically), so it settles whatever the ratio, more slowly the stiffer
//! the penalty against both. Friction's tangential force (at most μ times
//! the normal one) reaches the wall as a force held over its step.
//!
//! The step is all or nothing: a rod's refusal, or the wall's, puts every
//! instrument back where the tick found it.

use super::concentric::Concentric;
use super::deployment::{Deployed, JointEffort, Joints};
use super::drive::{Drive, JointCommand, JointLimits};
use super::implicit_rod::{RodIntegration, RodStepError, Unloaded};
use super::lumen::Lumen;
use super::surface_lumen::SurfaceLumen;
use crate::collision::CollisionSurface;
use crate::physics::contact::{ContactSet, PenaltyLaw};
use crate::{Real, Vec3};

/// One instrument as the haptic stream and the renderers see it after
/// an accepted step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct InstrumentSample {
    /// The joints (CRTK's `measured_js` position): insertion (m),
    /// rotation (rad).
    pub joints: Joints,
    /// Their rates over the step (m/s, rad/s): `measured_js` velocity.
    pub rates: Joints,
    /// What the drive applies (`measured_jf`): axial force (N), torque
    /// (N·m).
    pub effort: JointEffort,
    pub tip: Vec3,
    /// Unit tangent at the tip.
    pub tip_direction: Vec3,
    /// The wall's (and the bore's) force on the distal node (N).
    pub tip_force: Vec3,
    /// Nodes touching the wall.
    pub contacts: usize,
    /// The tip force is above the scene's `perforation_force_n`.
    pub perforation: bool,
}

/// One instrument or a concentric pair, stepped as one.
#[derive(Debug, Clone)]
pub enum Body {
    Single(Box<Deployed>),
    Pair(Box<Concentric>),
}

impl Body {
    fn undo(&mut self) {
        match self {
            Body::Single(d) => d.undo(),
            Body::Pair(p) => p.undo(),
        }
    }
}

/// Where instrument `k` lives: its body, and whether it is a pair's
/// inner one.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seat {
    pub body: usize,
    pub inner: bool,
}

/// What the scene gives each instrument besides its body.
#[derive(Debug, Clone)]
pub struct InstrumentSetup {
    pub name: String,
    pub kind: &'static str,
    pub limits: JointLimits,
    pub perforation_force: Option<Real>,
}

/// The wall as the instruments meet it: its lumen's surface, a point in
/// the lumen (which side the lumen is), the penalty of the rods' nodes in
/// the wall's step, and the wall's node count.
pub struct LumenWall {
    pub surface: CollisionSurface,
    pub inside: Vec3,
    pub law: PenaltyLaw,
    pub nodes: usize,
}

/// Why a tick's instruments refused it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InstrumentError {
    /// The step of the body whose first instrument is `index` was
    /// refused (a pair is stepped and refused as one).
    Rod { index: usize, cause: RodStepError },
    /// The wall's surface has no triangle near the lumen's point.
    NoWall,
}

impl std::fmt::Display for InstrumentError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            InstrumentError::Rod { index, cause } => write!(f, "instrument {index}: {cause}"),
            InstrumentError::NoWall => write!(f, "the wall's surface is not near the lumen"),
        }
    }
}

/// The scene's instruments and their coupling to the wall.
pub struct InVessel {
    bodies: Vec<Body>,
    /// As built, for [`InVessel::reset`].
    initial: Vec<Body>,
    pub setups: Vec<InstrumentSetup>,
    pub seats: Vec<Seat>,
    drives: Vec<Drive>,
    params: Vec<RodIntegration>,
    surface: CollisionSurface,
    /// A point in the lumen: which side of the surface the lumen is.
    inside: Vec3,
    /// The rods' nodes on the wall, for the wall's step.
    wall: ContactSet,
    /// The tangential (friction) force on each mechanical node of the
    /// wall this tick (N), held over its step.
    friction: Vec<Vec3>,
    samples: Vec<InstrumentSample>,
    /// The surface queries' candidates, kept between ticks.
    scratch: Vec<u32>,
    /// Bodies that stood this tick (undone if a later one or the wall is
    /// refused).
    stood: usize,
    /// Bodies whose last step's Newton stopped at its cap unconverged
    /// (the iterate kept): a count for benchmarks and reports.
    unconverged: usize,
}

impl InVessel {
    /// The instruments in the wall; `params[b]` is body `b`'s step (its
    /// `dt` is set each tick).
    pub fn new(
        bodies: Vec<Body>,
        setups: Vec<InstrumentSetup>,
        seats: Vec<Seat>,
        params: Vec<RodIntegration>,
        wall: LumenWall,
    ) -> InVessel {
        let scratch = Vec::with_capacity(wall.surface.triangles.len());
        let mut v = InVessel {
            initial: bodies.clone(),
            bodies,
            drives: Vec::new(),
            params,
            surface: wall.surface,
            inside: wall.inside,
            wall: ContactSet::from_deformable(wall.law),
            friction: vec![Vec3::zeros(); wall.nodes],
            samples: vec![InstrumentSample::default(); setups.len()],
            scratch,
            setups,
            seats,
            stood: 0,
            unconverged: 0,
        };
        v.drives = (0..v.setups.len())
            .map(|k| Drive::holding(v.setups[k].limits, v.deployed(k).joints()))
            .collect();
        v.sample_all(None);
        v
    }

    /// How many instruments.
    pub fn len(&self) -> usize {
        self.setups.len()
    }

    pub fn is_empty(&self) -> bool {
        self.setups.is_empty()
    }

    /// Instrument `k` by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.setups.iter().position(|s| s.name == name)
    }

    /// Instrument `k`'s deployed rod.
    pub fn deployed(&self, k: usize) -> &Deployed {
        seated(&self.bodies, self.seats[k])
    }

    /// The surface the instruments meet (the wall's at the last step).
    pub fn surface(&self) -> &CollisionSurface {
        &self.surface
    }

    /// The samples of the last accepted step.
    pub fn samples(&self) -> &[InstrumentSample] {
        &self.samples
    }

    /// The rods' contacts on the wall at the last step.
    pub fn wall_contacts(&self) -> &ContactSet {
        &self.wall
    }

    /// Commands instrument `k`'s drive (the command path checked it).
    pub fn command(&mut self, k: usize, command: JointCommand) {
        self.drives[k].command = command;
    }

    /// Every drive holds its joints where they are (the master is gone).
    pub fn hold(&mut self) {
        for k in 0..self.setups.len() {
            let here = self.deployed(k).joints();
            self.drives[k].command = JointCommand::Position(here);
        }
    }

    pub fn drive(&self, k: usize) -> &Drive {
        &self.drives[k]
    }

    /// Steps every body against the wall at positions `x` (the tick's
    /// start), then gathers their contacts for the wall's step. Refused,
    /// every instrument is as it was. Allocates nothing once the rods have
    /// reached their longest.
    pub fn step_rods(&mut self, x: &[Vec3], dt: Real) -> Result<(), InstrumentError> {
        self.surface.update(x);
        self.stood = 0;
        self.unconverged = 0;
        let scratch = std::mem::take(&mut self.scratch);
        let Some(lumen) = SurfaceLumen::with_scratch(&self.surface, self.inside, scratch) else {
            return Err(InstrumentError::NoWall);
        };
        let mut outcome = Ok(());
        for b in 0..self.bodies.len() {
            self.params[b].dt = dt;
            let stepped = step_body(
                &mut self.bodies[b],
                b,
                &self.seats,
                &self.drives,
                &self.params[b],
                &lumen,
                dt,
            );
            match stepped {
                Ok(converged) => self.unconverged += usize::from(!converged),
                Err(e) => {
                    outcome = Err(e);
                    break;
                }
            }
            self.stood = b + 1;
        }
        match outcome {
            Ok(()) => gather_wall_contacts(
                &self.bodies,
                &self.seats,
                &lumen,
                &mut self.wall,
                &mut self.friction,
            ),
            Err(_) => {
                for b in 0..self.stood {
                    self.bodies[b].undo();
                }
                self.stood = 0;
            }
        }
        self.scratch = lumen.into_scratch();
        outcome
    }

    /// How many bodies' Newton ran out of iterations in the last step
    /// (their last iterate kept; the guard still judged the step).
    pub fn unconverged(&self) -> usize {
        self.unconverged
    }

    /// The friction force on the wall's nodes this tick (N).
    pub fn wall_friction(&self) -> &[Vec3] {
        &self.friction
    }

    /// The rods' contacts on the wall, for the wall's step.
    pub fn wall_contacts_mut(&mut self) -> &mut ContactSet {
        &mut self.wall
    }

    /// The wall's step stood: the samples are the step's.
    pub fn commit(&mut self, dt: Real) {
        self.sample_all(Some(dt));
    }

    /// The wall's step was refused: every body back where the tick found
    /// it.
    pub fn undo(&mut self) {
        for b in 0..self.stood {
            self.bodies[b].undo();
        }
        self.stood = 0;
        self.wall.clear();
        self.friction.fill(Vec3::zeros());
    }

    /// Back to the scene as built, the drives holding there.
    pub fn reset(&mut self) {
        for (b, i) in self.bodies.iter_mut().zip(&self.initial) {
            b.clone_from(i);
        }
        for k in 0..self.setups.len() {
            self.drives[k] = Drive::holding(self.setups[k].limits, self.deployed(k).joints());
        }
        self.wall.clear();
        self.friction.fill(Vec3::zeros());
        self.sample_all(None);
    }

    /// Each instrument's sample; the rates over a step of `dt` from the
    /// last sample, zero without one.
    fn sample_all(&mut self, dt: Option<Real>) {
        for k in 0..self.setups.len() {
            let before = self.samples[k].joints;
            let d = self.deployed(k);
            let rod = d.rod();
            let last = rod.nodes() - 1;
            let (tip, tip_direction) = d.tip();
            let tip_force = d.contact().forces().get(last).copied().unwrap_or_default()
                + d.bore_contact()
                    .forces()
                    .get(last)
                    .copied()
                    .unwrap_or_default();
            let joints = d.joints();
            self.samples[k] = InstrumentSample {
                joints,
                rates: match dt {
                    Some(dt) => Joints {
                        insertion: (joints.insertion - before.insertion) / dt,
                        rotation: (joints.rotation - before.rotation) / dt,
                    },
                    None => Joints::default(),
                },
                effort: d.effort(),
                tip,
                tip_direction,
                tip_force,
                contacts: d.contact().touching().0,
                perforation: self.setups[k]
                    .perforation_force
                    .is_some_and(|limit| tip_force.norm() > limit),
            };
        }
    }
}

fn seated(bodies: &[Body], s: Seat) -> &Deployed {
    match &bodies[s.body] {
        Body::Single(d) => d,
        Body::Pair(p) if s.inner => &p.inner,
        Body::Pair(p) => &p.outer,
    }
}

/// Body `b`'s step, its joints moved by their drives; whether its Newton
/// converged.
fn step_body(
    body: &mut Body,
    b: usize,
    seats: &[Seat],
    drives: &[Drive],
    params: &RodIntegration,
    lumen: &dyn Lumen,
    dt: Real,
) -> Result<bool, InstrumentError> {
    let index = |inner: bool| {
        seats
            .iter()
            .position(|s| s.body == b && s.inner == inner)
            .unwrap_or(0)
    };
    let outer = index(false);
    let refused = |cause| InstrumentError::Rod {
        index: outer,
        cause,
    };
    match body {
        Body::Single(d) => {
            let j = drives[outer].next(d.joints(), dt);
            d.step(j, params, lumen, &mut Unloaded)
                .map(|r| r.converged)
                .map_err(refused)
        }
        Body::Pair(p) => {
            let jo = drives[outer].next(p.outer.joints(), dt);
            let ji = drives[index(true)].next(p.inner.joints(), dt);
            p.step(jo, ji, params, lumen)
                .map(|(o, i)| o.converged && i.converged)
                .map_err(refused)
        }
    }
}

/// Every rod node the wall pushes becomes an obstacle for the wall's step
/// at the node's new place: its depth `N / k` (the penalty then starts at
/// the force the rod met), its normal the wall's there; the friction's
/// part is held as a force on the wall's nodes.
fn gather_wall_contacts(
    bodies: &[Body],
    seats: &[Seat],
    lumen: &SurfaceLumen,
    wall: &mut ContactSet,
    friction: &mut [Vec3],
) {
    wall.clear();
    friction.fill(Vec3::zeros());
    let k = wall.law.stiffness;
    for seat in seats {
        let d = seated(bodies, *seat);
        let rod = d.rod();
        let contact = d.contact();
        let pressed = contact
            .normal_forces()
            .iter()
            .zip(contact.forces())
            .enumerate()
            .take(rod.nodes());
        for (n, (&normal_force, &force)) in pressed {
            if normal_force <= 0.0 {
                continue;
            }
            let centre = rod.positions()[n];
            let Some(at) = lumen.wall_near(&centre, rod.radius(n), 0.0) else {
                continue;
            };
            let Some(mut c) = lumen.spread_at(&centre) else {
                continue;
            };
            c.normal = at.normal;
            c.depth = normal_force / k;
            c.tool_point = centre;
            c.tool_velocity = rod.velocities()[n];
            let tangential = force - at.normal * normal_force;
            for m in 0..c.count {
                friction[c.nodes[m] as usize] -= tangential * c.weights[m];
            }
            wall.push(c);
        }
    }
    wall.sort_by_depth();
}
