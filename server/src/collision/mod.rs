//! Collision between the rigid tool and the vessel: the tool
//! ([`Tool`], a sphere or capsule at the commanded pose), the collision
//! surface ([`CollisionSurface`]: the mechanical mesh's own surface or a
//! separate mapped one), barycentric mappings ([`BarycentricMapping`], also
//! behind the visual model), a refitted bounding-volume tree, the exact
//! narrow phase, and [`ToolContact`], which turns one step's geometry into
//! the penalty contacts of [`crate::physics::contact`].
//!
//! Built only for scenes with a `[tool]` (or, for the mapping, a
//! `[visual]`): a scene without them pays nothing.

mod bvh;
mod closest;
mod detect;
mod mapping;
mod patch;
mod surface;
mod tool;
mod visual;

pub use bvh::{Aabb, AabbTree};
pub use closest::{point_triangle, segment_triangle, Feature, TrianglePoint};
pub use detect::{ToolContact, ToolSample};
pub use mapping::{triangle_normal, BarycentricMapping};
pub use patch::{contact_nearest, ContactPatch};
pub use surface::{CollisionSurface, VertexSource};
pub use tool::{Pose, Tool, ToolShape};
pub use visual::VisualModel;
