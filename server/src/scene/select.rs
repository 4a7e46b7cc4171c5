//! Node selections: regions (box, sphere, cylinder, in the mesh's unit),
//! explicit node lists, a tube's open ends, named groups and surfaces
//! (`mesh::groups`), or everything. A face belongs to a selection when all
//! its nodes do.

use super::config::Select;
use crate::mesh::groups::boundary_patches;
use crate::mesh::{Mesh, NodeGroup, TetMesh};
use crate::{Real, Vec3};

/// The sorted node indices selected by `sel`. `unit` is metres per mesh
/// unit (selection geometry is given in the mesh's unit; `mesh` is in m);
/// `groups` are the mesh's named node sets (`mesh::groups::named_groups`).
pub fn select(
    sel: &Select,
    mesh: &Mesh,
    groups: &[NodeGroup],
    unit: Real,
) -> Result<Vec<usize>, String> {
    let nodes = mesh.nodes();
    let v3 = |a: [Real; 3]| Vec3::new(a[0], a[1], a[2]) * unit;
    let mut out: Vec<usize> = match sel {
        Select::Box { min, max } => {
            let (lo, hi) = (v3(*min), v3(*max));
            if (0..3).any(|c| !(lo[c] <= hi[c])) {
                return Err(format!(
                    "box min {min:?} must not exceed max {max:?} in any coordinate"
                ));
            }
            filter(nodes, |p| (0..3).all(|c| p[c] >= lo[c] && p[c] <= hi[c]))
        }
        Select::Sphere { center, radius } => {
            if !(*radius >= 0.0) {
                return Err(format!("sphere radius = {radius}: expected a number >= 0"));
            }
            let (c, r) = (v3(*center), radius * unit);
            filter(nodes, |p| (p - c).norm() <= r)
        }
        Select::Cylinder {
            point,
            axis,
            r_min,
            r_max,
        } => {
            let a = Vec3::new(axis[0], axis[1], axis[2]);
            if !(a.norm() > 0.0) {
                return Err(format!(
                    "cylinder axis = {axis:?}: expected a non-zero vector"
                ));
            }
            if !(*r_min >= 0.0 && r_max >= r_min) {
                return Err(format!(
                    "cylinder r_min = {r_min}, r_max = {r_max}: expected 0 <= r_min <= r_max"
                ));
            }
            let (p0, a) = (v3(*point), a.normalize());
            let (lo, hi) = (r_min * unit, r_max * unit);
            filter(nodes, |p| {
                let d = p - p0;
                let r = (d - a * d.dot(&a)).norm();
                r >= lo && r <= hi
            })
        }
        Select::Nodes(list) => {
            if let Some(&bad) = list.iter().find(|&&i| i >= nodes.len()) {
                return Err(format!(
                    "node index {bad} is out of range; the mesh has {} nodes (0-based)",
                    nodes.len()
                ));
            }
            list.clone()
        }
        Select::OpenEnds(false) | Select::All(false) => Vec::new(),
        Select::All(true) => (0..nodes.len()).collect(),
        Select::Group(name) => by_name(groups, name, false)?,
        Select::Surface(name) => by_name(groups, name, true)?,
        Select::OpenEnds(true) => match mesh {
            Mesh::Tri(m) => m.boundary_loops().into_iter().flatten().collect(),
            Mesh::Tet(m) => tet_end_nodes(m),
        },
    };
    out.sort_unstable();
    out.dedup();
    Ok(out)
}

fn filter(nodes: &[Vec3], keep: impl Fn(&Vec3) -> bool) -> Vec<usize> {
    (0..nodes.len()).filter(|&i| keep(&nodes[i])).collect()
}

/// Nodes of the flat patches of a tetrahedral mesh's boundary.
fn tet_end_nodes(m: &TetMesh) -> Vec<usize> {
    boundary_patches(m)
        .into_iter()
        .filter(|p| p.flat)
        .flat_map(|p| p.faces.into_iter().flatten())
        .collect()
}

/// The group called `name`, or an error listing the names there are.
fn by_name(groups: &[NodeGroup], name: &str, surface: bool) -> Result<Vec<usize>, String> {
    let found = groups
        .iter()
        .find(|g| g.name == name && (!surface || g.dim == 2));
    match found {
        Some(g) => Ok(g.nodes.clone()),
        None => {
            let names: Vec<&str> = groups
                .iter()
                .filter(|g| !surface || g.dim == 2)
                .map(|g| g.name.as_str())
                .collect();
            let what = if surface { "surface" } else { "group" };
            Err(if names.is_empty() {
                format!("{what} \"{name}\": the mesh has no named {what}s (a Gmsh file's physical groups, a tube's rim_N, a wall's inner and outer)")
            } else {
                format!(
                    "{what} \"{name}\" is not in the mesh; its {what}s are: {}",
                    names.join(", ")
                )
            })
        }
    }
}

/// The faces of `faces` whose nodes are all in the sorted `selected`.
pub fn faces_within<const N: usize>(
    faces: &[[usize; N]],
    selected: &[usize],
    n_nodes: usize,
) -> Vec<[usize; N]> {
    let mut mark = vec![false; n_nodes];
    for &i in selected {
        mark[i] = true;
    }
    faces
        .iter()
        .copied()
        .filter(|f| f.iter().all(|&i| mark[i]))
        .collect()
}
