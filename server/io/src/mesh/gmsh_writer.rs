//! Gmsh 4.1 ASCII writer with physical groups: what `vesseld mesh` writes
//! so that Gmsh, meshio, SOFA and our own reader see the wall, its rims and
//! its surfaces by name.
//!
//! Each group is one elementary entity (a surface for faces, a curve for
//! rim lines, a volume for elements) carrying one physical tag, with the
//! name in `$PhysicalNames`. All nodes sit in one block on the first
//! entity of the highest dimension, as Gmsh does for a mesh without
//! geometry. Coordinates are written with Rust's shortest round-trip form,
//! so reading the file back gives the same numbers. Per-node arrays (a
//! segmentation's wall properties, carried onto the wall) are written as
//! `$NodeData` views.

use super::DataArray;
use std::fmt::Write as _;
use std::path::Path;
use vesselsim_core::mesh::wall::{Faces, Wall};
use vesselsim_core::mesh::MeshError;
use vesselsim_core::Vec3;

/// The cells of one physical group.
#[derive(Debug, Clone, Copy)]
pub enum GroupCells<'a> {
    Lines(&'a [[usize; 2]]),
    Tris(&'a [[usize; 3]]),
    /// 6-node triangles: corners, then the mid-edge nodes of 01, 12, 20.
    Tris6(&'a [[usize; 6]]),
    Tets(&'a [[usize; 4]]),
    /// 10-node tetrahedra in VTK's order (corners, then 01 12 02 03 13 23).
    Tets10(&'a [[usize; 10]]),
}

impl GroupCells<'_> {
    fn dim(&self) -> usize {
        match self {
            GroupCells::Lines(_) => 1,
            GroupCells::Tris(_) | GroupCells::Tris6(_) => 2,
            GroupCells::Tets(_) | GroupCells::Tets10(_) => 3,
        }
    }

    fn gmsh_type(&self) -> u32 {
        match self {
            GroupCells::Lines(_) => 1,
            GroupCells::Tris(_) => 2,
            GroupCells::Tris6(_) => 9,
            GroupCells::Tets(_) => 4,
            GroupCells::Tets10(_) => 11,
        }
    }

    /// Each cell's nodes in Gmsh's order.
    fn cells(&self) -> Vec<Vec<usize>> {
        match self {
            GroupCells::Lines(c) => c.iter().map(|c| c.to_vec()).collect(),
            GroupCells::Tris(c) => c.iter().map(|c| c.to_vec()).collect(),
            GroupCells::Tris6(c) => c.iter().map(|c| c.to_vec()).collect(),
            GroupCells::Tets(c) => c.iter().map(|c| c.to_vec()).collect(),
            GroupCells::Tets10(c) => c
                .iter()
                .map(|c| {
                    // Gmsh lists edge 23 before edge 13.
                    let mut g = c.to_vec();
                    g.swap(8, 9);
                    g
                })
                .collect(),
        }
    }
}

/// A named set of cells.
#[derive(Debug, Clone, Copy)]
pub struct PhysicalGroup<'a> {
    pub name: &'a str,
    pub cells: GroupCells<'a>,
}

/// The file's text for `nodes`, `groups` and per-node `node_data` (each a
/// `$NodeData` view named by the array, one tuple per node).
pub fn gmsh41_text(nodes: &[Vec3], groups: &[PhysicalGroup], node_data: &[DataArray]) -> String {
    let mut s = String::new();
    s.push_str("$MeshFormat\n4.1 0 8\n$EndMeshFormat\n");
    // Physical tag k + 1 and entity tag (its rank within its dimension) per group.
    let mut entity = Vec::with_capacity(groups.len());
    let mut per_dim = [0usize; 4];
    for g in groups {
        per_dim[g.cells.dim()] += 1;
        entity.push(per_dim[g.cells.dim()]);
    }
    let _ = writeln!(s, "$PhysicalNames\n{}", groups.len());
    for (k, g) in groups.iter().enumerate() {
        let _ = writeln!(s, "{} {} \"{}\"", g.cells.dim(), k + 1, g.name);
    }
    s.push_str("$EndPhysicalNames\n$Entities\n");
    let _ = writeln!(s, "0 {} {} {}", per_dim[1], per_dim[2], per_dim[3]);
    for dim in 1..=3 {
        for (k, g) in groups.iter().enumerate() {
            if g.cells.dim() != dim {
                continue;
            }
            let (lo, hi) = bounds(nodes, &g.cells.cells());
            // tag, bounding box, one physical tag, no bounding entities.
            let _ = writeln!(
                s,
                "{} {} {} {} {} {} {} 1 {} 0",
                entity[k],
                lo.x,
                lo.y,
                lo.z,
                hi.x,
                hi.y,
                hi.z,
                k + 1
            );
        }
    }
    s.push_str("$EndEntities\n$Nodes\n");
    let top = (1..=3).rev().find(|&d| per_dim[d] > 0).unwrap_or(3);
    let n = nodes.len();
    let _ = writeln!(s, "1 {n} 1 {n}\n{top} 1 0 {n}");
    for i in 1..=n {
        let _ = writeln!(s, "{i}");
    }
    for p in nodes {
        let _ = writeln!(s, "{} {} {}", p.x, p.y, p.z);
    }
    s.push_str("$EndNodes\n$Elements\n");
    let all: Vec<Vec<Vec<usize>>> = groups.iter().map(|g| g.cells.cells()).collect();
    let total: usize = all.iter().map(|c| c.len()).sum();
    let _ = writeln!(s, "{} {total} 1 {total}", groups.len());
    let mut tag = 0usize;
    for (k, g) in groups.iter().enumerate() {
        let _ = writeln!(
            s,
            "{} {} {} {}",
            g.cells.dim(),
            entity[k],
            g.cells.gmsh_type(),
            all[k].len()
        );
        for cell in &all[k] {
            tag += 1;
            let _ = write!(s, "{tag}");
            for &i in cell {
                let _ = write!(s, " {}", i + 1);
            }
            s.push('\n');
        }
    }
    s.push_str("$EndElements\n");
    for a in node_data {
        // One string tag (the name), one real tag (time 0), three integer
        // tags (step 0, components, count); `{}` prints the shortest
        // decimal that reads back to the same f64.
        let _ = writeln!(
            s,
            "$NodeData\n1\n\"{}\"\n1\n0\n3\n0\n{}\n{n}",
            a.name, a.components
        );
        for (i, t) in a.values.chunks_exact(a.components.max(1)).enumerate() {
            let _ = write!(s, "{}", i + 1);
            for v in t {
                let _ = write!(s, " {v}");
            }
            s.push('\n');
        }
        s.push_str("$EndNodeData\n");
    }
    s
}

/// Writes [`gmsh41_text`] to `path`.
pub fn write_gmsh41(
    path: &Path,
    nodes: &[Vec3],
    groups: &[PhysicalGroup],
    node_data: &[DataArray],
) -> Result<(), MeshError> {
    std::fs::write(path, gmsh41_text(nodes, groups, node_data)).map_err(|cause| MeshError::Io {
        path: path.to_path_buf(),
        cause,
    })
}

fn bounds(nodes: &[Vec3], cells: &[Vec<usize>]) -> (Vec3, Vec3) {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    for &i in cells.iter().flatten() {
        lo = lo.inf(&nodes[i]);
        hi = hi.sup(&nodes[i]);
    }
    if cells.is_empty() {
        (Vec3::zeros(), Vec3::zeros())
    } else {
        (lo, hi)
    }
}

/// A grown wall as Gmsh 4.1 text: a physical surface per group (3- or
/// 6-node triangles) and the volume `wall`.
pub fn wall_text(wall: &Wall) -> String {
    let elements10 = wall.mesh.elements10();
    let mut groups: Vec<PhysicalGroup> = wall
        .groups
        .iter()
        .map(|g| PhysicalGroup {
            name: &g.name,
            cells: match &g.faces {
                Faces::Linear(f) => GroupCells::Tris(f),
                Faces::Quadratic(f) => GroupCells::Tris6(f),
            },
        })
        .collect();
    groups.push(PhysicalGroup {
        name: "wall",
        cells: if wall.mesh.order() == 2 {
            GroupCells::Tets10(&elements10)
        } else {
            GroupCells::Tets(&wall.mesh.tets)
        },
    });
    gmsh41_text(&wall.mesh.nodes, &groups, &wall.point_data)
}
