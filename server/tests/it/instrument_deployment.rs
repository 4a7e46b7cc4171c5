//! An instrument pushed, pulled and turned through an introducer: the
//! tip goes where the joints send it, smoothly while nodes are added and
//! removed at the entry, and the drive feels the drag it overcomes.

use crate::common::{nitinol_wire, wall_contact};
use vesselsim::instrument::{
    BentTube, Deployed, InstrumentSpec, Introducer, Joints, PreShape, RodIntegration, Unloaded,
};
use vesselsim::{Real, Vec3};

fn wire() -> InstrumentSpec {
    nitinol_wire(0.3)
}

/// A straight open tube along x, 4 mm across.
fn straight_tube() -> BentTube {
    BentTube {
        lumen_radius: 2e-3,
        bend_radius: 0.01,
        angle: 0.0,
        lead_in: 0.05,
        lead_out: 0.5,
    }
}

fn deployed(insertion: Real) -> Deployed {
    let introducer = Introducer {
        entry: Vec3::zeros(),
        direction: Vec3::x(),
    };
    let contact = wall_contact();
    Deployed::new(wire(), introducer, 2e-3, insertion, contact).expect("a valid deployment")
}

/// Drives the joints at `speed` (m/s) and `turn` (rad/s) for `steps` of
/// 1 ms: the tip's speed along x at each step and the node counts.
fn drive(d: &mut Deployed, speed: Real, turn: Real, steps: usize) -> (Vec<Real>, Vec<usize>) {
    let tube = straight_tube();
    let mut params = RodIntegration::new(1e-3);
    params.mass_damping = 50.0;
    let (mut speeds, mut nodes) = (Vec::new(), Vec::new());
    for _ in 0..steps {
        let j = d.joints();
        let next = Joints {
            insertion: j.insertion + speed * params.dt,
            rotation: j.rotation + turn * params.dt,
        };
        let before = d.tip().0.x;
        let report = d
            .step(next, &params, &tube, &mut Unloaded)
            .expect("the step stands");
        assert!(report.converged, "{report:?}");
        speeds.push((d.tip().0.x - before) / params.dt);
        nodes.push(d.rod().nodes());
    }
    (speeds, nodes)
}

#[test]
fn a_pushed_wire_advances_its_tip_smoothly_while_nodes_are_added() {
    // 10 cm/s for 1 s through a straight lumen, from 1 cm in: the tip
    // keeps to the insertion (an axial strain of 1e-7 under the drag), its
    // speed within 2 % of the drive's at every step after the first 20
    // (the start-up from rest), nodes added one per element pushed in.
    let mut d = deployed(0.01);
    let start_nodes = d.rod().nodes();
    let (speeds, nodes) = drive(&mut d, 0.1, 0.0, 1000);
    let insertion = d.joints().insertion;
    assert!((insertion - 0.11).abs() < 1e-9);
    let tip = d.tip().0;
    assert!(
        (tip.x - insertion).abs() < 1e-5,
        "the tip is at {tip:?}, {insertion} m inserted"
    );
    for (k, v) in speeds.iter().enumerate().skip(20) {
        assert!(
            (v / 0.1 - 1.0).abs() < 0.02,
            "step {k}: the tip moved at {v} m/s"
        );
    }
    let added = nodes.last().unwrap() - start_nodes;
    assert!(
        (added as Real - 0.1 / 2e-3).abs() <= 1.0,
        "{added} nodes added for 10 cm in 2 mm elements"
    );
    // The drive pushes the inserted wire through the drag: with damping α,
    // F = α ρA L v; within 5 % (the lumen takes nothing: no contact).
    let stiff = wire().section.stiffness(&wire().body);
    let drag = 50.0 * stiff.linear_density * insertion * 0.1;
    let felt = d.effort().force;
    assert!(
        (felt / drag - 1.0).abs() < 0.05,
        "the drive feels {felt} N, the drag is {drag} N"
    );
}

#[test]
fn a_pulled_wire_withdraws_its_tip_smoothly_while_nodes_are_removed() {
    let mut d = deployed(0.15);
    let start_nodes = d.rod().nodes();
    let (speeds, nodes) = drive(&mut d, -0.1, 0.0, 1000);
    let insertion = d.joints().insertion;
    assert!((d.tip().0.x - insertion).abs() < 1e-5);
    for (k, v) in speeds.iter().enumerate().skip(20) {
        assert!(
            (v / -0.1 - 1.0).abs() < 0.02,
            "step {k}: the tip moved at {v} m/s"
        );
    }
    let removed = start_nodes - nodes.last().unwrap();
    assert!(
        (removed as Real - 50.0).abs() <= 1.0,
        "{removed} nodes removed for 10 cm"
    );
}

