//! A mesh as a file holds it: the mesh, its named node groups and its
//! data arrays (point data per node, cell data per element). The readers
//! in `vesselsim-io` produce it; the scene builder takes it.

use super::{Mesh, NodeGroup};
use crate::Real;

/// A data array of a mesh file: `components` values per node (point
/// data) or per element of the mesh read (cell data), tuple after tuple.
#[derive(Debug, Clone, PartialEq)]
pub struct DataArray {
    pub name: String,
    pub components: usize,
    pub values: Vec<Real>,
}

impl DataArray {
    /// The tuples of a file's cell array, on the elements the mesh kept:
    /// element `e` came from file cell `origins[e]`, found at tuple
    /// `index(origins[e])`. An element whose cell has no tuple gets NaN, so
    /// the user of the array can say which element lacks a value.
    pub fn on_elements(&self, origins: &[u64], index: impl Fn(u64) -> Option<usize>) -> DataArray {
        let k = self.components;
        let mut values = Vec::with_capacity(origins.len() * k);
        for &o in origins {
            match index(o).and_then(|i| self.values.get(i * k..(i + 1) * k)) {
                Some(t) => values.extend_from_slice(t),
                None => values.extend(std::iter::repeat_n(Real::NAN, k)),
            }
        }
        DataArray {
            name: self.name.clone(),
            components: k,
            values,
        }
    }
}

/// The data arrays of a mesh file, on the mesh read: point data per node,
/// cell data per element (cells the reading rule dropped are dropped with
/// their values).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FileArrays {
    pub point_data: Vec<DataArray>,
    pub cell_data: Vec<DataArray>,
    /// Why some of the file's data could not be read (an array type or
    /// attribute this reader does not know): the mesh is still read, and
    /// a scene that asks for an array is told this.
    pub unreadable: Option<String>,
}

/// Everything a scene takes from a mesh file: the mesh, its named node
/// groups and its data arrays.
#[derive(Debug, Clone)]
pub struct MeshFile {
    pub mesh: Mesh,
    pub groups: Vec<NodeGroup>,
    pub arrays: FileArrays,
}
