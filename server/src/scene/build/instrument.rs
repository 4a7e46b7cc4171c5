//! `[[instrument]]` tables → the scene's instruments in its wall
//! ([`InVessel`]): each one's datasheet as a rod, its introducer at a rim
//! of the mesh (or a given point), a guidewire `inside` a catheter paired
//! with it, their drives' bounds. The tables' numbers were checked by
//! `check::instruments`; what needs the mesh (a rim's name) is checked
//! here.

use nalgebra::SymmetricEigen;

use super::{invalid, SceneError};
use crate::collision::CollisionSurface;
use crate::instrument::{
    Body, Concentric, ContactStiffness, Deployed, DistalSegment, InVessel, InstrumentSetup,
    InstrumentSpec, Introducer, JointLimits, LumenWall, PreShape, RodIntegration, RodMaterial,
    Seat, Section,
};
use crate::mesh::{Mesh, NodeGroup};
use crate::physics::contact::PenaltyLaw;
use crate::physics::per_element::PerElement;
use crate::scene::config::{EntryConfig, InstrumentConfig, ShapeConfig};
use crate::{Mat3, Real, Vec3};

/// Elements of 2 mm when the scene does not say: 200 nodes are 0.4 m of
/// wire, and a 2 mm element resolves a J tip of 1.5 mm radius in 2–3.
pub const DEFAULT_ELEMENT_LENGTH: Real = 2e-3;
/// The wall's penalty on an instrument's node (N/m) when not given.
pub const DEFAULT_CONTACT_STIFFNESS: Real = 1e4;
/// The rod's damping (1/s) when not given.
pub const DEFAULT_DAMPING: Real = 50.0;
pub const DEFAULT_MAX_SPEED: Real = 0.2;
pub const DEFAULT_MAX_TURN_RATE: Real = 4.0 * std::f64::consts::PI;

/// The instruments of a scene, over the wall's surface, or `None` when it
/// has none.
pub(super) fn build(
    origin: &str,
    tables: &[InstrumentConfig],
    mesh: &Mesh,
    groups: &[NodeGroup],
    unit: Real,
    thickness: PerElement<Real>,
) -> Result<Option<Box<InVessel>>, SceneError> {
    if tables.is_empty() {
        return Ok(None);
    }
    let mut bodies = Vec::new();
    let mut seats = vec![
        Seat {
            body: 0,
            inner: false
        };
        tables.len()
    ];
    let mut params = Vec::new();
    let mut inside = None;
    for (k, t) in tables.iter().enumerate() {
        if t.inside.is_some() {
            continue;
        }
        let field = format!("instrument[{k}].entry");
        let entry = t.entry.as_ref().expect("checked: an entry when not inside");
        let (introducer, lumen_point) = introducer(origin, &field, entry, mesh, groups, unit)?;
        inside.get_or_insert(lumen_point);
        let outer = deploy(origin, k, t, introducer)?;
        let b = bodies.len();
        seats[k] = Seat {
            body: b,
            inner: false,
        };
        let mut p = RodIntegration::new(1e-3);
        p.mass_damping = t.damping.unwrap_or(DEFAULT_DAMPING);
        params.push(p);
        let inner = tables
            .iter()
            .position(|w| w.inside.as_deref() == Some(t.name.as_str()));
        match inner {
            None => bodies.push(Body::Single(Box::new(outer))),
            Some(i) => {
                let wire = deploy(origin, i, &tables[i], introducer)?;
                let pair = Concentric::new(outer, wire)
                    .map_err(|m| invalid(origin, format!("instrument[{i}].outer_diameter"), m))?;
                seats[i] = Seat {
                    body: b,
                    inner: true,
                };
                bodies.push(Body::Pair(Box::new(pair)));
            }
        }
    }
    let setups = tables.iter().map(setup).collect();
    let stiffness = tables
        .iter()
        .map(|t| t.contact_stiffness.unwrap_or(DEFAULT_CONTACT_STIFFNESS))
        .fold(0.0, Real::max);
    // A wall's lumen side, where it has one: a node pushed past the wall's
    // middle must be pushed back in, not out through the outer surface.
    let lumen_side = groups
        .iter()
        .find(|g| g.name == "inner" && g.dim == 2)
        .map(|g| g.nodes.as_slice());
    let surface = CollisionSurface::of_mesh_part(mesh, thickness, lumen_side);
    let law = PenaltyLaw {
        stiffness,
        damping: 0.0,
        friction: 0.0,
    };
    let wall = LumenWall {
        surface,
        inside: inside.expect("checked: an instrument with an entry"),
        law,
        nodes: mesh.nodes().len(),
    };
    Ok(Some(Box::new(InVessel::new(
        bodies, setups, seats, params, wall,
    ))))
}

fn setup(t: &InstrumentConfig) -> InstrumentSetup {
    let h = t.element_length.unwrap_or(DEFAULT_ELEMENT_LENGTH);
    InstrumentSetup {
        name: t.name.clone(),
        kind: t.kind.name(),
        limits: JointLimits {
            travel: t.travel.unwrap_or([0.25 * h, t.length]),
            max_speed: t.max_speed.unwrap_or(DEFAULT_MAX_SPEED),
            max_turn_rate: t.max_turn_rate.unwrap_or(DEFAULT_MAX_TURN_RATE),
        },
        perforation_force: t.perforation_force_n,
    }
}

