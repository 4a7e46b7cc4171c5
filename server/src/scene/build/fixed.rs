//! `[[fixed]]` sets → the constrained nodes and axes. Nodes in no element
//! have no mass and are fixed too (an implicit step cannot move them).

use super::{invalid, non_empty, SceneError};
use crate::mesh::{Mesh, NodeGroup};
use crate::physics::constraint::FixedNodes;
use crate::physics::schedule::{Motion, MovingClamp};
use crate::scene::config::{Axis, FixedConfig, MotionConfig};
use crate::scene::select::select;
use crate::scene::SceneFiles;
use crate::{Real, Vec3};

/// The fixed nodes, and the sets among them that move.
pub(super) fn build(
    origin: &str,
    sets: &[FixedConfig],
    mesh: &Mesh,
    groups: &[NodeGroup],
    unit: Real,
    files: &dyn SceneFiles,
    masses: &[Real],
) -> Result<(FixedNodes, Vec<MovingClamp>), SceneError> {
    let mut fixed = FixedNodes::none(masses.len());
    let mut moving = Vec::new();
    for (k, f) in sets.iter().enumerate() {
        let field = format!("fixed[{k}].select");
        let nodes = non_empty(
            origin,
            &field,
            select(&f.select, mesh, groups, unit),
            &f.select,
        )?;
        let held = axes(f.axes.as_deref());
        fixed.fix(&nodes, held);
        if let Some(m) = &f.motion {
            moving.push(clamp(origin, k, m, nodes, held, mesh, unit, files)?);
        }
    }
    let massless: Vec<usize> = (0..masses.len()).filter(|&i| masses[i] <= 0.0).collect();
    if !massless.is_empty() {
        fixed.fix(&massless, [true; 3]);
    }
    Ok((fixed, moving))
}

/// A moving set: its motion read, its pivot in metres.
#[allow(clippy::too_many_arguments)]
fn clamp(
    origin: &str,
    k: usize,
    m: &MotionConfig,
    nodes: Vec<usize>,
    held: [bool; 3],
    mesh: &Mesh,
    unit: Real,
    files: &dyn SceneFiles,
) -> Result<MovingClamp, SceneError> {
    let rest = mesh.nodes();
    let motion = match (&m.file, m.velocity) {
        (Some(file), _) => Motion::Trace(
            files
                .trace(file)
                .map_err(|e| invalid(origin, format!("fixed[{k}].motion.file"), e))?,
        ),
        (None, Some(v)) => Motion::Velocity(Vec3::from(v)),
        (None, None) => unreachable!("check::scene requires one motion source"),
    };
    let pivot = match m.pivot {
        Some(p) => Vec3::from(p) * unit,
        None => nodes.iter().map(|&i| rest[i]).sum::<Vec3>() / nodes.len() as Real,
    };
    Ok(MovingClamp::new(nodes, held, rest, pivot, motion))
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
