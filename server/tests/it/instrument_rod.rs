//! The rod model of guidewires and catheters against answers it did not
//! write: its forces against differences of its energy, and the
//! cantilever elastica, the first bending frequency and the torsion of a
//! clamped wire against their continuum solutions.

use nalgebra::{UnitQuaternion, Vector6};

use crate::common::{nitinol_wire, Rng};
use vesselsim::instrument::{
    DeadLoad, DistalSegment, InstrumentSpec, PreShape, Rod, RodEuler, RodIntegration, RodLoad,
    RodMaterial, Unloaded,
};
use vesselsim::{Real, Vec3};

fn bending_stiffness(spec: &InstrumentSpec) -> Real {
    spec.section.stiffness(&spec.body).bend_twist.x
}

/// Steps until no node moves faster than `speed` (m/s); the number of
/// steps taken.
fn settle(rod: &mut Rod, load: &mut dyn RodLoad, params: &RodIntegration, speed: Real) -> usize {
    let mut euler = RodEuler::new();
    // Released from straight, a J turns its tip half a turn in the first
    // steps: more Newton iterations than a tick of a served scene needs.
    let params = &RodIntegration {
        max_newton: 40,
        ..*params
    };
    for step in 1..=20_000 {
        let report = euler
            .step(rod, params, load)
            .expect("the rod's step is refused");
        assert!(
            report.converged,
            "step {step}: Newton did not converge: {report:?}"
        );
        let fastest = rod
            .velocities()
            .iter()
            .map(|v| v.norm())
            .fold(0.0, Real::max);
        if fastest < speed && step > 10 {
            return step;
        }
    }
    panic!("the rod did not come to rest in 20,000 steps");
}

/// The rod with node `node` moved by `step` along coordinate `k` of
/// `[x; φ]` (a spatial turn for `k ≥ 3`).
fn perturbed(rod: &Rod, node: usize, k: usize, step: Real) -> Rod {
    let mut r = rod.clone();
    let (mut x, mut q) = (r.positions()[node], r.orientations()[node]);
    if k < 3 {
        x[k] += step;
    } else {
        let mut phi = Vec3::zeros();
        phi[k - 3] = step;
        q = UnitQuaternion::from_scaled_axis(phi) * q;
    }
    r.drive(node, x, q);
    r
}

fn tip_load(rod: &Rod, force: Vec3) -> DeadLoad {
    let mut loads = vec![Vector6::zeros(); rod.nodes()];
    loads[rod.nodes() - 1]
        .fixed_rows_mut::<3>(0)
        .copy_from(&force);
    DeadLoad::new(loads)
}

#[test]
#[allow(clippy::needless_range_loop)]
fn forces_and_torques_are_the_energys_gradient() {
    // A pre-shaped wire with a soft tip, bent and twisted at random: every
    // force and torque against a central difference of the energy. Steps
    // 1e-7 m and 1e-6 rad; the difference's error is O(h²)·E''' and
    // round-off 1e-16·E/h, both under 1e-6 of the largest force.
    let mut spec = nitinol_wire(0.012);
    spec.tip = Some(DistalSegment {
        length: 0.004,
        material: RodMaterial::from_poisson(20e9, 0.4, 6450.0),
        friction: 0.05,
    });
    spec.shape = PreShape::angled(0.8, 0.005);
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::new(0.3, 0.1, 1.0), 0.002);
    let mut rng = Rng::new(7);
    for i in 0..rod.nodes() {
        let x = rod.positions()[i] + rng.vec3() * 2e-4;
        let q = UnitQuaternion::from_scaled_axis(rng.vec3() * 0.3) * rod.orientations()[i];
        rod.drive(i, x, q);
    }
    let mut forces = vec![Vector6::zeros(); rod.nodes()];
    rod.elastic_forces(&mut forces);
    let largest = forces.iter().map(|f| f.amax()).fold(0.0, Real::max);
    for i in 0..rod.nodes() {
        for k in 0..6 {
            let h = if k < 3 { 1e-7 } else { 1e-6 };
            let energy_at = |s: Real| perturbed(&rod, i, k, s * h).energy();
            let fd = -(energy_at(1.0) - energy_at(-1.0)) / (2.0 * h);
            assert!(
                (fd - forces[i][k]).abs() <= 1e-6 * largest,
                "node {i} component {k}: force {} against the energy's difference {fd}",
                forces[i][k]
            );
        }
    }
}

