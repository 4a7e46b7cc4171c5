//! `[visual]` → a renderer's surface mapped onto the mechanical mesh
//! through barycentric coordinates, and a note when it lies outside.

use super::{mesh::surface, SceneError};
use crate::collision::{Aabb, BarycentricMapping, VisualModel};
use crate::mesh::Mesh;
use crate::scene::config::VisualConfig;
use crate::scene::SceneFiles;
use crate::{Real, Vec3};

/// The visual model, and a note if some vertex lies outside the mesh (its
/// motion is then extrapolated).
pub(super) fn build(
    origin: &str,
    v: &VisualConfig,
    mesh: &Mesh,
    files: &dyn SceneFiles,
    unit: Real,
) -> Result<(VisualModel, Option<String>), SceneError> {
    let surface = surface(origin, "visual.mesh", &v.mesh, files, unit)?;
    let mapping = match mesh {
        Mesh::Tet(m) => BarycentricMapping::onto_tets(&surface.nodes, m),
        Mesh::Tri(m) => BarycentricMapping::onto_tris(&surface.nodes, m),
    };
    let model = VisualModel {
        mesh: surface,
        mapping,
    };
    // A thousandth of the mesh's size: closer than that is the mapping's
    // round-off, not a misplaced surface.
    let tol = 1e-6_f64.max(1e-3 * bounding_diagonal(mesh.nodes()));
    let note = (model.max_outside() > tol).then(|| {
        format!(
            "{origin}: visual.mesh: a vertex lies {:.3e} m outside the mechanical mesh; its motion is extrapolated",
            model.max_outside()
        )
    });
    Ok((model, note))
}

fn bounding_diagonal(nodes: &[Vec3]) -> Real {
    if nodes.is_empty() {
        return 0.0;
    }
    let b = Aabb::of_points(nodes.iter().copied());
    (b.max - b.min).norm()
}
