//! Cleaning a segmented lumen surface before it is given a wall.
//!
//! Segmentation exports (STL from 3D Slicer, VMTK, SimVascular) repeat
//! vertices per triangle, carry zero-area and duplicated triangles, and
//! wind some parts inward and some outward. The wall is extruded along the
//! surface's normals, so before that the surface must be one consistently
//! wound 2-manifold (with boundary) whose normals point away from the
//! lumen. What cannot be mended here (an edge of three or more triangles,
//! a vertex where two fans touch) is an error naming where it is.

use crate::mesh::orient::lumen_winding;
use crate::mesh::topology::{edge_connected_parts, UnionFind};
use crate::mesh::TriMesh;
use crate::{Real, Vec3};
use std::collections::{HashMap, HashSet};

/// Vertices closer than this fraction of the bounding box's diagonal are
/// one vertex: far below any segmentation's voxel (1e-6 of a 100 mm box
/// is 0.1 µm), far above the round-off of a float32 STL (1e-7 relative).
pub const WELD_FRACTION: Real = 1e-6;

/// What [`clean`] changed and found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CleanReport {
    /// Vertices merged into another within the weld tolerance.
    pub welded: usize,
    /// Triangles dropped for repeating a vertex or having no area.
    pub degenerate: usize,
    /// Triangles dropped for repeating another's vertices.
    pub duplicates: usize,
    /// Vertices dropped because no triangle used them.
    pub unused: usize,
    /// Triangles reversed so that every normal points away from the lumen.
    pub reversed: usize,
    /// Connected parts of the surface.
    pub parts: usize,
    /// Parts without an inside (flat patches): extruded along the file's
    /// winding.
    pub undecided_parts: usize,
}

/// A surface that cannot be given a wall, and where.
#[derive(Debug, Clone, PartialEq)]
pub enum CleanError {
    Empty,
    NonManifoldEdges { count: usize, first: [Vec3; 2] },
    NonManifoldVertices { count: usize, first: Vec3 },
}

impl std::fmt::Display for CleanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CleanError::Empty => write!(f, "no triangle with an area is left after cleaning"),
            CleanError::NonManifoldEdges { count, first: [a, b] } => write!(
                f,
                "{count} edge(s) shared by three or more triangles (first from ({}, {}, {}) to ({}, {}, {})); a wall needs a 2-manifold surface: repair it (e.g. MeshLab's 'Repair non-manifold edges') and try again",
                a.x, a.y, a.z, b.x, b.y, b.z
            ),
            CleanError::NonManifoldVertices { count, first: p } => write!(
                f,
                "{count} vertex/vertices where separate fans of triangles touch (first at ({}, {}, {})); a wall needs a 2-manifold surface: split them and try again",
                p.x, p.y, p.z
            ),
        }
    }
}

/// The cleaned surface (welded, without degenerate, duplicate or unused
/// parts, wound away from the lumen) and what was done.
pub fn clean(surface: &TriMesh) -> Result<(TriMesh, CleanReport), CleanError> {
    let mut report = CleanReport::default();
    let (nodes, map) = weld(&surface.nodes, weld_tolerance(&surface.nodes));
    report.welded = surface.nodes.len() - nodes.len();
    let tris = usable_triangles(
        &nodes,
        surface.tris.iter().map(|t| t.map(|i| map[i])),
        &mut report,
    );
    let (nodes, tris, unused) = drop_unused(nodes, tris);
    report.unused = unused;
    if tris.is_empty() {
        return Err(CleanError::Empty);
    }
    check_manifold(&nodes, &tris)?;
    let winding = lumen_winding(&nodes, &tris);
    report.parts = parts(&tris);
    report.undecided_parts = winding.undecided_parts;
    // `flip` turns a normal towards the lumen; a wall grows away from it,
    // so a triangle is reversed exactly when lumen_winding would keep it.
    // A part with no inside keeps the file's majority winding: exported
    // surfaces wind away from the lumen.
    let reverse: Vec<bool> = (0..tris.len())
        .map(|t| winding.flip[t] == winding.undecided[t])
        .collect();
    report.reversed = reverse.iter().filter(|&&r| r).count();
    let tris: Vec<[usize; 3]> = tris
        .iter()
        .zip(&reverse)
        .map(|(&[a, b, c], &r)| if r { [a, c, b] } else { [a, b, c] })
        .collect();
    Ok((TriMesh::new(nodes, tris), report))
}

/// [`WELD_FRACTION`] of the bounding box's diagonal.
fn weld_tolerance(nodes: &[Vec3]) -> Real {
    let (lo, hi) = bounds(nodes);
    WELD_FRACTION * (hi - lo).norm()
}

