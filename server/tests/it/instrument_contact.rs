//! A rod against a rigid lumen with Coulomb friction, against closed
//! forms: the capstan's e^{μθ} and the stick and slip of a wire pressed on
//! a straight wall.

use nalgebra::Vector6;

use crate::common::{small_tube_spec, solid_wire, wall_contact};
use vesselsim::instrument::{
    AgainstLumen, BentTube, DeadLoad, LumenContact, Rod, RodEuler, RodIntegration, RodMaterial,
};
use vesselsim::{Real, Vec3};

/// Lays the rod along the inner side of the tube's bend, `offset` from
/// its centreline, from arc length `from`.
fn lay_along(rod: &mut Rod, tube: &BentTube, offset: Real, from: Real) {
    let path = BentTube {
        bend_radius: tube.bend_radius - offset,
        ..*tube
    };
    rod.lay_along(
        |s| {
            let (x, t) = path.centreline(s);
            (x + Vec3::y() * offset, t)
        },
        from,
    );
}

fn force_on(rod: &Rod, node: usize, f: Vec3) -> DeadLoad {
    let mut loads = vec![Vector6::zeros(); rod.nodes()];
    loads[node].fixed_rows_mut::<3>(0).copy_from(&f);
    DeadLoad::new(loads)
}

/// The force (N) it takes to draw a soft wire back through a quarter
/// bend at 2 cm/s against a 1 N hold at its far end: the mean over the
/// last third of a 12 mm pull.
fn capstan_pull(mu: Real) -> Real {
    let tube = BentTube {
        lumen_radius: 1e-3,
        bend_radius: 0.02,
        angle: std::f64::consts::FRAC_PI_2,
        lead_in: 0.03,
        lead_out: 0.03,
    };
    // A 0.3 mm nylon-like line (E 1 GPa): its bending moment in the bend,
    // EI/R, is 1e-3 of the hold's T·R, so the bend resists by friction
    // alone.
    let spec = solid_wire(
        0.08,
        0.3e-3,
        RodMaterial::from_poisson(1e9, 0.4, 1100.0),
        mu,
    );
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::x(), 1e-3);
    // Laid taut along the bend's inner wall, where the hold will pull it
    // (laid on the centreline, the first step would have to snap the
    // nearly massless line across the lumen).
    let touching = tube.lumen_radius - 0.5 * spec.section.outer_diameter;
    lay_along(&mut rod, &tube, touching, 0.005);
    rod.clamp(0);
    let hold = 1.0;
    let (_, out) = tube.centreline(tube.length());
    let mut dead = force_on(&rod, rod.nodes() - 1, out * hold);
    // 1e4 N/m a node, coming on over 50 µm: a node's 0.07 N presses it
    // some 30 µm into the wall.
    let mut contact = LumenContact::new(wall_contact());
    let mut params = RodIntegration::new(1e-3);
    params.mass_damping = 50.0;
    params.max_newton = 50;
    let mut euler = RodEuler::new();
    let speed = 0.02;
    let steps = 600;
    let mut pulls = Vec::new();
    let far_end = rod.nodes() - 1;
    for step in 0..steps {
        // The hold comes on over the first 0.1 s, as a hand would take up
        // the slack.
        let ramp = (step as Real / 100.0).min(1.0);
        dead.loads[far_end]
            .fixed_rows_mut::<3>(0)
            .copy_from(&(out * hold * ramp));
        let (x0, q0) = (rod.positions()[0], rod.orientations()[0]);
        rod.drive(0, x0 - Vec3::x() * speed * params.dt, q0);
        let mut load = (
            AgainstLumen {
                contact: &mut contact,
                lumen: &tube,
            },
            &mut dead,
        );
        let report = euler
            .step(&mut rod, &params, &mut load)
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
        assert!(report.converged, "step {step}: {report:?}");
        let mut forces = vec![Vector6::zeros(); rod.nodes()];
        rod.elastic_forces(&mut forces);
        assert!(forces.iter().all(|f| f.iter().all(|v| v.is_finite())));
        if step >= 2 * steps / 3 {
            // The rod pulls the clamp along +x: what the hand feels.
            pulls.push(forces[0].x);
        }
    }
    let (touching, _) = contact.touching();
    if mu > 0.0 {
        assert!(touching > 20, "only {touching} nodes touch the bend");
    }
    pulls.iter().sum::<Real>() / pulls.len() as Real / hold
}

