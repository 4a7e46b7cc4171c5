//! `cargo bench -p vesselsim-server --bench instrument`: the time of one
//! implicit step of a 200-node guidewire (a 0.035 in nitinol wire in 1 mm
//! elements) lying through a rigid 120° bend of a 4 mm lumen, its
//! proximal end pushed and pulled at up to 5 cm/s, with wall contact and
//! friction along its length: the median and the 99th percentile over
//! 3,000 steps of 1 ms, the Newton iterations a step took and the nodes
//! touching the wall. Single thread.
//!
//! With the argument `cantilever` it times the elastica's cantilever
//! instead, and with `tube` the wire pushed round a rigid bend, for
//! `rod_vs_mujoco.py` (see [`cantilever`] and [`tube`]).
//!
//! Percentiles are what a 1 kHz loop needs (a step over 1 ms is a missed
//! tick), so this harness times each step itself rather than criterion's
//! means.

use std::time::Instant;

use nalgebra::Vector6;
use vesselsim::instrument::{
    AgainstLumen, BentTube, ContactStiffness, DeadLoad, Deployed, InstrumentSpec, Introducer,
    Joints, Lumen, LumenContact, PreShape, Rod, RodEuler, RodIntegration, RodMaterial, Section,
    Unloaded,
};
use vesselsim::{Real, Vec3};

struct Run {
    name: &'static str,
    friction: Real,
    newton: usize,
}

/// A 0.035 in (0.889 mm) solid nitinol wire (E 60 GPa, ν 0.33, 6,450
/// kg/m³) of `length`, straight, with wall friction `friction`.
fn nitinol_wire(length: Real, friction: Real) -> InstrumentSpec {
    InstrumentSpec {
        length,
        section: Section {
            outer_diameter: 0.889e-3,
            inner_diameter: 0.0,
        },
        body: RodMaterial::from_poisson(60e9, 0.33, 6450.0),
        tip: None,
        shape: PreShape::Straight,
        friction,
    }
}

/// The rod's fastest node (m/s): whether a run has settled.
fn fastest(rod: &Rod) -> Real {
    rod.velocities()
        .iter()
        .map(|v| v.norm())
        .fold(0.0, Real::max)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

fn run(r: &Run) {
    let tube = BentTube {
        lumen_radius: 2e-3,
        bend_radius: 0.015,
        angle: 120f64.to_radians(),
        lead_in: 0.08,
        lead_out: 0.2,
    };
    let spec = nitinol_wire(0.199, r.friction);
    let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::x(), 1e-3);
    rod.lay_along(|s| tube.centreline(s), 0.01);
    rod.clamp(0);
    let mut contact = LumenContact::new(ContactStiffness {
        normal: 1e4,
        tangential: 1e4,
        onset: 5e-5,
    });
    let mut params = RodIntegration::new(1e-3);
    params.mass_damping = 50.0;
    params.max_newton = r.newton;
    let mut euler = RodEuler::new();
    let (mut times, mut iterations, mut touching, mut unconverged) = (Vec::new(), 0, 0, 0);
    let steps = 3200;
    for step in 0..steps {
        let t = step as Real * params.dt;
        let speed = 0.05 * (2.0 * std::f64::consts::PI * t).sin();
        let (x0, q0) = (rod.positions()[0], rod.orientations()[0]);
        rod.drive(0, x0 + Vec3::x() * speed * params.dt, q0);
        let started = Instant::now();
        let mut load = AgainstLumen {
            contact: &mut contact,
            lumen: &tube,
        };
        let report = euler
            .step(&mut rod, &params, &mut load)
            .expect("the step stands");
        let elapsed = started.elapsed().as_secs_f64();
        if step >= 200 {
            times.push(elapsed * 1e3);
            iterations += report.newton_iterations;
            touching += contact.touching().0;
            unconverged += usize::from(!report.converged);
        }
    }
    times.sort_by(f64::total_cmp);
    let n = times.len() as f64;
    println!(
        "{:<28} p50 {:.3} ms  p99 {:.3} ms  max {:.3} ms  Newton {:.1}/step  touching {:.0} nodes  unconverged {}/{}",
        r.name,
        percentile(&times, 0.5),
        percentile(&times, 0.99),
        times[times.len() - 1],
        iterations as f64 / n,
        touching as f64 / n,
        unconverged,
        times.len()
    );
}

