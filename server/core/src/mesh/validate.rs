//! Mesh validation: what makes a mesh unusable is an error naming the
//! origin (file or generator), the element or node and what is wrong;
//! what is merely suspicious (unused nodes, non-manifold surfaces,
//! a consistently inverted file convention) is a warning.
//!
//! Validation never changes a mesh it rejects; when it accepts one whose
//! every tetrahedron is inverted it returns the reoriented copy.

use super::{topology, Mesh, MeshError, TetMesh, TriMesh};
use crate::{Real, Vec3};

/// Relative size under which an element counts as degenerate: volume over
/// the cube of its longest edge (area over its square for triangles). A
/// regular tetrahedron has 0.118; slivers below 1e-9 would give stiffness
/// ratios no solver survives.
pub const DEGENERATE_RATIO: Real = 1e-9;

/// What validation found acceptable but worth telling.
#[derive(Debug, Clone, PartialEq)]
pub enum MeshWarning {
    UnusedNodes { count: usize, first: usize },
    NonManifoldEdges { count: usize, first: [usize; 2] },
    Reoriented { elements: usize },
}

impl std::fmt::Display for MeshWarning {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            MeshWarning::UnusedNodes { count, first } => write!(
                f,
                "{count} node(s) belong to no element (first: node {first}); they are left fixed in place"
            ),
            MeshWarning::NonManifoldEdges { count, first } => write!(
                f,
                "{count} non-manifold edge(s) (first: nodes {} and {}): surface loads and contact may misbehave there",
                first[0], first[1]
            ),
            MeshWarning::Reoriented { elements } => write!(
                f,
                "all {elements} tetrahedra had negative orientation; reoriented (file convention)"
            ),
        }
    }
}

/// Validates a mesh. `origin` names where it came from (file path or
/// generator) for messages. Returns the (possibly reoriented) mesh.
pub fn validate(origin: &str, mesh: Mesh) -> Result<(Mesh, Vec<MeshWarning>), MeshError> {
    match mesh {
        Mesh::Tet(m) => validate_tet(origin, m).map(|(m, w)| (Mesh::Tet(m), w)),
        Mesh::Tri(m) => validate_tri(origin, m).map(|(m, w)| (Mesh::Tri(m), w)),
    }
}

fn check_nodes(origin: &str, nodes: &[Vec3], n_elements: usize) -> Result<(), MeshError> {
    if nodes.is_empty() {
        return Err(MeshError::invalid(origin, "mesh has no nodes"));
    }
    if n_elements == 0 {
        return Err(MeshError::invalid(origin, "mesh has no elements"));
    }
    for (i, p) in nodes.iter().enumerate() {
        if !p.iter().all(|c| c.is_finite()) {
            return Err(MeshError::invalid(
                origin,
                format!(
                    "node {i} has a non-finite coordinate ({}, {}, {}); expected finite numbers",
                    p.x, p.y, p.z
                ),
            ));
        }
    }
    Ok(())
}

fn check_indices<const N: usize>(
    origin: &str,
    kind: &str,
    elements: &[[usize; N]],
    n_nodes: usize,
) -> Result<Vec<bool>, MeshError> {
    let mut used = vec![false; n_nodes];
    for (e, el) in elements.iter().enumerate() {
        for (k, &i) in el.iter().enumerate() {
            if i >= n_nodes {
                return Err(MeshError::invalid(
                    origin,
                    format!(
                        "{kind} {e}: node index {i} (corner {k}) is out of range; expected < {n_nodes}"
                    ),
                ));
            }
            if el[..k].contains(&i) {
                return Err(MeshError::invalid(
                    origin,
                    format!("{kind} {e} is degenerate: node {i} appears twice in {el:?}"),
                ));
            }
            used[i] = true;
        }
    }
    Ok(used)
}

fn unused_warning(used: &[bool], warnings: &mut Vec<MeshWarning>) {
    let unused: Vec<usize> = (0..used.len()).filter(|&i| !used[i]).collect();
    if let Some(&first) = unused.first() {
        warnings.push(MeshWarning::UnusedNodes {
            count: unused.len(),
            first,
        });
    }
}

fn nonmanifold_warning(tris: &[[usize; 3]], warnings: &mut Vec<MeshWarning>) {
    let mut bad: Vec<[usize; 2]> = topology::edge_use_counts(tris)
        .into_iter()
        .filter(|(_, n)| *n > 2)
        .map(|(e, _)| e)
        .collect();
    bad.sort_unstable();
    if let Some(&first) = bad.first() {
        warnings.push(MeshWarning::NonManifoldEdges {
            count: bad.len(),
            first,
        });
    }
}