pub(crate) fn bounds(nodes: &[Vec3]) -> (Vec3, Vec3) {
    let mut lo = Vec3::repeat(Real::INFINITY);
    let mut hi = Vec3::repeat(Real::NEG_INFINITY);
    for p in nodes {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    (lo, hi)
}

/// Merges vertices within `tol` of an earlier kept one (a hash grid of
/// cell `tol`, searched in the 27 cells around). Returns the kept vertices
/// and each input vertex's index among them.
fn weld(nodes: &[Vec3], tol: Real) -> (Vec<Vec3>, Vec<usize>) {
    if !(tol > 0.0) {
        return (nodes.to_vec(), (0..nodes.len()).collect());
    }
    let cell = |p: &Vec3| {
        [
            (p.x / tol).floor() as i64,
            (p.y / tol).floor() as i64,
            (p.z / tol).floor() as i64,
        ]
    };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::with_capacity(nodes.len());
    let mut kept: Vec<Vec3> = Vec::with_capacity(nodes.len());
    let mut map = Vec::with_capacity(nodes.len());
    for p in nodes {
        let c = cell(p);
        let mut found = None;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                        if let Some(&k) = list.iter().find(|&&k| (kept[k] - p).norm() <= tol) {
                            found = Some(k);
                            break 'search;
                        }
                    }
                }
            }
        }
        let k = found.unwrap_or_else(|| {
            kept.push(*p);
            grid.entry(c).or_default().push(kept.len() - 1);
            kept.len() - 1
        });
        map.push(k);
    }
    (kept, map)
}

/// Triangles with three distinct vertices and an area, each vertex set once.
fn usable_triangles(
    nodes: &[Vec3],
    tris: impl Iterator<Item = [usize; 3]>,
    report: &mut CleanReport,
) -> Vec<[usize; 3]> {
    let mut seen = HashSet::new();
    let mut out = Vec::new();
    for t in tris {
        let [a, b, c] = t.map(|i| nodes[i]);
        let longest = (b - a).norm().max((c - b).norm()).max((a - c).norm());
        let twice_area = (b - a).cross(&(c - a)).norm();
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || !(twice_area > 1e-12 * longest * longest)
        {
            report.degenerate += 1;
            continue;
        }
        let mut key = t;
        key.sort_unstable();
        if !seen.insert(key) {
            report.duplicates += 1;
            continue;
        }
        out.push(t);
    }
    out
}

/// Renumbers the vertices the triangles use, in their order; returns how
/// many were dropped.
fn drop_unused(nodes: Vec<Vec3>, tris: Vec<[usize; 3]>) -> (Vec<Vec3>, Vec<[usize; 3]>, usize) {
    let mut new_index = vec![usize::MAX; nodes.len()];
    let mut kept = Vec::new();
    for t in &tris {
        for &i in t {
            if new_index[i] == usize::MAX {
                new_index[i] = kept.len();
                kept.push(nodes[i]);
            }
        }
    }
    let dropped = nodes.len() - kept.len();
    let tris = tris.iter().map(|t| t.map(|i| new_index[i])).collect();
    (kept, tris, dropped)
}

/// Every edge in at most two triangles and every vertex's triangles one fan.
fn check_manifold(nodes: &[Vec3], tris: &[[usize; 3]]) -> Result<(), CleanError> {
    let counts = crate::mesh::topology::edge_use_counts(tris);
    let mut bad: Vec<[usize; 2]> = counts
        .iter()
        .filter(|(_, &n)| n > 2)
        .map(|(e, _)| *e)
        .collect();
    if !bad.is_empty() {
        bad.sort_unstable();
        return Err(CleanError::NonManifoldEdges {
            count: bad.len(),
            first: [nodes[bad[0][0]], nodes[bad[0][1]]],
        });
    }
    let mut around: Vec<Vec<[usize; 2]>> = vec![Vec::new(); nodes.len()];
    for t in tris {
        for k in 0..3 {
            around[t[k]].push([t[(k + 1) % 3], t[(k + 2) % 3]]);
        }
    }
    let pinched: Vec<usize> = (0..nodes.len()).filter(|&v| fans(&around[v]) > 1).collect();
    if let Some(&first) = pinched.first() {
        return Err(CleanError::NonManifoldVertices {
            count: pinched.len(),
            first: nodes[first],
        });
    }
    Ok(())
}

/// How many fans the triangles around a vertex form (each given by its two
/// other vertices; two are in one fan when they share one).
fn fans(opposite: &[[usize; 2]]) -> usize {
    let n = opposite.len();
    let mut sets = UnionFind::new(n);
    for i in 0..n {
        for j in i + 1..n {
            if opposite[i].iter().any(|v| opposite[j].contains(v)) {
                sets.union(i, j);
            }
        }
    }
    (0..n).filter(|&i| sets.root(i) == i).count()
}

/// Connected parts of a surface (triangles sharing an edge).
fn parts(tris: &[[usize; 3]]) -> usize {
    let part = edge_connected_parts(tris, |_, _| true);
    (0..tris.len()).filter(|&f| part[f] == f).count()
}
