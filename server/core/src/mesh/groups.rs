//! Named node sets of a mesh, for selections by name: the physical groups
//! a Gmsh file carries, and for any mesh the names `vesseld mesh wall`
//! gives, found from the geometry when the file has none:
//!
//! - `rim_0`, `rim_1`, …: a triangle mesh's open boundary loops, or a
//!   tetrahedral mesh's flat boundary patches (a cut vessel's end annuli),
//!   largest area first;
//! - `inner`, `outer`: a tetrahedral wall's two boundary parts other than
//!   its rims, the one of smaller area being the lumen's side.
//!
//! A file's own group of a name wins over the derived one.

use super::topology::edge_connected_parts;
use super::{Mesh, TetMesh, TriMesh};
use crate::{Real, Vec3};
use std::collections::HashMap;

/// A named set of nodes, sorted.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeGroup {
    pub name: String,
    /// The dimension of the elements it came from (2 for faces), or of the
    /// boundary part it was derived from.
    pub dim: u8,
    pub nodes: Vec<usize>,
}

/// Sharp edges (normals more than 60° apart) separate boundary patches; a
/// patch whose normals all stay within 10° of its mean is flat. A tube's
/// end annuli are its flat patches; its cylinders are not (with 7 or more
/// nodes around, facets meet at under 52°).
const PATCH_COS: Real = 0.5;
const FLAT_COS: Real = 0.984_807_753; // cos 10°

/// The file's groups, then the derived ones whose names the file lacks.
pub fn named_groups(mesh: &Mesh, from_file: &[NodeGroup]) -> Vec<NodeGroup> {
    let mut out = from_file.to_vec();
    let derived = match mesh {
        Mesh::Tri(m) => tri_rims(m),
        Mesh::Tet(m) => tet_parts(m),
    };
    for g in derived {
        if !out.iter().any(|f| f.name == g.name) {
            out.push(g);
        }
    }
    out
}

/// Open boundary loops, largest vector area first.
fn tri_rims(m: &TriMesh) -> Vec<NodeGroup> {
    let mut loops: Vec<(Real, Vec<usize>)> = m
        .boundary_loops()
        .into_iter()
        .map(|l| {
            let n = l.len();
            let a: Vec3 = (0..n)
                .map(|k| 0.5 * m.nodes[l[k]].cross(&m.nodes[l[(k + 1) % n]]))
                .sum();
            (a.norm(), l)
        })
        .collect();
    loops.sort_by(|a, b| b.0.total_cmp(&a.0));
    loops
        .into_iter()
        .enumerate()
        .map(|(k, (_, mut nodes))| {
            nodes.sort_unstable();
            nodes.dedup();
            NodeGroup {
                name: format!("rim_{k}"),
                dim: 1,
                nodes,
            }
        })
        .collect()
}

/// A tetrahedral mesh's boundary as patches between sharp edges, with each
/// patch's faces and area, and whether it is flat.
pub struct BoundaryPatch {
    pub faces: Vec<[usize; 3]>,
    pub area: Real,
    pub flat: bool,
}

/// The boundary's patches: faces joined across edges where their normals
/// are within 60°.
pub fn boundary_patches(m: &TetMesh) -> Vec<BoundaryPatch> {
    let faces = m.boundary_faces();
    let an: Vec<Vec3> = faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| m.nodes[i]);
            (b - a).cross(&(c - a)) * 0.5
        })
        .collect();
    let unit: Vec<Vec3> = an
        .iter()
        .map(|v| v.try_normalize(0.0).unwrap_or_else(Vec3::zeros))
        .collect();
    let part = edge_connected_parts(&faces, |f, g| unit[f].dot(&unit[g]) > PATCH_COS);
    let mut members: HashMap<usize, Vec<usize>> = HashMap::new();
    for (fi, &r) in part.iter().enumerate() {
        members.entry(r).or_default().push(fi);
    }
    let mut out: Vec<BoundaryPatch> = members
        .into_values()
        .map(|fs| {
            let mean: Vec3 = fs.iter().map(|&f| an[f]).sum();
            let flat = match mean.try_normalize(0.0) {
                Some(mean) => fs.iter().all(|&f| unit[f].dot(&mean) > FLAT_COS),
                None => false,
            };
            BoundaryPatch {
                area: fs.iter().map(|&f| an[f].norm()).sum(),
                faces: fs.iter().map(|&f| faces[f]).collect(),
                flat,
            }
        })
        .collect();
    // Largest first; the face lists break ties so the order is the same every run.
    out.sort_by(|a, b| b.area.total_cmp(&a.area).then(a.faces.cmp(&b.faces)));
    out
}

/// `rim_k` from the flat patches, `inner` and `outer` when the rest of
/// the boundary is two parts.
fn tet_parts(m: &TetMesh) -> Vec<NodeGroup> {
    let patches = boundary_patches(m);
    let mut out: Vec<NodeGroup> = patches
        .iter()
        .filter(|p| p.flat)
        .enumerate()
        .map(|(k, p)| NodeGroup {
            name: format!("rim_{k}"),
            dim: 2,
            nodes: face_nodes(&p.faces),
        })
        .collect();
    let rest: Vec<[usize; 3]> = patches
        .iter()
        .filter(|p| !p.flat)
        .flat_map(|p| p.faces.iter().copied())
        .collect();
    let mut sides = connected_parts(&rest);
    if sides.len() == 2 {
        let area = |fs: &[[usize; 3]]| -> Real {
            fs.iter()
                .map(|f| {
                    let [a, b, c] = f.map(|i| m.nodes[i]);
                    0.5 * (b - a).cross(&(c - a)).norm()
                })
                .sum()
        };
        sides.sort_by(|a, b| area(a).total_cmp(&area(b)));
        for (name, fs) in ["inner", "outer"].iter().zip(&sides) {
            out.push(NodeGroup {
                name: name.to_string(),
                dim: 2,
                nodes: face_nodes(fs),
            });
        }
    }
    out
}

/// Faces grouped into parts connected through shared edges.
fn connected_parts(faces: &[[usize; 3]]) -> Vec<Vec<[usize; 3]>> {
    let part = edge_connected_parts(faces, |_, _| true);
    let mut parts: HashMap<usize, Vec<[usize; 3]>> = HashMap::new();
    for (f, &r) in part.iter().enumerate() {
        parts.entry(r).or_default().push(faces[f]);
    }
    parts.into_values().collect()
}

fn face_nodes(faces: &[[usize; 3]]) -> Vec<usize> {
    let mut v: Vec<usize> = faces.iter().flatten().copied().collect();
    v.sort_unstable();
    v.dedup();
    v
}
