//! `[tool]` → the rigid tool, the surface it collides with and its penalty
//! law. The table's numbers were checked by `check::scene`.

use super::{invalid, mesh::surface, SceneError};
use crate::collision::{CollisionSurface, Pose, Tool, ToolContact, ToolShape};
use crate::mesh::Mesh;
use crate::physics::contact::{PenaltyLaw, MAX_CONTACT_NODES};
use crate::physics::per_element::PerElement;
use crate::scene::config::{ToolConfig, ToolShapeKind};
use crate::scene::SceneFiles;
use crate::{Real, Vec3};

pub(super) fn build(
    origin: &str,
    t: &ToolConfig,
    mesh: &Mesh,
    thickness: PerElement<Real>,
    files: &dyn SceneFiles,
    unit: Real,
) -> Result<ToolContact, SceneError> {
    let shape = match (t.shape, t.length) {
        (ToolShapeKind::Capsule, Some(length)) => ToolShape::Capsule { length },
        _ => ToolShape::Sphere,
    };
    let surface = match &t.collision_mesh {
        None => CollisionSurface::of_mesh(mesh, thickness),
        Some(file) => {
            let s = surface(origin, "tool.collision_mesh", file, files, unit)?;
            CollisionSurface::mapped(&s, mesh)
        }
    };
    // Without a position the tool is absent until a pose is commanded.
    let (pose, present) = match t.position {
        Some(p) => (
            Pose::from_wxyz(p, t.orientation.unwrap_or([1.0, 0.0, 0.0, 0.0])),
            true,
        ),
        None => (Pose::identity_at(Vec3::zeros()), false),
    };
    let tool = Tool {
        shape,
        radius: t.radius,
        pose,
        previous: pose,
        present,
    };
    let mut contact = ToolContact::new(
        tool,
        surface,
        PenaltyLaw {
            stiffness: t.stiffness,
            damping: t.damping,
            friction: t.friction,
        },
        t.patch_radius.unwrap_or(0.0),
    );
    check_patch(origin, &mut contact)?;
    contact.set_max_speed(t.max_speed);
    Ok(contact)
}

/// A patch must fit one contact's node spread everywhere on the surface.
fn check_patch(origin: &str, contact: &mut ToolContact) -> Result<(), SceneError> {
    let widest = contact.widest_patch();
    if widest > MAX_CONTACT_NODES {
        return Err(invalid(
            origin,
            "tool.patch_radius",
            format!(
                "{}: a patch of this radius covers more than {MAX_CONTACT_NODES} mechanical nodes of this mesh, \
                 the most one contact can spread onto; expected a smaller patch (or a coarser collision mesh)",
                contact.patch_radius()
            ),
        ));
    }
    Ok(())
}
