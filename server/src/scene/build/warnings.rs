//! What a scene may run but probably should not: each warning is decided
//! from the scene and the system built from it, apart from the assembly,
//! and says what to change.

use crate::mesh::Mesh;
use crate::physics::load::Load;
use crate::physics::system::MechanicalSystem;
use crate::scene::config::SceneConfig;

pub(super) fn scene(
    origin: &str,
    cfg: &SceneConfig,
    mesh: &Mesh,
    system: &MechanicalSystem,
) -> Vec<String> {
    let mut w = Vec::new();
    if cfg.fixed.is_empty() {
        // Nodes fixed for having no mass hold nothing else in place.
        w.push(format!("{origin}: no [[fixed]] nodes: the vessel floats free (rigid motions are unconstrained)"));
    }
    let kind = cfg.model.kind;
    let following = system.loads.iter().any(|l| {
        matches!(
            l,
            Load::Pressure {
                rest_area_normals: None,
                ..
            } | Load::QuadraticPressure {
                rest_loads: None,
                ..
            }
        )
    });
    if kind.linear_strain() && following {
        // A following pressure turns with every wrinkle of the surface;
        // a real wall holds it by the geometric stiffness of its tension,
        // which a linear model does not have. Measured on the shipped
        // carotid surface with bending: 1e106 m after 0.3 s; 0.85 mm with
        // the same load on tensor-mass-stvk, bounded with follow = false
        // (server/tests/it/scene.rs); on the default solid tube at 16 kPa,
        // 2.2e109 m after 0.5 s (docs/stability.md).
        w.push(format!(
            "{origin}: a following pressure (follow = true) on a linear model ({}): it lacks the geometric stiffness of the wall's tension that holds such a load, so wrinkles of a surface that is not a perfect tube grow without bound; leave follow unset (a dead load, the consistent one for linear models) or use a non-linear model (tensor-mass-stvk, fem-corotational)",
            kind.name()
        ));
    }
    if matches!(mesh, Mesh::Tri(_))
        && !cfg.model.bending
        && (!cfg.load.is_empty() || cfg.tool.is_some())
    {
        // A membrane resists stretching only: a tube can ovalise and a
        // flat patch fold without stretching (inextensional modes), so
        // a load that is not perfectly symmetric — any real vessel's
        // surface under pressure — moves them without bound. Measured
        // on the shipped carotid surface under 1 kPa: a median
        // displacement of 28 mm after 0.1 s without bending, 0.59 mm
        // with it (server/tests/it/scene.rs).
        w.push(format!(
            "{origin}: model.bending = false on a triangle (membrane) mesh: a membrane has no stiffness against ovalising or folding, so a load on a surface that is not a perfect tube moves it without bound; set [model] bending = true for real vessel surfaces"
        ));
    }
    w
}
