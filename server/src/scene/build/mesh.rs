//! The mechanical mesh from the scene's `[mesh]` table (read or
//! generated, scaled to metres, validated), and the extra surfaces a scene
//! may name (a collision or a visual mesh).

use super::{invalid, SceneError};
use crate::mesh::{generate, validate, FileArrays, Mesh, MeshFile, NodeGroup, TriMesh};
use crate::scene::config::{Generate, SceneConfig};
use crate::scene::SceneFiles;
use crate::Real;
use std::path::Path;

/// The mechanical mesh and what came with it.
pub(super) struct Mechanical {
    /// In metres, validated.
    pub mesh: Mesh,
    /// The file's named node groups.
    pub groups: Vec<NodeGroup>,
    /// The file's data arrays, on the mesh's nodes and elements.
    pub arrays: FileArrays,
    /// Where the mesh came from: the file's path, or the generator.
    pub source: String,
    /// What validating it found, each line naming the mesh.
    pub warnings: Vec<String>,
}

/// The mesh of `[mesh]`. `check::scene` has ensured exactly one source is
/// given.
pub(super) fn mechanical(
    origin: &str,
    cfg: &SceneConfig,
    files: &dyn SceneFiles,
) -> Result<Mechanical, SceneError> {
    let mesh_err = |cause| SceneError::Mesh {
        origin: origin.to_string(),
        cause,
    };
    let generated = |mesh| MeshFile {
        mesh,
        groups: Vec::new(),
        arrays: FileArrays::default(),
    };
    let (file, mesh_origin) = match (&cfg.mesh.file, &cfg.mesh.generate) {
        (_, Some(Generate::TubeTet(s))) => (
            generated(Mesh::Tet(generate::tube_tet(s))),
            format!("{origin}: generated tube-tet"),
        ),
        (_, Some(Generate::TubeTri(s))) => (
            generated(Mesh::Tri(generate::tube_tri(s))),
            format!("{origin}: generated tube-tri"),
        ),
        (Some(file), None) => {
            let read = files.mesh(file).map_err(mesh_err)?;
            (read, files.name(file))
        }
        (None, None) => {
            return Err(invalid(
                origin,
                "mesh",
                "neither `file` nor `generate` given; expected exactly one",
            ))
        }
    };
    let MeshFile {
        mut mesh,
        groups,
        arrays,
    } = file;
    mesh.scale(cfg.mesh.unit.to_metres());
    // Validation keeps the order of nodes and elements, so the arrays
    // still line up with them.
    let (mesh, warnings) = validate::validate(&mesh_origin, mesh).map_err(mesh_err)?;
    let warnings = warnings
        .iter()
        .map(|w| format!("{mesh_origin}: {w}"))
        .collect();
    Ok(Mechanical {
        mesh,
        groups,
        arrays,
        source: mesh_origin,
        warnings,
    })
}

/// Reads a surface file (a triangle mesh; a tetrahedral one gives its
/// boundary), in the mesh's unit, checked for what a mapping needs.
pub(super) fn surface(
    origin: &str,
    field: &str,
    file: &Path,
    files: &dyn SceneFiles,
    unit: Real,
) -> Result<TriMesh, SceneError> {
    let path = files.name(file);
    let read = files
        .mesh(file)
        .map_err(|e| invalid(origin, field, e.to_string()))?;
    let mut surface = match read.mesh {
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
            format!("{path}: no triangles; expected a surface mesh"),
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
            format!("{path}: node {i} is not finite"),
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
                "{path}: triangle {t} names a node past the {} given",
                surface.nodes.len()
            ),
        ));
    }
    Ok(surface)
}
