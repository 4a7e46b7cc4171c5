//! `VisualModel`: a renderer's surface (finer or smoother than the
//! mechanical mesh) mapped onto the mechanical nodes at load, so renderers
//! can stream its vertices' displacements instead of the nodes'.

use super::mapping::BarycentricMapping;
use crate::mesh::TriMesh;
use crate::{Real, Vec3};

#[derive(Debug, Clone)]
pub struct VisualModel {
    /// The visual mesh at rest (m).
    pub mesh: TriMesh,
    pub mapping: BarycentricMapping,
}

impl VisualModel {
    pub fn vertex_count(&self) -> usize {
        self.mesh.nodes.len()
    }

    /// Displacement of every visual vertex for node positions `x`, as f32
    /// for the wire; `out` has one entry per vertex. Allocates nothing.
    pub fn displacements(&self, x: &[Vec3], out: &mut [[f32; 3]]) {
        for (i, (o, rest)) in out.iter_mut().zip(&self.mesh.nodes).enumerate() {
            let u = self.mapping.point(i, x) - rest;
            *o = [u.x as f32, u.y as f32, u.z as f32];
        }
    }

    /// Largest distance (m) of a visual vertex from the mechanical mesh.
    pub fn max_outside(&self) -> Real {
        self.mapping.max_outside
    }
}