/// The datasheet as a rod's spec.
pub fn spec(t: &InstrumentConfig) -> InstrumentSpec {
    let material = |young: Real, shear: Option<Real>, poisson: Option<Real>, density: Real| match (
        shear, poisson,
    ) {
        (Some(g), _) => RodMaterial {
            young,
            shear: g,
            density,
        },
        (None, nu) => RodMaterial::from_poisson(young, nu.unwrap_or(0.33), density),
    };
    let body = material(t.young_modulus, t.shear_modulus, t.poisson_ratio, t.density);
    // A tip that gives neither its shear modulus nor Poisson's ratio has
    // the body's ratio.
    let body_poisson = body.young / (2.0 * body.shear) - 1.0;
    let tip = t.tip.as_ref().map(|tip| DistalSegment {
        length: tip.length,
        material: material(
            tip.young_modulus,
            tip.shear_modulus,
            tip.poisson_ratio.or(Some(body_poisson)),
            tip.density.unwrap_or(t.density),
        ),
        friction: tip.friction.unwrap_or(t.friction),
    });
    let shape = match t.shape {
        None | Some(ShapeConfig::Straight) => PreShape::Straight,
        Some(ShapeConfig::Angled { angle_deg, length }) => {
            PreShape::angled(angle_deg.to_radians(), length)
        }
        Some(ShapeConfig::J { radius }) => PreShape::j_curve(radius),
    };
    InstrumentSpec {
        length: t.length,
        section: Section {
            outer_diameter: t.outer_diameter,
            inner_diameter: t.inner_diameter,
        },
        body,
        tip,
        shape,
        friction: t.friction,
    }
}

fn deploy(
    origin: &str,
    k: usize,
    t: &InstrumentConfig,
    introducer: Introducer,
) -> Result<Deployed, SceneError> {
    let h = t.element_length.unwrap_or(DEFAULT_ELEMENT_LENGTH);
    let travel = t.travel.unwrap_or([0.25 * h, t.length]);
    let insertion = t.insertion.unwrap_or(travel[0]);
    let stiffness = t.contact_stiffness.unwrap_or(DEFAULT_CONTACT_STIFFNESS);
    let contact = ContactStiffness {
        normal: stiffness,
        tangential: stiffness,
        // The force comes on over 50 µm, or a tenth of a thin wire's
        // radius.
        onset: (0.05 * t.outer_diameter).min(5e-5),
    };
    Deployed::new(spec(t), introducer, h, insertion, contact)
        .map_err(|m| invalid(origin, format!("instrument[{k}].insertion"), m))
}

/// The introducer an entry names, and a point in the lumen past it.
fn introducer(
    origin: &str,
    field: &str,
    entry: &EntryConfig,
    mesh: &Mesh,
    groups: &[NodeGroup],
    unit: Real,
) -> Result<(Introducer, Vec3), SceneError> {
    if let (Some(p), Some(d)) = (entry.point, entry.direction) {
        let entry = Vec3::from(p) * unit;
        let direction = Vec3::from(d).normalize();
        return Ok((Introducer { entry, direction }, entry));
    }
    let name = entry.group.as_deref().expect("checked: a group or a point");
    let Some(group) = groups.iter().find(|g| g.name == name) else {
        let names: Vec<&str> = groups.iter().map(|g| g.name.as_str()).collect();
        return Err(invalid(
            origin,
            format!("{field}.group"),
            format!(
                "\"{name}\": no such group in the mesh; expected one of {}",
                names.join(", ")
            ),
        ));
    };
    rim_introducer(mesh.nodes(), &group.nodes).ok_or_else(|| {
        invalid(
            origin,
            format!("{field}.group"),
            format!(
                "\"{name}\": its {} nodes are not a rim (a ring with a centre and an axis); expected an open end's group such as rim_0",
                group.nodes.len()
            ),
        )
    })
}

/// A rim's introducer: at its centre, along its axis (the normal of the
/// plane it lies in, the least spread direction of its nodes) turned
/// into the vessel (the side where more of the mesh lies near it); the
/// lumen's point is half the rim's radius in.
pub fn rim_introducer(nodes: &[Vec3], rim: &[usize]) -> Option<(Introducer, Vec3)> {
    if rim.len() < 3 {
        return None;
    }
    let centre: Vec3 = rim.iter().map(|&i| nodes[i]).sum::<Vec3>() / rim.len() as Real;
    let mut cov = Mat3::zeros();
    let mut radius = 0.0;
    for &i in rim {
        let d = nodes[i] - centre;
        cov += d * d.transpose();
        radius += d.norm();
    }
    radius /= rim.len() as Real;
    let eig = SymmetricEigen::new(cov);
    let (mut lo, mut mid) = (0, 1);
    for c in 0..3 {
        if eig.eigenvalues[c] < eig.eigenvalues[lo] {
            lo = c;
        }
    }
    for c in 0..3 {
        if c != lo && (mid == lo || eig.eigenvalues[c] < eig.eigenvalues[mid]) {
            mid = c;
        }
    }
    // A ring spreads in two directions, not one: a line of nodes has no
    // plane to be the normal of.
    if !(radius > 0.0) || !(eig.eigenvalues[mid] > 1e-6 * eig.eigenvalues.max()) {
        return None;
    }
    let mut axis: Vec3 = eig.eigenvectors.column(lo).into_owned();
    let side: Real = nodes
        .iter()
        .map(|p| p - centre)
        .filter(|d| d.norm() < 3.0 * radius)
        .map(|d| d.dot(&axis))
        .sum();
    if side < 0.0 {
        axis = -axis;
    }
    Some((
        Introducer {
            entry: centre,
            direction: axis,
        },
        centre + axis * (0.5 * radius),
    ))
}
