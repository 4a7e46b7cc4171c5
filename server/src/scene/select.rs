//! Node selections: regions (box, sphere, cylinder, in the mesh's unit),
//! explicit node lists, a tube's open ends, or everything. A face belongs
//! to a selection when all its nodes do.

use super::config::Select;
use crate::mesh::{Mesh, TetMesh};
use crate::{Real, Vec3};
use std::collections::HashMap;

/// Sharp edges (normals more than 60° apart) separate surface patches; a
/// patch whose normals all stay within 10° of its mean is flat. A tube's
/// end annuli are its flat patches; its cylinders are not (with 7 or more
/// nodes around, facets meet at under 52°).
const PATCH_COS: Real = 0.5;
const FLAT_COS: Real = 0.984_807_753; // cos 10°

/// The sorted node indices selected by `sel`. `unit` is metres per mesh
/// unit (selection geometry is given in the mesh's unit; `mesh` is in m).
pub fn select(sel: &Select, mesh: &Mesh, unit: Real) -> Result<Vec<usize>, String> {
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
    let faces = m.boundary_faces();
    let an: Vec<Vec3> = faces
        .iter()
        .map(|f| {
            let [a, b, c] = f.map(|i| m.nodes[i]);
            (b - a).cross(&(c - a)) * 0.5
        })
        .collect();
    let unit: Vec<Vec3> = an.iter().map(|v| v.normalize()).collect();
    // Union–find over faces sharing an edge at a gentle angle.
    let mut parent: Vec<usize> = (0..faces.len()).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let mut by_edge: HashMap<[usize; 2], usize> = HashMap::new();
    for (fi, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let (i, j) = (f[k], f[(k + 1) % 3]);
            let key = [i.min(j), i.max(j)];
            if let Some(&g) = by_edge.get(&key) {
                if unit[fi].dot(&unit[g]) > PATCH_COS {
                    let (a, b) = (root(&mut parent, fi), root(&mut parent, g));
                    parent[a] = b;
                }
            } else {
                by_edge.insert(key, fi);
            }
        }
    }
    let mut patches: HashMap<usize, Vec<usize>> = HashMap::new();
    for fi in 0..faces.len() {
        let r = root(&mut parent, fi);
        patches.entry(r).or_default().push(fi);
    }
    let mut out = Vec::new();
    for members in patches.values() {
        let mean: Vec3 = members.iter().map(|&f| an[f]).sum();
        if mean.norm() == 0.0 {
            continue;
        }
        let mean = mean.normalize();
        if members.iter().all(|&f| unit[f].dot(&mean) > FLAT_COS) {
            out.extend(members.iter().flat_map(|&f| faces[f]));
        }
    }
    out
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