/// The rod's assembled tangent against central differences of its
/// forces, column by column (1e-5 of the column's largest entry: steps of
/// 1e-8 m and 1e-6 rad against forces that vary on 1 mm and 1 rad).
#[allow(clippy::needless_range_loop)]
fn assert_tangent_is_the_hessian(rod: &Rod) {
    let n = rod.nodes();
    let mut tangent = vesselsim::physics::linalg::BlockTridiagonal::zeros(n);
    for e in 0..rod.rest().len() {
        let k = rod.strain(e).tangent(&rod.rest()[e], true);
        tangent.diag[e] += k.fixed_view::<6, 6>(0, 0);
        tangent.diag[e + 1] += k.fixed_view::<6, 6>(6, 6);
        tangent.upper[e] += k.fixed_view::<6, 6>(0, 6);
    }
    let mut column = vec![Vector6::zeros(); n];
    let mut product = vec![Vector6::zeros(); n];
    for j in 0..n {
        for k in 0..6 {
            let h = if k < 3 { 1e-8 } else { 1e-6 };
            let forces_at = |s: Real| {
                let r = perturbed(rod, j, k, s * h);
                let mut f = vec![Vector6::zeros(); n];
                r.elastic_forces(&mut f);
                f
            };
            let (plus, minus) = (forces_at(1.0), forces_at(-1.0));
            for c in column.iter_mut() {
                *c = Vector6::zeros();
            }
            column[j][k] = 1.0;
            tangent.mul(&column, &mut product);
            let scale = product.iter().map(|p| p.amax()).fold(0.0, Real::max);
            for i in 0..n {
                let fd = -(plus[i] - minus[i]) / (2.0 * h);
                assert!(
                    (fd - product[i]).amax() <= 1e-5 * scale,
                    "column ({j}, {k}), node {i}: tangent {} against differences {}",
                    product[i].transpose(),
                    fd.transpose()
                );
            }
        }
    }
}

#[test]
fn a_moved_rod_at_rest_has_no_energy_and_its_tangent_is_the_hessian() {
    // Objectivity: a rigid motion of a rod at rest stores nothing. There
    // the stresses vanish and the tangent is the exact Hessian.
    let spec = nitinol_wire(0.01);
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::z(), 0.002);
    let turn = UnitQuaternion::from_scaled_axis(Vec3::new(0.4, -1.1, 0.7));
    let shift = Vec3::new(0.01, -0.02, 0.03);
    for i in 0..rod.nodes() {
        let (x, q) = (
            turn * rod.positions()[i] + shift,
            turn * rod.orientations()[i],
        );
        rod.drive(i, x, q);
    }
    assert!(
        rod.energy().abs() < 1e-18,
        "a rigidly moved rod stores {} J",
        rod.energy()
    );
    assert_tangent_is_the_hessian(&rod);
}

#[test]
fn a_taut_wires_tangent_holds_its_tensions_geometric_stiffness() {
    // Stretched 1 % along a tilted line (a 0.3 mm line at 0.7 N): no
    // moment and no shear, so every term the tangent leaves out is zero
    // and it must be the exact Hessian, sideways string stiffness included.
    let mut spec = nitinol_wire(0.01);
    spec.section.outer_diameter = 0.3e-3;
    spec.body = RodMaterial::from_poisson(1e9, 0.4, 1100.0);
    let axis = Vec3::new(0.2, -0.5, 1.0).normalize();
    let mut rod = Rod::straight(&spec, Vec3::zeros(), axis, 0.002);
    for i in 0..rod.nodes() {
        let (x, q) = (rod.positions()[i] * 1.01, rod.orientations()[i]);
        rod.drive(i, x, q);
    }
    assert_tangent_is_the_hessian(&rod);
}

