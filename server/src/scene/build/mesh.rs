//! The mechanical mesh from the scene's `[mesh]` table (read or
//! generated, scaled to metres, validated), and the extra surfaces a scene
//! may name (a collision or a visual mesh).

use super::{invalid, SceneError};
use crate::mesh::{generate, io, validate, Mesh, NodeGroup, TriMesh};
use crate::scene::config::{Generate, SceneConfig};
use crate::Real;
use std::path::Path;

/// The mesh in metres, the file's named node groups, and what validating
/// it found, each line naming the mesh. `check::scene` has ensured exactly
/// one source is given.
pub(super) fn mechanical(
    origin: &str,
    cfg: &SceneConfig,
    dir: &Path,
) -> Result<(Mesh, Vec<NodeGroup>, Vec<String>), SceneError> {
    let mesh_err = |cause| SceneError::Mesh {
        origin: origin.to_string(),
        cause,
    };
    let (mut mesh, groups, mesh_origin) = match (&cfg.mesh.file, &cfg.mesh.generate) {
        (_, Some(Generate::TubeTet(s))) => (
            Mesh::Tet(generate::tube_tet(s)),
            Vec::new(),
            format!("{origin}: generated tube-tet"),
        ),
        (_, Some(Generate::TubeTri(s))) => (
            Mesh::Tri(generate::tube_tri(s)),
            Vec::new(),
            format!("{origin}: generated tube-tri"),
        ),
        (Some(file), None) => {
            let path = dir.join(file);
            let (mesh, groups) = io::read_mesh_groups(&path).map_err(mesh_err)?;
            (mesh, groups, path.display().to_string())
        }
        (None, None) => {
            return Err(invalid(
                origin,
                "mesh",
                "neither `file` nor `generate` given; expected exactly one",
            ))
        }
    };
    mesh.scale(cfg.mesh.unit.to_metres());
    let (mesh, warnings) = validate::validate(&mesh_origin, mesh).map_err(mesh_err)?;
    let warnings = warnings
        .iter()
        .map(|w| format!("{mesh_origin}: {w}"))
        .collect();
    Ok((mesh, groups, warnings))
}

/// Reads a surface file (a triangle mesh; a tetrahedral one gives its
/// boundary), in the mesh's unit, checked for what a mapping needs.
pub(super) fn surface(
    origin: &str,
    field: &str,
    file: &Path,
    dir: &Path,
    unit: Real,
) -> Result<TriMesh, SceneError> {
    let path = dir.join(file);
    let mesh = io::read_mesh(&path).map_err(|e| invalid(origin, field, e.to_string()))?;
    let mut surface = match mesh {
        Mesh::Tri(t) => t,
        Mesh::Tet(t) => {
            let faces = t.boundary_faces();
            TriMesh::new(t.nodes, faces)
        }
    };
    for p in &mut surface.nodes {
        *p *= unit;
    }
    if surface.tris.is_empty() {
        return Err(invalid(
            origin,
            field,
            format!("{}: no triangles; expected a surface mesh", path.display()),
        ));
    }
    if let Some(i) = surface
        .nodes
        .iter()
        .position(|p| !p.iter().all(|c| c.is_finite()))
    {
        return Err(invalid(
            origin,
            field,
            format!("{}: node {i} is not finite", path.display()),
        ));
    }
    if let Some((t, _)) = surface
        .tris
        .iter()
        .enumerate()
        .find(|(_, t)| t.iter().any(|&i| i >= surface.nodes.len()))
    {
        return Err(invalid(
            origin,
            field,
            format!(
                "{}: triangle {t} names a node past the {} given",
                path.display(),
                surface.nodes.len()
            ),
        ));
    }
    Ok(surface)
}
