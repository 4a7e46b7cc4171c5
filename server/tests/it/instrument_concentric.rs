//! A guidewire in a catheter through one introducer, each driven on its
//! own: the wire stays in the catheter's bore wherever the catheter goes,
//! goes on past its tip, and the catheter follows it over the bend.

use crate::common::wall_contact;
use vesselsim::instrument::{
    BentTube, Bore, Concentric, Deployed, DistalSegment, InstrumentSpec, Introducer, Joints,
    PreShape, RodIntegration, RodMaterial, Section,
};
use vesselsim::{Real, Vec3};

fn tube() -> BentTube {
    BentTube {
        lumen_radius: 2.5e-3,
        bend_radius: 0.02,
        angle: 60f64.to_radians(),
        lead_in: 0.03,
        lead_out: 0.3,
    }
}

fn pair() -> Concentric {
    let tube = tube();
    let introducer = Introducer {
        entry: tube.centreline(0.0).0,
        direction: Vec3::x(),
    };
    let contact = wall_contact();
    // A 5 F polymer catheter, 1.1 mm bore; a 0.035 in nitinol wire whose
    // last 8 cm are soft (a tapered core: EI a hundredth of the body's), as
    // a guidewire's are.
    let catheter = InstrumentSpec {
        length: 0.5,
        section: Section {
            outer_diameter: 1.67e-3,
            inner_diameter: 1.1e-3,
        },
        body: RodMaterial::from_poisson(3e9, 0.4, 1200.0),
        tip: None,
        shape: PreShape::Straight,
        friction: 0.1,
    };
    let wire = InstrumentSpec {
        length: 0.6,
        section: Section {
            outer_diameter: 0.889e-3,
            inner_diameter: 0.0,
        },
        body: RodMaterial::from_poisson(60e9, 0.33, 6450.0),
        tip: Some(DistalSegment {
            length: 0.08,
            material: RodMaterial::from_poisson(0.6e9, 0.33, 6450.0),
            friction: 0.05,
        }),
        shape: PreShape::Straight,
        friction: 0.05,
    };
    let outer = Deployed::new(catheter, introducer, 2e-3, 0.02, contact).unwrap();
    let inner = Deployed::new(wire, introducer, 2e-3, 0.03, contact).unwrap();
    Concentric::new(outer, inner).unwrap()
}

/// How far (m) the worst inner node beside the bore sits past where the
/// bore's wall holds it. Nodes within a wire radius of the catheter's tip
/// are at its opening, where the wire leaves at an angle: not counted.
fn worst_escape(c: &Concentric) -> Real {
    let bore = Bore {
        outer: c.outer.rod(),
        radius: 0.55e-3,
    };
    let r = 0.5 * 0.889e-3;
    let x = c.outer.rod().positions();
    let tip = x[x.len() - 1];
    c.inner
        .rod()
        .positions()
        .iter()
        .filter_map(|p| {
            bore.nearest(p)
                .filter(|on| (on.point - tip).norm() > r)
                .map(|on| (p - on.point).norm() + r - 0.55e-3)
        })
        .fold(Real::NEG_INFINITY, Real::max)
}

#[test]
fn a_guidewire_stays_in_its_catheter_and_the_catheter_follows_it_over_the_bend() {
    // The wire first, 10 cm/s for 0.5 s through the 60° bend ahead of the
    // catheter; then the catheter over it, 10 cm/s for 0.5 s, the wire
    // held. Every step of both stands; no wire node beside the bore gets
    // through the catheter's 0.285 mm wall (measured: 0.10 mm into it at
    // worst, a 10⁴ N/m penalty under the catheter's push over the wire at
    // the bend; nodes at the tip's opening, where the wire leaves at an
    // angle, not counted); the wire's tip ends 1 cm past the catheter's,
    // as the joints say.
    let mut c = pair();
    let tube = tube();
    let mut params = RodIntegration::new(1e-3);
    params.mass_damping = 50.0;
    params.max_newton = 20;
    let mut worst: Real = Real::NEG_INFINITY;
    for (outer_speed, inner_speed) in [(0.0, 0.1), (0.1, 0.0)] {
        for _ in 0..500 {
            let (o, i) = (c.outer.joints(), c.inner.joints());
            let outer = Joints {
                insertion: o.insertion + outer_speed * params.dt,
                ..o
            };
            let inner = Joints {
                insertion: i.insertion + inner_speed * params.dt,
                ..i
            };
            c.step(outer, inner, &params, &tube)
                .expect("both steps stand");
            worst = worst.max(worst_escape(&c));
        }
    }
    assert!(
        worst < 0.285e-3,
        "a wire node sat {worst} m into the catheter's wall"
    );
    let (wire_tip, _) = c.inner.tip();
    let (catheter_tip, _) = c.outer.tip();
    let (w, k) = (c.inner.joints().insertion, c.outer.joints().insertion);
    assert!(
        (w - 0.08).abs() < 1e-9 && (k - 0.07).abs() < 1e-9,
        "insertions {w}, {k}"
    );
    // Both past the bend: the catheter's tip within the clearance of the
    // wire's path, the wire's tip further on by about the 1 cm more in.
    let ahead = (wire_tip - catheter_tip).norm();
    assert!(
        ahead > 0.008 && ahead < 0.0102,
        "the wire's tip is {ahead} m past the catheter's"
    );
}
