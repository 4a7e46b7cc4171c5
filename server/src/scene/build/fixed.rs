//! `[[fixed]]` sets → the constrained nodes and axes. Nodes in no element
//! have no mass and are fixed too (an implicit step cannot move them).

use super::{non_empty, SceneError};
use crate::mesh::Mesh;
use crate::physics::constraint::FixedNodes;
use crate::scene::config::{Axis, FixedConfig};
use crate::scene::select::select;
use crate::Real;

pub(super) fn build(
    origin: &str,
    sets: &[FixedConfig],
    mesh: &Mesh,
    unit: Real,
    masses: &[Real],
) -> Result<FixedNodes, SceneError> {
    let mut fixed = FixedNodes::none(masses.len());
    for (k, f) in sets.iter().enumerate() {
        let field = format!("fixed[{k}].select");
        let nodes = non_empty(origin, &field, select(&f.select, mesh, unit), &f.select)?;
        fixed.fix(&nodes, axes(f.axes.as_deref()));
    }
    let massless: Vec<usize> = (0..masses.len()).filter(|&i| masses[i] <= 0.0).collect();
    if !massless.is_empty() {
        fixed.fix(&massless, [true; 3]);
    }
    Ok(fixed)
}

/// The axes a set holds: all when none are named.
fn axes(list: Option<&[Axis]>) -> [bool; 3] {
    let Some(list) = list else {
        return [true; 3];
    };
    let mut a = [false; 3];
    for ax in list {
        a[match ax {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }] = true;
    }
    a
}