#[test]
fn a_wire_drawn_through_a_bend_needs_the_capstans_force() {
    // T_pull / T_hold = e^{μθ}: 1.602 for μ 0.3 over a quarter turn, within
    // 5 % (the bound; measured 0.4 % low: 80 nodes, about 30 on the
    // bend, a penalty contact some 30 µm deep). Without friction the bend
    // takes nothing: within 1 % (measured 5e-6).
    let theta = std::f64::consts::FRAC_PI_2;
    let ratio = capstan_pull(0.3);
    let expected = (0.3 * theta).exp();
    eprintln!("capstan: {ratio} against {expected}");
    assert!(
        (ratio / expected - 1.0).abs() < 0.05,
        "the pull is {ratio} times the hold; the capstan says {expected}"
    );
    let frictionless = capstan_pull(0.0);
    assert!(
        (frictionless - 1.0).abs() < 0.01,
        "without friction the pull is {frictionless} × the hold"
    );
}

/// A 0.035 in nitinol wire, 40 mm, pressed on a straight tube's wall by
/// 0.01 N a node and then pushed along it by `push` (a fraction of what
/// friction holds): its axial travel (m) and the time (s).
fn pushed_along_the_wall(push: Real) -> (Real, Real, Real) {
    let tube = BentTube {
        lumen_radius: 1e-3,
        bend_radius: 0.01,
        angle: 0.0,
        lead_in: 0.05,
        lead_out: 0.05,
    };
    let mu = 0.2;
    let spec = solid_wire(
        0.04,
        0.889e-3,
        RodMaterial::from_poisson(60e9, 0.33, 6450.0),
        mu,
    );
    let mut rod = Rod::straight(&spec, Vec3::new(-0.02, 0.0, 0.0), Vec3::x(), 1e-3);
    let n = rod.nodes();
    let side = 0.01;
    let mut press = DeadLoad::new(
        (0..n)
            .map(|_| Vector6::new(0.0, -side, 0.0, 0.0, 0.0, 0.0))
            .collect(),
    );
    let mut contact = LumenContact::new(wall_contact());
    let mut euler = RodEuler::new();
    let mut settle = RodIntegration::new(1e-4);
    settle.mass_damping = 2e3;
    let mut step = |rod: &mut Rod, press: &mut DeadLoad, params: &RodIntegration| {
        let lumen = AgainstLumen {
            contact: &mut contact,
            lumen: &tube,
        };
        let r = euler
            .step(rod, params, &mut (lumen, press))
            .expect("the step stands");
        assert!(r.converged, "{r:?}");
    };
    for _ in 0..300 {
        step(&mut rod, &mut press, &settle);
    }
    let start = rod.positions()[0].x;
    let holding = mu * side * n as Real;
    press.loads[0][0] = push * holding;
    let mut params = RodIntegration::new(1e-5);
    params.max_newton = 20;
    let duration = 0.01;
    for _ in 0..(duration / params.dt).round() as usize {
        step(&mut rod, &mut press, &params);
    }
    let mass = spec.section.area() * spec.body.density * spec.length;
    let acceleration = (push - 1.0) * holding / mass;
    (rod.positions()[0].x - start, duration, acceleration)
}