/// The elastica of a cantilever under a dead tip load `α = PL²/EI`,
/// solved independently: `θ'' = −α cos θ` on `s ∈ [0, 1]` with
/// `θ(0) = 0, θ'(1) = 0` by shooting on `θ'(0)` (bisection) and RK4 at
/// 20,000 steps. Returns the tip's `(x/L, y/L)`, y along the load.
fn elastica_tip(alpha: Real) -> (Real, Real) {
    let integrate = |c: Real| {
        let steps = 20_000;
        let h = 1.0 / steps as Real;
        let f = |s: [Real; 4]| [s[1], -alpha * s[0].cos(), s[0].cos(), s[0].sin()];
        let mut s = [0.0, c, 0.0, 0.0];
        for _ in 0..steps {
            let add = |a: [Real; 4], b: [Real; 4], t: Real| {
                [
                    a[0] + t * b[0],
                    a[1] + t * b[1],
                    a[2] + t * b[2],
                    a[3] + t * b[3],
                ]
            };
            let k1 = f(s);
            let k2 = f(add(s, k1, h / 2.0));
            let k3 = f(add(s, k2, h / 2.0));
            let k4 = f(add(s, k3, h));
            for i in 0..4 {
                s[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        s
    };
    let (mut lo, mut hi) = (0.0, alpha);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if integrate(mid)[1] < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let s = integrate(0.5 * (lo + hi));
    (s[2], s[3])
}

#[test]
fn the_independent_elastica_matches_bisshopp_and_druckers_table() {
    // Bisshopp & Drucker (1945), Quart. Appl. Math. 3, table 1: the tip's
    // vertical and horizontal deflection over L at PL²/EI = 1, 2, 3, 5,
    // printed to 4–5 digits, so agreement to 2e-4.
    for (alpha, vertical, horizontal) in [
        (1.0, 0.30172, 0.05643),
        (2.0, 0.49346, 0.16064),
        (3.0, 0.60325, 0.25442),
        (5.0, 0.71379, 0.38763),
    ] {
        let (x, y) = elastica_tip(alpha);
        assert!(
            (y - vertical).abs() < 2e-4 && (1.0 - x - horizontal).abs() < 2e-4,
            "α = {alpha}: the shooting gives ({}, {y}), the table ({horizontal}, {vertical})",
            1.0 - x
        );
    }
}

/// The cantilever's tip (x/L, y/L) at rest under `α = PL²/EI`.
fn rod_cantilever_tip(alpha: Real, elements: usize) -> (Real, Real) {
    let length = 0.1;
    let spec = nitinol_wire(length);
    let ei = bending_stiffness(&spec);
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::x(), length / elements as Real);
    rod.clamp(0);
    let mut load = tip_load(&rod, Vec3::new(0.0, -alpha * ei / (length * length), 0.0));
    let mut params = RodIntegration::new(1e-3);
    // About twice the first mode's angular frequency (240 rad/s): near
    // critical damping, so the rod settles in a few hundred steps.
    params.mass_damping = 500.0;
    settle(&mut rod, &mut load, &params, 1e-7);
    let tip = rod.positions()[rod.nodes() - 1];
    (tip.x / length, -tip.y / length)
}

#[test]
fn a_cantilever_under_a_tip_load_bends_into_the_elastica() {
    // PL²/EI = 3, the tip 57° down: a large deflection. At 50 elements
    // (2 mm) within 1 % of L of the elastica (the bound); from 10
    // to 40 elements the error falls at least fourfold (the scheme is
    // second order, 16× ideally).
    let alpha = 3.0;
    let (x, y) = elastica_tip(alpha);
    let error = |n: usize| {
        let (rx, ry) = rod_cantilever_tip(alpha, n);
        ((rx - x).powi(2) + (ry - y).powi(2)).sqrt()
    };
    let (coarse, fine, named) = (error(10), error(40), error(50));
    assert!(
        named < 0.01,
        "at 50 elements the tip is {named} L from the elastica"
    );
    assert!(
        fine * 4.0 < coarse,
        "10 elements: {coarse} L off, 40: {fine} L off"
    );
}

#[test]
fn the_first_bending_frequency_is_euler_bernoullis() {
    // Clamped–free: ω₁ = 1.8751² √(EI / ρA L⁴). Released from a small
    // static deflection and counted over three periods of the tip. 20
    // elements, dt = T₁/400: implicit Euler's period error is (ω dt)²/3 ≈
    // 1e-4, lumped mass and rotary inertia shift it well under 1e-2; so
    // within 1 %.
    let length = 0.1;
    let spec = nitinol_wire(length);
    let stiff = spec.section.stiffness(&spec.body);
    let omega = 1.875_104_07_f64.powi(2)
        * (stiff.bend_twist.x / (stiff.linear_density * length.powi(4))).sqrt();
    let period = 2.0 * std::f64::consts::PI / omega;
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::x(), length / 20.0);
    rod.clamp(0);
    let mut settle_params = RodIntegration::new(1e-3);
    settle_params.mass_damping = 500.0;
    let small = 0.01 * stiff.bend_twist.x / (length * length);
    let mut push = tip_load(&rod, Vec3::new(0.0, small, 0.0));
    settle(&mut rod, &mut push, &settle_params, 1e-9);
    let params = RodIntegration::new(period / 400.0);
    let mut euler = RodEuler::new();
    let tip = rod.nodes() - 1;
    let mut crossings = Vec::new();
    let (mut t, mut last) = (0.0, rod.positions()[tip].y);
    while crossings.len() < 7 {
        euler.step(&mut rod, &params, &mut Unloaded).unwrap();
        t += params.dt;
        let y = rod.positions()[tip].y;
        if last > 0.0 && y <= 0.0 || last < 0.0 && y >= 0.0 {
            crossings.push(t - params.dt * y / (y - last));
        }
        last = y;
        assert!(t < 10.0 * period, "the tip did not oscillate");
    }
    let measured = (crossings[6] - crossings[0]) / 3.0;
    assert!(
        (measured / period - 1.0).abs() < 0.01,
        "period {measured} s against Euler–Bernoulli's {period} s"
    );
}

#[test]
fn a_twisted_wire_resists_with_gj_theta_over_l() {
    // Both ends clamped, the distal one turned 1 rad about the axis: the
    // proximal clamp feels GJ θ / L. Each element's torque is
    // GJ sin(θₑ)/l₀ (the 2 sin(θ/2) curvature), 4e-4 low at θₑ = 0.05: so
    // within 0.1 %.
    let length = 0.1;
    let theta = 1.0;
    let spec = nitinol_wire(length);
    let gj = spec.section.stiffness(&spec.body).bend_twist.z;
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::z(), length / 20.0);
    let tip = rod.nodes() - 1;
    rod.clamp(0);
    rod.clamp(tip);
    let turned = UnitQuaternion::from_scaled_axis(Vec3::z() * theta) * rod.orientations()[tip];
    rod.drive(tip, rod.positions()[tip], turned);
    let mut params = RodIntegration::new(1e-4);
    params.mass_damping = 1e4;
    settle(&mut rod, &mut Unloaded, &params, 1e-9);
    let mut forces = vec![Vector6::zeros(); rod.nodes()];
    rod.elastic_forces(&mut forces);
    let torque = forces[0].fixed_rows::<3>(3).into_owned();
    let expected = gj * theta / length;
    assert!(
        (torque.z / expected - 1.0).abs() < 1e-3 && torque.xy().norm() < 1e-6 * expected,
        "the proximal end feels {torque:?} N·m, GJθ/L is {expected}"
    );
}

