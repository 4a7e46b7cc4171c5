//! Meshes of the vessel wall: tetrahedral volumes ([`TetMesh`]) and
//! triangular surfaces ([`TriMesh`]), their topology (edges, boundary faces,
//! boundary loops), the tube generator, validation, and a mesh as a file
//! holds it ([`file`]; the readers and writers are in `vesselsim-io`).
//! Coordinates here are in whatever unit the file uses until the scene
//! builder scales them to metres.

pub mod error;
pub mod file;
pub mod generate;
pub mod groups;
pub mod orient;
pub mod quadratic;
pub mod tet10_shape;
pub mod topology;
pub mod validate;
pub mod wall;

mod tet_mesh;
mod tri_mesh;

pub use error::MeshError;
pub use file::{DataArray, FileArrays, MeshFile};
pub use groups::NodeGroup;
pub use tet_mesh::{signed_volume as tet_mesh_volume, TetMesh};
pub use tri_mesh::TriMesh;

use crate::{Real, Vec3};

/// The kind of element a mesh is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ElementKind {
    Tetrahedron,
    /// The quadratic, 10-node tetrahedron.
    Tetrahedron10,
    Triangle,
}

impl ElementKind {
    pub fn name(self) -> &'static str {
        match self {
            ElementKind::Tetrahedron => "tetrahedron",
            ElementKind::Tetrahedron10 => "tetrahedron10",
            ElementKind::Triangle => "triangle",
        }
    }
}

/// A mesh of either kind, as read from a file or generated.
#[derive(Debug, Clone)]
pub enum Mesh {
    Tet(TetMesh),
    Tri(TriMesh),
}

impl Mesh {
    pub fn nodes(&self) -> &[Vec3] {
        match self {
            Mesh::Tet(m) => &m.nodes,
            Mesh::Tri(m) => &m.nodes,
        }
    }

    pub fn element_kind(&self) -> ElementKind {
        match self {
            Mesh::Tet(m) if m.order() == 2 => ElementKind::Tetrahedron10,
            Mesh::Tet(_) => ElementKind::Tetrahedron,
            Mesh::Tri(_) => ElementKind::Triangle,
        }
    }

    pub fn num_elements(&self) -> usize {
        match self {
            Mesh::Tet(m) => m.tets.len(),
            Mesh::Tri(m) => m.tris.len(),
        }
    }

    /// Multiplies every coordinate by `factor` (unit conversion to metres).
    pub fn scale(&mut self, factor: Real) {
        let nodes = match self {
            Mesh::Tet(m) => &mut m.nodes,
            Mesh::Tri(m) => &mut m.nodes,
        };
        for p in nodes.iter_mut() {
            *p *= factor;
        }
    }

    /// Nodes on the mesh's boundary surface: every node of a triangle mesh,
    /// the boundary faces' nodes of a tetrahedral mesh.
    pub fn surface_nodes(&self) -> Vec<usize> {
        match self {
            Mesh::Tri(m) => (0..m.nodes.len()).collect(),
            Mesh::Tet(m) => {
                let mut v: Vec<usize> = m.boundary_faces().iter().flatten().copied().collect();
                v.sort_unstable();
                v.dedup();
                v
            }
        }
    }
}
