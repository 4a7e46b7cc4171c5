//! A simulation-ready vessel wall from a segmented lumen surface (what 3D
//! Slicer, VMTK or SimVascular export): cleaned ([`clean`]), optionally
//! remeshed to a target edge length ([`remesh`]), its open rims found and
//! named ([`rims`]), grown outward into prism layers split into
//! tetrahedra ([`extrude`]), made quadratic if asked, and measured
//! ([`quality`]). `vesseld mesh wall` writes the result as Gmsh 4.1 with a
//! physical group per rim and for the inner and outer surfaces.

pub mod clean;
pub mod extrude;
pub mod intersect;
pub mod quality;
pub mod remesh;
pub mod rims;

pub use clean::{CleanError, CleanReport};
pub use quality::TetQuality;
pub use rims::Rim;

use super::DataArray;
use super::{quadratic, TetMesh, TriMesh};
use crate::{Real, Vec3};
use std::collections::HashMap;

/// How the wall is made. Lengths are in the surface's own unit.
#[derive(Debug, Clone)]
pub struct WallSpec {
    /// The wall's thickness at each vertex of the input surface, or one for all.
    pub thickness: Thickness,
    /// Prism layers through the wall (≥ 1).
    pub layers: usize,
    /// 1: linear tetrahedra; 2: 10-node tetrahedra (mid-edge nodes on the
    /// straight edges: a segmentation has no truer geometry to put them on).
    pub order: u8,
    /// Remesh the surface to edges of about this length first.
    pub target_edge: Option<Real>,
    /// Scalar point arrays of the input surface (e.g. a segmentation's
    /// stiffness or wall thickness) to carry onto the wall's nodes.
    pub point_arrays: Vec<DataArray>,
}

#[derive(Debug, Clone)]
pub enum Thickness {
    Uniform(Real),
    /// One value per vertex of the input surface (e.g. a segmentation's
    /// wall-thickness point array), carried to the remeshed surface by
    /// interpolation at each new vertex's closest point.
    PerVertex(Vec<Real>),
}

/// A boundary part of the wall, by name, with its faces (3 or 6 nodes).
#[derive(Debug, Clone)]
pub struct FaceGroup {
    pub name: String,
    pub faces: Faces,
}

#[derive(Debug, Clone)]
pub enum Faces {
    Linear(Vec<[usize; 3]>),
    Quadratic(Vec<[usize; 6]>),
}

impl Faces {
    /// The group's nodes, sorted.
    pub fn nodes(&self) -> Vec<usize> {
        let mut v: Vec<usize> = match self {
            Faces::Linear(f) => f.iter().flatten().copied().collect(),
            Faces::Quadratic(f) => f.iter().flatten().copied().collect(),
        };
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// The wall and what making it found.
#[derive(Debug, Clone)]
pub struct Wall {
    /// The lumen surface the wall was grown from (cleaned, remeshed).
    pub surface: TriMesh,
    pub clean: CleanReport,
    /// Triangles of the cleaned surface before remeshing, when it was.
    pub remeshed_from: Option<usize>,
    pub rims: Vec<Rim>,
    pub mesh: TetMesh,
    /// `rim_0`, `rim_1`, … (largest first), `inner`, `outer`.
    pub groups: Vec<FaceGroup>,
    pub quality: TetQuality,
    /// The surface's area times the thickness: what the wall's volume
    /// would be on a flat surface.
    pub nominal_volume: Real,
    /// Surface vertices where the wall had to be thinned, and the least
    /// fraction of the thickness any got.
    pub thinned: usize,
    pub min_thickness_fraction: Real,
    /// [`WallSpec::point_arrays`] on the wall's nodes: each node takes the
    /// value at its surface vertex (every layer alike), a mid-edge node the
    /// mean of its edge's ends.
    pub point_data: Vec<DataArray>,
}

/// Why no wall could be made.
#[derive(Debug, Clone, PartialEq)]
pub enum WallError {
    /// The surface or the settings cannot give a wall, and why.
    Invalid(String),
    /// The lumen surface itself intersects near `near` (in the surface's
    /// unit): a segmentation's defect, which a remesh may smooth away, so
    /// a caller that can remesh is told which (`vesseld mesh wall`).
    LumenSelfIntersection { near: Vec3 },
}

impl std::fmt::Display for WallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            WallError::Invalid(why) => f.write_str(why),
            WallError::LumenSelfIntersection { near } => write!(
                f,
                "the lumen surface intersects itself near {}; repair the segmentation first",
                point_text(near)
            ),
        }
    }
}

