//! Slender instruments in the vessel: guidewires and catheters as
//! discrete Cosserat rods (bending, twist, shear and stretch of a tube's
//! section), built from what a datasheet gives, stepped by implicit
//! Euler with a direct block-tridiagonal solve.
//!
//! - [`section`]: a tube's section and material as stiffnesses and
//!   inertias per metre;
//! - [`shape`]: the pre-shaped tip as rest curvature;
//! - [`cosserat`]: one element's strains, energy, gradient and tangent;
//! - [`rod`]: the nodes and elements of one instrument;
//! - [`implicit_rod`]: the step;
//! - [`deployment`]: an instrument pushed and turned through an
//!   introducer, the inserted part simulated, its joints and their effort;
//! - [`drive`]: the robot's commands to an instrument's joints, bounded;
//! - [`in_vessel`]: a scene's instruments and the wall, coupled two ways
//!   within a tick;
//! - [`bore`] and [`concentric`]: a guidewire in a catheter, the inner
//!   sliding in the outer's bore;
//! - [`extremes`]: the instrument's stability grid;
//! - [`lumen`]: where the wall is for a node, and a rigid bent tube;
//! - [`surface_lumen`]: the vessel wall's collision surface as a lumen;
//! - [`wall_contact`]: contact along the whole rod with Coulomb friction
//!   (stick and slip, sliding and turning).
//!
//! Why this formulation: a Cosserat rod with a frame at every node holds
//! twist, bending and the section's shear in one element of two nodes, so
//! its step matrix is block-tridiagonal and solved exactly in O(n); the
//! quaternion curvature `2 sin(θ/2)/l₀` has no singularity short of a
//! half turn per element. Checked against PyElastica (an independent
//! Cosserat rod, explicit) and closed forms (BENCHMARKS.md, *The
//! instrument*). Discrete elastic rods (MuJoCo's `flexcomp`) keep
//! positions and an edge twist instead: fewer unknowns, but the twist's
//! reference frame couples three nodes and the step is no longer a
//! direct block-tridiagonal solve; measuring the two side by side is
//! still to do.

pub mod bore;
pub mod concentric;
pub mod cosserat;
pub mod deployment;
pub mod drive;
pub mod extremes;
pub mod implicit_rod;
pub mod in_vessel;
pub mod lumen;
pub mod rod;
pub mod section;
pub mod shape;
pub mod surface_lumen;
pub mod wall_contact;

pub use bore::Bore;
pub use concentric::Concentric;
pub use cosserat::{ElementRest, ElementStrain};
pub use deployment::{Deployed, Introducer, JointEffort, Joints};
pub use drive::{Drive, JointCommand, JointLimits};
pub use implicit_rod::{
    DeadLoad, RodEuler, RodIntegration, RodLoad, RodStepError, RodStepReport, Unloaded,
};
pub use in_vessel::{
    Body, InVessel, InstrumentError, InstrumentSample, InstrumentSetup, LumenWall, Seat,
};
pub use lumen::{BentTube, Lumen, WallPoint};
pub use rod::{DistalSegment, InstrumentSpec, Rod};
pub use section::{RodMaterial, Section, SectionStiffness};
pub use shape::PreShape;
pub use surface_lumen::SurfaceLumen;
pub use wall_contact::{AgainstLumen, ContactStiffness, LumenContact};
