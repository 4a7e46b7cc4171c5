//! The instrument's stability grid: a 0.035 in guidewire deployed through
//! a rigid 90° bend of a 4 mm lumen with friction along its length, one
//! parameter at a time pushed to its extreme around the reference (E 60
//! GPa, 1 ms steps, 5 cm/s, μ 0.2):
//!
//! - bending stiffness over three decades (E 60 MPa … 60 GPa: a polymer
//!   tip to a steel-like core);
//! - time step 0.1 … 5 ms;
//! - insertion speed 1 … 200 mm/s;
//! - friction coefficient 0 … 0.5.
//!
//! Each case pushes the wire for a simulated second and is judged
//! **stable** when every step stands, every force is finite and the tip
//! stays inside the lumen; a refused step (the step's own refusal: a
//! tangent not positive definite, a value not finite) stops the case and
//! is reported with its step. Steps whose Newton iterations ran out are
//! kept (the last iterate stands, as the wall's linearised step does) and
//! counted.

use super::deployment::{Deployed, Introducer, Joints};
use super::implicit_rod::{RodIntegration, RodStepError, Unloaded};
use super::lumen::{BentTube, Lumen};
use super::rod::InstrumentSpec;
use super::section::{RodMaterial, Section};
use super::shape::PreShape;
use super::wall_contact::ContactStiffness;
use crate::{Real, Vec3};

/// How a case ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InstrumentOutcome {
    Stable,
    /// A step was refused: the case stops there.
    Refused {
        step: usize,
        why: RodStepError,
    },
    /// Every step stood but the tip left the lumen by more than its radius,
    /// or a force was not finite.
    Escaped {
        step: usize,
    },
}

/// One case of the grid and what it measured.
#[derive(Debug, Clone, PartialEq)]
pub struct InstrumentCase {
    pub axis: &'static str,
    pub value: String,
    pub outcome: InstrumentOutcome,
    pub steps: usize,
    /// Steps kept with Newton's iterations run out.
    pub unconverged: usize,
    pub mean_newton: Real,
    /// The largest axial force the drive applied (N).
    pub largest_push_n: Real,
}

/// The parameters of one case.
#[derive(Debug, Clone, Copy)]
struct Extreme {
    young: Real,
    dt: Real,
    speed: Real,
    friction: Real,
}

const REFERENCE: Extreme = Extreme {
    young: 60e9,
    dt: 1e-3,
    speed: 0.05,
    friction: 0.2,
};

fn tube() -> BentTube {
    BentTube {
        lumen_radius: 2e-3,
        bend_radius: 0.015,
        angle: std::f64::consts::FRAC_PI_2,
        lead_in: 0.03,
        lead_out: 0.2,
    }
}