/// `cantilever`: the elastica's cantilever of the CI check (the 0.035 in
/// nitinol wire, 0.1 m, clamped at its base along x, a dead tip load of
/// PL²/EI = 3 along −y), at each element count, 2,000 steps of 1 ms from
/// straight with the check's damping (500 1/s, settled well within them):
/// one JSON line each with the tip (x/L, y/L) and the steps per second.
/// `server/benches/rod_vs_mujoco.py` runs it beside MuJoCo's rod and
/// judges both tips against the elastica it solves itself.
fn cantilever() {
    let length = 0.1;
    let spec = nitinol_wire(length, 0.0);
    let ei = spec.section.stiffness(&spec.body).bend_twist.x;
    for elements in [5, 10, 20, 40, 80] {
        let mut rod = Rod::straight(&spec, Vec3::zeros(), Vec3::x(), length / elements as Real);
        rod.clamp(0);
        let mut loads = vec![Vector6::zeros(); rod.nodes()];
        loads[rod.nodes() - 1][1] = -3.0 * ei / (length * length);
        let mut load = DeadLoad::new(loads);
        let mut params = RodIntegration::new(1e-3);
        params.mass_damping = 500.0;
        let mut euler = RodEuler::new();
        let steps = 2000;
        let started = Instant::now();
        let mut unconverged = 0;
        for _ in 0..steps {
            let report = euler
                .step(&mut rod, &params, &mut load)
                .expect("the step stands");
            unconverged += usize::from(!report.converged);
        }
        let seconds = started.elapsed().as_secs_f64();
        let tip = rod.positions()[rod.nodes() - 1] / length;
        let fastest = fastest(&rod);
        println!(
            "{{\"code\": \"vesselsim\", \"elements\": {elements}, \"tip\": [{}, {}], \"steps_per_s\": {}, \"largest_speed_m_per_s\": {fastest:e}, \"unconverged_steps\": {unconverged}}}",
            tip.x,
            tip.y,
            steps as f64 / seconds
        );
    }
}

/// `tube`: the same wire pushed round a rigid, frictionless 90° bend
/// (`BentTube`: a 2 mm lumen radius, a 20 mm bend radius, the introducer
/// on the axis 10 mm before the bend, pointing along it), from 10 mm to
/// 50 mm in at 50 mm/s, then held for 1.2 s with mass damping 50 1/s
/// (2,000 steps of 1 ms; settled well before the end): one JSON line per
/// element count with the settled tip (m), the deepest node in the wall
/// (m) and the steps per second, the problem's numbers echoed so that
/// `rod_vs_mujoco.py`, which builds MuJoCo's tube and solves the rigid
/// answer itself, can check it is the same problem. Contact 10⁵ N/m a
/// node, as the stability grid's wire in its bend.
fn tube() {
    let (length, lead, bend, lumen) = (0.05, 0.01, 0.02, 2e-3);
    let tube = BentTube {
        lumen_radius: lumen,
        bend_radius: bend,
        angle: std::f64::consts::FRAC_PI_2,
        lead_in: lead,
        lead_out: 0.1,
    };
    let introducer = Introducer {
        entry: tube.centreline(0.0).0,
        direction: Vec3::x(),
    };
    let contact = ContactStiffness {
        normal: 1e5,
        tangential: 1e5,
        onset: 5e-5,
    };
    let (start, speed, hold) = (0.01, 0.05, 1200);
    for elements in [5, 10, 20, 40, 80] {
        let h = length / elements as Real;
        let spec = nitinol_wire(length, 0.0);
        let mut d = Deployed::new(spec, introducer, h, start, contact).expect("deployed");
        let mut params = RodIntegration::new(1e-3);
        params.mass_damping = 50.0;
        let push = ((length - start) / (speed * params.dt)).round() as usize;
        let started = Instant::now();
        let mut unconverged = 0;
        for step in 1..=push + hold {
            let joints = Joints {
                insertion: (start + speed * params.dt * step as Real).min(length),
                rotation: 0.0,
            };
            let report = d
                .step(joints, &params, &tube, &mut Unloaded)
                .expect("the step stands");
            unconverged += usize::from(!report.converged);
        }
        let seconds = started.elapsed().as_secs_f64();
        let (tip, _) = d.tip();
        let rod = d.rod();
        let deepest = rod
            .positions()
            .iter()
            .filter_map(|p| tube.wall_near(p, rod.radius(0), 0.0))
            .map(|w| w.depth)
            .fold(0.0, Real::max);
        let fastest = fastest(rod);
        println!(
            "{{\"code\": \"vesselsim\", \"elements\": {}, \"nodes\": {}, \"tip\": [{}, {}, {}], \"deepest_m\": {deepest:e}, \"steps_per_s\": {}, \"largest_speed_m_per_s\": {fastest:e}, \"unconverged_steps\": {unconverged}, \"problem\": {{\"length\": {length}, \"lead\": {lead}, \"bend_radius\": {bend}, \"lumen_radius\": {lumen}, \"start\": {start}, \"speed\": {speed}, \"hold_s\": {}, \"dt\": {}, \"steps\": {}}}}}",
            rod.nodes() - 1,
            rod.nodes(),
            tip.x,
            tip.y,
            tip.z,
            (push + hold) as f64 / seconds,
            hold as Real * params.dt,
            params.dt,
            push + hold
        );
    }
}

fn main() {
    // `cargo bench` passes `--bench`; any other argument filters by name.
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if filter.iter().any(|f| f == "cantilever") {
        cantilever();
        return;
    }
    if filter.iter().any(|f| f == "tube") {
        tube();
        return;
    }
    for r in [
        Run {
            name: "guidewire_200/frictionless",
            friction: 0.0,
            newton: 12,
        },
        Run {
            name: "guidewire_200/mu_0.2",
            friction: 0.2,
            newton: 12,
        },
        Run {
            name: "guidewire_200/mu_0.2_newton_4",
            friction: 0.2,
            newton: 4,
        },
    ] {
        if filter.is_empty() || filter.iter().any(|f| r.name.contains(f.as_str())) {
            run(&r);
        }
    }
}