/// A point of a surface as a person reads it: every coordinate to the
/// same decimals, four significant digits of the largest
/// (`(0.84, -45.89, 5.01)` for a carotid in mm, `(0.00084, -0.04589,
/// 0.00501)` in m), not the float's seventeen.
pub fn point_text(p: &Vec3) -> String {
    let largest = p.iter().fold(0.0, |m: Real, c| m.max(c.abs()));
    let decimals = if largest > 0.0 {
        (3 - largest.log10().floor() as i32).max(0) as usize
    } else {
        0
    };
    format!("({:.d$}, {:.d$}, {:.d$})", p.x, p.y, p.z, d = decimals)
}

/// Checks `spec` for what no surface can satisfy.
pub fn check_spec(spec: &WallSpec) -> Result<(), WallError> {
    match &spec.thickness {
        Thickness::Uniform(t) if !(*t > 0.0 && t.is_finite()) => {
            return Err(WallError::Invalid(format!(
                "thickness = {t}: expected a positive length"
            )))
        }
        Thickness::PerVertex(v) => {
            if let Some((i, t)) = v
                .iter()
                .enumerate()
                .find(|(_, t)| !(**t > 0.0 && t.is_finite()))
            {
                return Err(WallError::Invalid(format!(
                    "thickness at vertex {i} = {t}: expected a positive length at every vertex"
                )));
            }
        }
        Thickness::Uniform(_) => {}
    }
    if spec.layers == 0 {
        return Err(WallError::Invalid("layers = 0: expected at least 1".into()));
    }
    if !matches!(spec.order, 1 | 2) {
        return Err(WallError::Invalid(format!(
            "order = {}: expected 1 (linear) or 2 (quadratic)",
            spec.order
        )));
    }
    Ok(())
}

/// The cleaned (and, if asked, remeshed) lumen surface and its rims: what
/// a wall is grown from, and what a membrane model uses directly. The
/// target edge is checked here, the one way both reach the remesher.
pub fn prepare(
    surface: &TriMesh,
    target_edge: Option<Real>,
) -> Result<(TriMesh, CleanReport, Option<usize>, Vec<Rim>), WallError> {
    if let Some(l) = target_edge {
        if !(l > 0.0 && l.is_finite()) {
            return Err(WallError::Invalid(format!(
                "target edge = {l}: expected a positive length"
            )));
        }
    }
    let (cleaned, report) = clean::clean(surface).map_err(|e| WallError::Invalid(e.to_string()))?;
    let (surface, remeshed_from) = match target_edge {
        Some(l) => (remesh::remesh(&cleaned, l), Some(cleaned.tris.len())),
        None => (cleaned, None),
    };
    let rims = rims::rims(&surface);
    Ok((surface, report, remeshed_from, rims))
}

/// Makes the wall.
pub fn build(input: &TriMesh, spec: &WallSpec) -> Result<Wall, WallError> {
    check_spec(spec)?;
    if let Thickness::PerVertex(v) = &spec.thickness {
        if v.len() != input.nodes.len() {
            return Err(WallError::Invalid(format!(
                "{} thickness values for {} surface vertices; expected one per vertex",
                v.len(),
                input.nodes.len()
            )));
        }
    }
    let (surface, clean, remeshed_from, rims) = prepare(input, spec.target_edge)?;
    let thickness = match &spec.thickness {
        Thickness::Uniform(t) => vec![*t; surface.nodes.len()],
        Thickness::PerVertex(v) => transfer(input, v, &surface.nodes)?,
    };
    let on_surface = carry(input, &spec.point_arrays, &surface)?;
    let ex = extrude::extrude(&surface, &rims, &thickness, spec.layers)?;
    let nominal_volume: Real = surface
        .tris
        .iter()
        .enumerate()
        .map(|(e, t)| surface.area(e) * t.iter().map(|&v| thickness[v]).sum::<Real>() / 3.0)
        .sum();
    let quality = quality::tet_quality(&ex.nodes, ex.tets.iter().copied());
    if quality.inverted > 0 {
        return Err(WallError::Invalid(format!(
            "{} of {} tetrahedra are inverted after extrusion",
            quality.inverted, quality.elements
        )));
    }
    let mut named: Vec<(String, Vec<[usize; 3]>)> = ex
        .rims
        .iter()
        .enumerate()
        .map(|(k, f)| (format!("rim_{k}"), f.clone()))
        .collect();
    named.push(("inner".into(), ex.inner.clone()));
    named.push(("outer".into(), ex.outer.clone()));
    let (mesh, groups) = if spec.order == 2 {
        quadratic_wall(ex.nodes, &ex.tets, named)
    } else {
        let groups = named
            .into_iter()
            .map(|(name, f)| FaceGroup {
                name,
                faces: Faces::Linear(f),
            })
            .collect();
        (TetMesh::new(ex.nodes, ex.tets), groups)
    };
    let point_data = on_surface
        .iter()
        .map(|a| on_wall_nodes(a, &mesh, surface.nodes.len()))
        .collect();
    Ok(Wall {
        surface,
        clean,
        remeshed_from,
        rims,
        mesh,
        groups,
        quality,
        nominal_volume,
        thinned: ex.thinned,
        min_thickness_fraction: ex.min_offset_fraction,
        point_data,
    })
}

