//! Quadratic tetrahedral meshes: mid-edge nodes added to a linear mesh
//! ([`elevate`]), the 6-node boundary faces (what a pressure load is
//! integrated over), and the boundary as flat triangles (each 6-node face
//! split in four at its mid-edge nodes: what collision and rendering see).

use super::topology;
use crate::Vec3;
use std::collections::HashMap;

/// The corners each mid-edge node sits between, in node order 4–9 (VTK's
/// quadratic tetra, type 24; Gmsh's type 11 lists the last two the other
/// way round).
pub const MID_EDGES: [[usize; 2]; 6] = [[0, 1], [1, 2], [0, 2], [0, 3], [1, 3], [2, 3]];

/// The mid-edge nodes of `tets`, one per edge shared by every element on
/// it, appended to `nodes` at the positions `place(a, b)` gives for the
/// edge between nodes `a` and `b` (its middle, or a point on the true
/// curved geometry). Returns each element's six mid-edge node indices in
/// [`MID_EDGES`] order.
pub fn elevate(
    nodes: &mut Vec<Vec3>,
    tets: &[[usize; 4]],
    mut place: impl FnMut(usize, usize) -> Vec3,
) -> Vec<[usize; 6]> {
    let mut mid: HashMap<[usize; 2], usize> = HashMap::with_capacity(tets.len() * 2);
    tets.iter()
        .map(|t| {
            MID_EDGES.map(|[i, j]| {
                let key = [t[i].min(t[j]), t[i].max(t[j])];
                *mid.entry(key).or_insert_with(|| {
                    nodes.push(place(key[0], key[1]));
                    nodes.len() - 1
                })
            })
        })
        .collect()
}

/// The 10 node indices of every element: corners then mid-edge nodes.
pub fn elements10(tets: &[[usize; 4]], mids: &[[usize; 6]]) -> Vec<[usize; 10]> {
    tets.iter()
        .zip(mids)
        .map(|(c, m)| {
            let mut e = [0; 10];
            e[..4].copy_from_slice(c);
            e[4..].copy_from_slice(m);
            e
        })
        .collect()
}

/// The boundary faces of a quadratic mesh with their six nodes, wound
/// outward: corners `a, b, c`, then the mid-edge nodes of `ab, bc, ca`.
pub fn boundary_faces6(
    nodes: &[Vec3],
    tets: &[[usize; 4]],
    mids: &[[usize; 6]],
) -> Vec<[usize; 6]> {
    let mid = mid_edge_index(tets, mids);
    let at = |a: usize, b: usize| mid[&[a.min(b), a.max(b)]];
    topology::tet_boundary_faces(nodes, tets)
        .into_iter()
        .map(|[a, b, c]| [a, b, c, at(a, b), at(b, c), at(c, a)])
        .collect()
}

/// The mid-edge node of every edge, by its corner pair (smaller first).
fn mid_edge_index(tets: &[[usize; 4]], mids: &[[usize; 6]]) -> HashMap<[usize; 2], usize> {
    let mut mid = HashMap::with_capacity(tets.len() * 2);
    for (t, m) in tets.iter().zip(mids) {
        for (k, [i, j]) in MID_EDGES.iter().enumerate() {
            mid.insert([t[*i].min(t[*j]), t[*i].max(t[*j])], m[k]);
        }
    }
    mid
}

/// How a six-node face `(a, b, c, ab, bc, ca)` splits into four flat
/// triangles wound as it is, by position in the face: `(a, ab, ca)`,
/// `(ab, b, bc)`, `(ca, bc, c)` and `(ab, bc, ca)`.
pub const FACE_SPLIT: [[usize; 3]; 4] = [[0, 3, 5], [3, 1, 4], [5, 4, 2], [3, 4, 5]];

/// The boundary of a quadratic mesh as triangles wound outward: each
/// boundary face split by [`FACE_SPLIT`].
pub fn split_boundary_faces(
    nodes: &[Vec3],
    tets: &[[usize; 4]],
    mids: &[[usize; 6]],
) -> Vec<[usize; 3]> {
    boundary_faces6(nodes, tets, mids)
        .into_iter()
        .flat_map(|f| FACE_SPLIT.map(|sub| sub.map(|k| f[k])))
        .collect()
}