fn run(axis: &'static str, value: String, x: Extreme, duration: Real) -> InstrumentCase {
    let spec = InstrumentSpec {
        length: 0.3,
        section: Section {
            outer_diameter: 0.889e-3,
            inner_diameter: 0.0,
        },
        body: RodMaterial::from_poisson(x.young, 0.33, 6450.0),
        tip: None,
        shape: PreShape::Straight,
        friction: x.friction,
    };
    let tube = tube();
    let introducer = Introducer {
        entry: tube.centreline(0.0).0,
        direction: Vec3::x(),
    };
    // 10⁵ N/m a node: under the grid's largest push (13 N at μ 0.5, a stiff
    // wire jammed in the bend) the tip stays inside; at 10⁴ N/m it went
    // through the wall there (9.5 N at step 591).
    let contact = ContactStiffness {
        normal: 1e5,
        tangential: 1e5,
        onset: 5e-5,
    };
    let mut case = InstrumentCase {
        axis,
        value,
        outcome: InstrumentOutcome::Stable,
        steps: 0,
        unconverged: 0,
        mean_newton: 0.0,
        largest_push_n: 0.0,
    };
    let Ok(mut d) = Deployed::new(spec, introducer, 2e-3, 0.02, contact) else {
        return case;
    };
    let mut params = RodIntegration::new(x.dt);
    params.mass_damping = 50.0;
    let steps = (duration / x.dt).round() as usize;
    let mut newton = 0;
    for step in 1..=steps {
        let j = d.joints();
        let next = Joints {
            insertion: j.insertion + x.speed * x.dt,
            rotation: j.rotation,
        };
        match d.step(next, &params, &tube, &mut Unloaded) {
            Ok(r) => {
                newton += r.newton_iterations;
                case.unconverged += usize::from(!r.converged);
            }
            Err(why) => {
                case.outcome = InstrumentOutcome::Refused { step, why };
                break;
            }
        }
        case.steps = step;
        let push = d.effort().force;
        let finite = push.is_finite()
            && d.contact()
                .forces()
                .iter()
                .all(|f| f.iter().all(|v| v.is_finite()));
        let (tip, _) = d.tip();
        let outside = tube
            .wall_near(&tip, 0.0, 0.0)
            .is_some_and(|w| w.depth > 0.5 * 0.889e-3);
        if !finite || outside {
            case.outcome = InstrumentOutcome::Escaped { step };
            break;
        }
        case.largest_push_n = case.largest_push_n.max(push.abs());
    }
    case.mean_newton = newton as Real / case.steps.max(1) as Real;
    case
}

/// The grid, each case `duration` seconds of simulated time.
pub fn instrument_grid(duration: Real) -> Vec<InstrumentCase> {
    let mut cases = Vec::new();
    for young in [60e6, 600e6, 6e9, 60e9] {
        let x = Extreme { young, ..REFERENCE };
        cases.push(run("E (Pa)", format!("{young:e}"), x, duration));
    }
    for dt in [1e-4, 1e-3, 5e-3] {
        let x = Extreme { dt, ..REFERENCE };
        cases.push(run("dt (s)", format!("{dt:e}"), x, duration));
    }
    for speed in [0.001, 0.05, 0.2] {
        let x = Extreme { speed, ..REFERENCE };
        cases.push(run("insertion (m/s)", format!("{speed}"), x, duration));
    }
    for friction in [0.0, 0.2, 0.5] {
        let x = Extreme {
            friction,
            ..REFERENCE
        };
        cases.push(run("friction μ", format!("{friction}"), x, duration));
    }
    cases
}

/// The grid as a Markdown section.
pub fn instrument_report(cases: &[InstrumentCase], duration: Real) -> String {
    let mut s = format!(
        "\n## Instruments (issue 33)\n\n\
         A 0.035 in guidewire (ν 0.33, 6,450 kg/m³, 2 mm elements) deployed from 2 cm through a\n\
         rigid 90° bend of 15 mm radius in a 4 mm lumen, pushed for {duration} s of simulated time;\n\
         reference E 60 GPa, dt 1 ms, 5 cm/s, μ 0.2, one value pushed at a time\n\
         (`server/src/instrument/extremes.rs`). **ok**: every step stood, every force finite, the tip\n\
         inside the lumen; **refused@k**: the rod's step refused step k (the case stops there);\n\
         **escaped@k**: the tip left the lumen or a force was not finite. Steps whose Newton\n\
         iterations (at most 12) ran out are kept and counted.\n\n\
         | axis | value | outcome | steps | unconverged | Newton a step | largest push (N) |\n\
         |---|---|---|---:|---:|---:|---:|\n"
    );
    for c in cases {
        let outcome = match c.outcome {
            InstrumentOutcome::Stable => "ok".to_string(),
            InstrumentOutcome::Refused { step, why } => format!("refused@{step} ({why})"),
            InstrumentOutcome::Escaped { step } => format!("escaped@{step}"),
        };
        s.push_str(&format!(
            "| {} | {} | {outcome} | {} | {} | {:.1} | {:.3} |\n",
            c.axis, c.value, c.steps, c.unconverged, c.mean_newton, c.largest_push_n
        ));
    }
    s
}