/// Validates a tetrahedral mesh (see module docs).
pub fn validate_tet(
    origin: &str,
    mut m: TetMesh,
) -> Result<(TetMesh, Vec<MeshWarning>), MeshError> {
    let mut warnings = Vec::new();
    check_nodes(origin, &m.nodes, m.tets.len())?;
    let mut used = check_indices(origin, "tetrahedron", &m.tets, m.nodes.len())?;
    if m.order() == 2 {
        let used10 = check_indices(origin, "tetrahedron", &m.elements10(), m.nodes.len())?;
        used.iter_mut().zip(used10).for_each(|(u, v)| *u |= v);
    }
    let mut negative = Vec::new();
    for (e, &t) in m.tets.iter().enumerate() {
        let p = t.map(|i| m.nodes[i]);
        let mut lmax: Real = 0.0;
        for a in 0..4 {
            for b in a + 1..4 {
                lmax = lmax.max((p[a] - p[b]).norm());
            }
        }
        let v = m.signed_volume(e);
        if v.abs() <= DEGENERATE_RATIO * lmax.powi(3) || lmax == 0.0 {
            return Err(MeshError::invalid(
                origin,
                format!(
                    "tetrahedron {e} {t:?} is degenerate: volume {v:.3e} for longest edge {lmax:.3e} \
                     (expected volume > {DEGENERATE_RATIO:e} × edge³)"
                ),
            ));
        }
        if v < 0.0 {
            negative.push(e);
        }
    }
    if !negative.is_empty() {
        if negative.len() == m.tets.len() {
            for t in m.tets.iter_mut() {
                t.swap(2, 3);
            }
            // Corners 2 and 3 swapped: edges 12 ↔ 13 and 02 ↔ 03.
            for mid in m.mid_edges.iter_mut().flatten() {
                mid.swap(1, 4);
                mid.swap(2, 3);
            }
            warnings.push(MeshWarning::Reoriented {
                elements: negative.len(),
            });
        } else {
            let e = if negative.len() * 2 < m.tets.len() {
                negative[0]
            } else {
                (0..m.tets.len())
                    .find(|e| !negative.contains(e))
                    .unwrap_or(0)
            };
            return Err(MeshError::invalid(
                origin,
                format!(
                    "tetrahedron {e} {:?} is inverted: its orientation (volume {:.3e}) disagrees with \
                     {} of the mesh's {} tetrahedra; expected one consistent orientation",
                    m.tets[e],
                    m.signed_volume(e),
                    negative.len().max(m.tets.len() - negative.len()),
                    m.tets.len()
                ),
            ));
        }
    }
    check_curved(origin, &m)?;
    unused_warning(&used, &mut warnings);
    nonmanifold_warning(&m.boundary_faces(), &mut warnings);
    Ok((m, warnings))
}

/// A quadratic element must map onto its shape without folding: `det J`
/// positive at every quadrature point (a mid-edge node moved too far off
/// its edge folds the element even when its corners are well oriented).
fn check_curved(origin: &str, m: &TetMesh) -> Result<(), MeshError> {
    for (e, el) in m.elements10().iter().enumerate() {
        let p = el.map(|i| m.nodes[i]);
        if let Err(det) = super::tet10_shape::quadrature(&p) {
            return Err(MeshError::invalid(
                origin,
                format!(
                    "quadratic tetrahedron {e} {el:?} folds: det J = {det:.3e} at a quadrature point \
                     (expected > 0; a mid-edge node lies too far off its edge)"
                ),
            ));
        }
    }
    Ok(())
}

/// Validates a triangle mesh (see module docs).
pub fn validate_tri(origin: &str, m: TriMesh) -> Result<(TriMesh, Vec<MeshWarning>), MeshError> {
    let mut warnings = Vec::new();
    check_nodes(origin, &m.nodes, m.tris.len())?;
    let used = check_indices(origin, "triangle", &m.tris, m.nodes.len())?;
    for (e, &t) in m.tris.iter().enumerate() {
        let p = t.map(|i| m.nodes[i]);
        let lmax = (p[0] - p[1])
            .norm()
            .max((p[1] - p[2]).norm())
            .max((p[2] - p[0]).norm());
        let a = m.area(e);
        if a <= DEGENERATE_RATIO * lmax * lmax || lmax == 0.0 {
            return Err(MeshError::invalid(
                origin,
                format!(
                    "triangle {e} {t:?} is degenerate: area {a:.3e} for longest edge {lmax:.3e} \
                     (expected area > {DEGENERATE_RATIO:e} × edge²)"
                ),
            ));
        }
    }
    unused_warning(&used, &mut warnings);
    nonmanifold_warning(&m.tris, &mut warnings);
    Ok((m, warnings))
}