#[test]
fn a_turned_wire_turns_its_tip() {
    // 2 rad/s for 1 s with the wire half inserted: the tip's frame follows
    // the drive's turn (twist is quasi-static: a wire's rotary inertia is
    // 10⁻¹⁵ kg·m²), within 1 mrad.
    let mut d = deployed(0.1);
    let d1 = |d: &Deployed| {
        let last = d.rod().nodes() - 1;
        d.rod().orientations()[last] * Vec3::x()
    };
    let before = d1(&d);
    drive(&mut d, 0.0, 2.0, 1000);
    let after = d1(&d);
    let turned = before
        .cross(&after)
        .dot(&Vec3::x())
        .atan2(before.dot(&after));
    assert!(
        (turned - 2.0).abs() < 1e-3,
        "the tip turned {turned} rad, the drive 2 rad"
    );
}

#[test]
fn an_insertion_outside_the_instrument_is_refused_by_value() {
    let introducer = Introducer {
        entry: Vec3::zeros(),
        direction: Vec3::x(),
    };
    let contact = wall_contact();
    for bad in [0.0, 0.4, Real::NAN] {
        let e = Deployed::new(wire(), introducer, 2e-3, bad, contact).unwrap_err();
        assert!(e.contains("insertion") && e.contains("expected"), "{e}");
    }
}

/// Drives a deployment along instrument 0 of a joint trace, 1 ms a step,
/// through a bend with friction: every node's position at the end.
fn replay(trace: &vesselsim::joint_trace::JointTrace) -> Vec<Vec3> {
    let tube = BentTube {
        lumen_radius: 2e-3,
        bend_radius: 0.015,
        angle: std::f64::consts::FRAC_PI_2,
        lead_in: 0.03,
        lead_out: 0.3,
    };
    let mut spec = wire();
    spec.friction = 0.2;
    spec.shape = PreShape::angled(0.7, 0.006);
    let (insertion, _) = trace.joints_at(0, 0.0, &mut 0);
    let introducer = Introducer {
        entry: tube.centreline(0.0).0,
        direction: Vec3::x(),
    };
    let contact = wall_contact();
    let mut d = Deployed::new(spec, introducer, 2e-3, insertion, contact).unwrap();
    let mut params = RodIntegration::new(1e-3);
    params.mass_damping = 50.0;
    let mut hint = 0;
    let steps = (trace.duration() / params.dt).round() as usize;
    for k in 1..=steps {
        let (insertion, rotation) = trace.joints_at(0, k as Real * params.dt, &mut hint);
        let j = Joints {
            insertion,
            rotation,
        };
        d.step(j, &params, &tube, &mut Unloaded)
            .expect("the step stands");
    }
    let last = trace.samples.last().unwrap().joints[0];
    assert!((d.joints().insertion - last.0).abs() < 1e-12);
    assert!((d.joints().rotation - last.1).abs() < 1e-12);
    d.rod().positions().to_vec()
}

#[test]
fn a_recorded_push_and_turn_replays_the_same_every_time() {
    // A console's log (mm and degrees, 100 Hz) pushing an angled tip 4 cm
    // into a bend while turning it back and forth, read by the io crate and
    // replayed at 1 ms twice: the same wire, bit for bit, both times.
    let mut text = String::from("t[ms],wire.insertion[mm],wire.rotation[deg]\n");
    for k in 0..=60 {
        let t = k as Real * 10.0;
        let insertion = 20.0 + 40.0 * (t / 600.0);
        let rotation = 90.0 * (t / 200.0 * std::f64::consts::PI).sin();
        text += &format!("{t},{insertion},{rotation}\n");
    }
    let trace = vesselsim_io::joint_trace::parse(std::path::Path::new("push.csv"), &text).unwrap();
    let (first, second) = (replay(&trace), replay(&trace));
    assert_eq!(first, second, "two replays of one trace differ");
    assert!(first.iter().all(|p| p.iter().all(|v| v.is_finite())));
}
