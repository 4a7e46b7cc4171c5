//! The wall's properties on each element: `[material]`'s numbers, or the
//! mesh file's arrays where a property names one (`{ array, scale }`). A
//! point array gives an element the mean of its corner nodes' values (the
//! mean of the linear interpolant; a quadratic element's mid-edge values
//! are not used, so a property never turns negative inside an element); a
//! cell array gives each element its own value. Every element value is
//! checked against the range the field can run with, and the first one
//! out of it is named with its element, nodes and array.

use super::mesh::Mechanical;
use super::{invalid, SceneError};
use crate::limits::{self, Range};
use crate::mesh::DataArray;
use crate::mesh::Mesh;
use crate::physics::material::ElementMaterial;
use crate::physics::per_element::PerElement;
use crate::scene::config::{ArrayProperty, MaterialConfig, Property};
use crate::Real;

/// Each element's Young's modulus, density and (membranes) thickness.
pub(super) fn resolve(
    origin: &str,
    m: &MaterialConfig,
    source: &Mechanical,
) -> Result<ElementMaterial, SceneError> {
    let field = |name: &str, p: &Property, range: Range| {
        property(origin, &format!("material.{name}"), p, source, range)
    };
    Ok(ElementMaterial {
        young_modulus: field("young_modulus", &m.young_modulus, limits::YOUNG_MODULUS)?,
        poisson_ratio: m.poisson_ratio,
        density: field("density", &m.density, limits::DENSITY)?,
        thickness: match &m.thickness {
            None => None,
            Some(t) => Some(field("thickness", t, limits::THICKNESS)?),
        },
    })
}

/// One property on every element.
fn property(
    origin: &str,
    field: &str,
    p: &Property,
    source: &Mechanical,
    range: Range,
) -> Result<PerElement<Real>, SceneError> {
    let a = match p {
        // Checked against `range` with the scene (`check::material`).
        Property::Value(v) => return Ok(PerElement::All(*v)),
        Property::Array(a) => a,
    };
    let err = |msg: String| invalid(origin, field, msg);
    let (array, on_points) = find(a, source).map_err(err)?;
    let mesh = &source.mesh;
    let file = &source.source;
    let n = mesh.num_elements();
    let mut values = Vec::with_capacity(n);
    for e in 0..n {
        let v = if on_points {
            let corners = corners(mesh, e);
            if let Some(&i) = corners.iter().find(|&&i| !array.values[i].is_finite()) {
                return Err(err(format!(
                    "{file}: point array '{}' has {} at node {i} (of element {e}); expected a finite value at every node of an element (a node the file gives no value counts as NaN)",
                    a.array, array.values[i]
                )));
            }
            corners.iter().map(|&i| array.values[i]).sum::<Real>() / corners.len() as Real
        } else {
            array.values[e]
        };
        let v = v * a.scale;
        if let Err(why) = range.check(v) {
            let from = if on_points {
                let nodes: Vec<String> = corners(mesh, e)
                    .iter()
                    .map(|&i| format!("{i}: {}", array.values[i]))
                    .collect();
                format!(
                    "the mean of point array '{}' at its nodes ({})",
                    a.array,
                    nodes.join(", ")
                )
            } else {
                format!("cell array '{}' = {}", a.array, array.values[e])
            };
            return Err(err(format!(
                "{file}: element {e} gets {why} (from {from}, times scale {})",
                a.scale
            )));
        }
        values.push(v);
    }
    Ok(PerElement::Each(values))
}

/// The scalar array `a` names, and whether it is point data (else cell
/// data); an error says what the file has instead.
fn find<'a>(a: &ArrayProperty, source: &'a Mechanical) -> Result<(&'a DataArray, bool), String> {
    let file = &source.source;
    let points = source
        .arrays
        .point_data
        .iter()
        .filter(|d| d.name == a.array);
    let cells = source.arrays.cell_data.iter().filter(|d| d.name == a.array);
    let found: Vec<(&DataArray, bool)> = points
        .map(|d| (d, true))
        .chain(cells.map(|d| (d, false)))
        .collect();
    match found.as_slice() {
        [] => Err(format!(
            "array '{}' is not in {file}; {}",
            a.array,
            available(source)
        )),
        [(d, on_points)] if d.components == 1 => Ok((d, *on_points)),
        [(d, on_points)] => Err(format!(
            "{file}: {} array '{}' has {} components; expected a scalar array (1 component)",
            if *on_points { "point" } else { "cell" },
            a.array,
            d.components
        )),
        more => Err(format!(
            "{file} has {} arrays named '{}' (point and cell data, or several time steps); expected exactly one",
            more.len(),
            a.array
        )),
    }
}

/// What arrays the mesh has, for an error about one it lacks.
fn available(source: &Mechanical) -> String {
    let names: Vec<String> = source
        .arrays
        .point_data
        .iter()
        .map(|d| format!("point '{}'", d.name))
        .chain(
            source
                .arrays
                .cell_data
                .iter()
                .map(|d| format!("cell '{}'", d.name)),
        )
        .collect();
    let mut out = if names.is_empty() {
        "it has no data arrays (arrays are read from .vtu/.vtp <PointData>/<CellData>, legacy .vtk POINT_DATA/CELL_DATA and Gmsh $NodeData/$ElementData)".to_string()
    } else {
        format!("its arrays are {}", names.join(", "))
    };
    if let Some(why) = &source.arrays.unreadable {
        out.push_str(&format!("; some of its data could not be read: {why}"));
    }
    out
}

/// The corner nodes of element `e`.
fn corners(mesh: &Mesh, e: usize) -> Vec<usize> {
    match mesh {
        Mesh::Tet(t) => t.tets[e].to_vec(),
        Mesh::Tri(t) => t.tris[e].to_vec(),
    }
}