#[test]
fn a_j_tip_springs_into_its_half_circle() {
    // A wire made with a 5 mm J, laid straight and released with its base
    // clamped: at rest its tip is 2R to the side of where the bend
    // starts, pointing back, as the rest shape says. 0.5 mm elements; the
    // arc's start falls inside an element, which moves the tip by a part
    // of one element's turn: within 2 % of R.
    let radius = 0.005;
    let mut spec = nitinol_wire(0.05);
    spec.shape = PreShape::j_curve(radius);
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::z(), 5e-4);
    rod.clamp(0);
    let mut params = RodIntegration::new(1e-4);
    params.mass_damping = 2e3;
    settle(&mut rod, &mut Unloaded, &params, 1e-8);
    let start = spec.length - std::f64::consts::PI * radius;
    let expected = Vec3::new(0.0, -2.0 * radius, start);
    let tip = rod.nodes() - 1;
    let off = (rod.positions()[tip] - expected).norm();
    assert!(
        off < 0.02 * radius,
        "the J's tip is {off} m from where its shape puts it"
    );
    assert!(
        (rod.tangent(tip) + Vec3::z()).norm() < 0.02,
        "the J's tip points {:?}",
        rod.tangent(tip)
    );
    assert!(
        rod.energy() < 1e-9,
        "the relaxed J still stores {} J",
        rod.energy()
    );
}