/// Scalar point arrays of `input` on the vertices of `surface` (the
/// cleaned, perhaps remeshed, `input`): interpolated at each vertex's
/// closest point of `input`, as the thickness is.
pub fn carry(
    input: &TriMesh,
    arrays: &[DataArray],
    surface: &TriMesh,
) -> Result<Vec<DataArray>, WallError> {
    arrays
        .iter()
        .map(|a| {
            if a.components != 1 || a.values.len() != input.nodes.len() {
                return Err(WallError::Invalid(format!(
                    "point array '{}': {} values of {} components for {} vertices; expected one scalar per vertex",
                    a.name,
                    a.values.len(),
                    a.components,
                    input.nodes.len()
                )));
            }
            Ok(DataArray {
                name: a.name.clone(),
                components: 1,
                values: transfer(input, &a.values, &surface.nodes)
                    .map_err(|e| WallError::Invalid(format!("point array '{}': {e}", a.name)))?,
            })
        })
        .collect()
}

/// A surface array on the wall's nodes: layer `k`'s copy of vertex `v`
/// (node `k n + v`) takes its value; a mid-edge node its edge's mean.
fn on_wall_nodes(a: &DataArray, mesh: &TetMesh, n: usize) -> DataArray {
    // Mid-edge nodes (past the layers' copies) are set from their corners.
    let mut values: Vec<Real> = (0..mesh.nodes.len())
        .map(|i| a.values.get(i % n).copied().unwrap_or(Real::NAN))
        .collect();
    for e in mesh.elements10() {
        for (k, [i, j]) in quadratic::MID_EDGES.iter().enumerate() {
            values[e[4 + k]] = 0.5 * (values[e[*i]] + values[e[*j]]);
        }
    }
    DataArray {
        name: a.name.clone(),
        components: 1,
        values,
    }
}

/// `values` (per vertex of `input`) at `points` on it: interpolated in the
/// input triangle closest to each point.
fn transfer(
    input: &TriMesh,
    values: &[Real],
    points: &[crate::Vec3],
) -> Result<Vec<Real>, WallError> {
    // A cell of the longest edge holds every point's closest triangle nearby.
    let cell = input
        .edges()
        .iter()
        .map(|&[i, j]| (input.nodes[i] - input.nodes[j]).norm())
        .fold(0.0, Real::max);
    let grid = remesh::Projector::new(input, cell);
    points
        .iter()
        .map(|&p| {
            let (f, q) = grid.closest(p).ok_or_else(|| {
                WallError::Invalid(format!(
                    "no input triangle near ({}, {}, {}) to take the thickness from",
                    p.x, p.y, p.z
                ))
            })?;
            let (t, w) = grid.weights(f, q);
            Ok((0..3).map(|k| w[k] * values[t[k]]).sum())
        })
        .collect()
}

/// Mid-edge nodes at the edges' middles, and the groups' faces with theirs.
fn quadratic_wall(
    mut nodes: Vec<crate::Vec3>,
    tets: &[[usize; 4]],
    named: Vec<(String, Vec<[usize; 3]>)>,
) -> (TetMesh, Vec<FaceGroup>) {
    let corners = nodes.clone();
    let mids = quadratic::elevate(&mut nodes, tets, |a, b| 0.5 * (corners[a] + corners[b]));
    let mut at: HashMap<[usize; 2], usize> = HashMap::with_capacity(tets.len() * 2);
    for (t, m) in tets.iter().zip(&mids) {
        for (k, [i, j]) in quadratic::MID_EDGES.iter().enumerate() {
            at.insert([t[*i].min(t[*j]), t[*i].max(t[*j])], m[k]);
        }
    }
    let mid = |a: usize, b: usize| at[&[a.min(b), a.max(b)]];
    let groups = named
        .into_iter()
        .map(|(name, faces)| FaceGroup {
            name,
            faces: Faces::Quadratic(
                faces
                    .iter()
                    .map(|&[a, b, c]| [a, b, c, mid(a, b), mid(b, c), mid(c, a)])
                    .collect(),
            ),
        })
        .collect();
    let elements = quadratic::elements10(tets, &mids);
    (TetMesh::quadratic(nodes, &elements), groups)
}