#[test]
fn a_wire_pressed_on_the_wall_sticks_below_friction_and_slides_above_it() {
    // Below μN (half of it) the wire stays where it is: only the stick
    // springs give, F/(k_t n) = 1e-7 m; under 1 µm. Above it (1.5 μN) it
    // slides with Coulomb's a = (F − μN)/m: x = a t²/2, within 2 % (implicit
    // Euler's constant-acceleration error is 1/steps = 0.1 %).
    let (held, _, _) = pushed_along_the_wall(0.5);
    assert!(held.abs() < 1e-6, "below friction the wire moved {held} m");
    let (slid, t, a) = pushed_along_the_wall(1.5);
    let expected = 0.5 * a * t * t;
    assert!(
        (slid / expected - 1.0).abs() < 0.02,
        "above friction the wire slid {slid} m; Coulomb says {expected} m"
    );
}

/// A wire lying along a straight lumen, pressed on its wall by `side`
/// newtons a node along −x, at rest: where its middle node sits.
fn pressed_rest(lumen: &dyn vesselsim::instrument::Lumen, axis: Vec3, side: Real) -> Vec3 {
    let spec = solid_wire(
        0.02,
        0.889e-3,
        RodMaterial::from_poisson(60e9, 0.33, 6450.0),
        0.0,
    );
    let mut rod = Rod::straight(&spec, axis * 0.04, axis, 1e-3);
    let n = rod.nodes();
    let mut press = DeadLoad::new(
        (0..n)
            .map(|_| Vector6::new(-side, 0.0, 0.0, 0.0, 0.0, 0.0))
            .collect(),
    );
    let mut contact = LumenContact::new(wall_contact());
    let mut euler = RodEuler::new();
    let mut params = RodIntegration::new(1e-3);
    params.mass_damping = 2e3;
    params.max_newton = 30;
    for _ in 0..100 {
        let wall = AgainstLumen {
            contact: &mut contact,
            lumen,
        };
        euler
            .step(&mut rod, &params, &mut (wall, &mut press))
            .expect("the step stands");
    }
    rod.positions()[n / 2]
}

#[test]
fn on_the_vessels_own_triangulated_wall_a_pressed_wire_rests_where_the_round_wall_holds_it() {
    // A membrane tube (4 mm lumen, 0.5 mm wall, 48 around) as the lumen,
    // its collision surface offset by the half-thickness, against the
    // round lumen's closed form: a wire pressed sideways rests where the
    // round wall would hold it, within the facets' sag (4.8 µm; the press
    // falls in the groove between two facets).
    use vesselsim::collision::CollisionSurface;
    use vesselsim::instrument::SurfaceLumen;
    use vesselsim::mesh::generate::{tube_tri, TubeSpec};
    use vesselsim::mesh::Mesh;
    let spec = TubeSpec {
        inner_radius: 2e-3,
        wall: 0.5e-3,
        length: 0.1,
        around: 48,
        along: 50,
        through: 1,
        bend_radius: None,
        ..small_tube_spec()
    };
    let tube = tube_tri(&spec);
    let mut surface = CollisionSurface::of_mesh(&Mesh::Tri(tube.clone()), 0.5e-3);
    surface.update(&tube.nodes);
    let lumen = SurfaceLumen::new(&surface, Vec3::new(0.0, 0.0, 0.05)).expect("the lumen's side");
    let side = 0.01;
    let on_mesh = pressed_rest(&lumen, Vec3::z(), side);
    // On the round wall a node sinks d with k d²/2δ = F (under the onset).
    let sink = (2.0 * 5e-5 * side / 1e4_f64).sqrt();
    let expected = 2e-3 - 0.889e-3 / 2.0 + sink;
    // The mid-surface's facets sag by R(1 − cos π/48) at R = 2.25 mm.
    let sag = 2.25e-3 * (1.0 - (std::f64::consts::PI / 48.0).cos());
    eprintln!("the wire rests at {on_mesh:?}; round: {expected}; sag {sag}");
    assert!(
        (-on_mesh.x - expected).abs() < sag + 1e-6 && on_mesh.y.abs() < 1e-4,
        "the wire rests at {on_mesh:?}; the round wall holds it at x = −{expected}"
    );
}
