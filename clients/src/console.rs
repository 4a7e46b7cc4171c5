//! The master console's replay: a device trace (or a scripted motion)
//! sent to the server as `servo_cp` — and, where the trace records a tip
//! force, as a `servo_cf` at the surface point under the tool — paced in
//! one of two ways:
//!
//! - **real time**: each pose at its trace time on the wall clock, as a
//!   device would send it;
//! - **lockstep**: each pose for the server's next step, sent when the
//!   server's frame for the current step arrives. The motion then follows
//!   simulated time, not the client's clock, so a replay over a live server
//!   reproduces the batch run's physics up to the rare pose that misses its
//!   step (it lands one step late).

use crate::connection::{ClientError, Connection};
use crate::proto::messages::{
    Command, DisplacementStream, ForceTarget, NodeSet, Output, ServerState, ServoCf, ServoCp,
    Subscribe,
};
use serde::Serialize;
use std::time::{Duration, Instant};
use vesselsim_core::trace::ToolTrace;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    RealTime,
    Lockstep,
}

pub struct ReplayOptions {
    pub pacing: Pacing,
    /// Start over at the end of the trace.
    pub repeat: bool,
    /// Stop after this long (trace time); the trace's length when absent
    /// (with `repeat`, required).
    pub duration_s: Option<f64>,
    /// The server's step (s), for lockstep pacing.
    pub dt: f64,
}

/// What the console did, and what the server told it.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct ConsoleReport {
    pub poses_sent: u64,
    pub forces_sent: u64,
    /// Times the trace was started over.
    pub loops: u64,
    /// Trace time covered (s).
    pub trace_time_s: f64,
    pub wall_s: f64,
    /// Errors the server answered with (refused commands).
    pub errors: Vec<String>,
    /// The reasons of the FAULTs the server reported (over TCP).
    pub faults: Vec<String>,
    /// Contact samples seen (lockstep over TCP subscribes to them).
    pub contact_samples: u64,
    pub steps_in_contact: u64,
    pub max_force_n: f64,
    pub mean_force_n: f64,
    /// Largest node displacement in the frames seen (m).
    pub max_displacement_m: f64,
    /// Largest node displacement in the last frame seen (m).
    pub final_max_displacement_m: f64,
}

impl ConsoleReport {
    /// How the run ended for the exit status: a FAULT the server reported
    /// first, then any command it refused.
    pub fn ending(&self) -> Result<(), crate::cli::Ending> {
        crate::cli::ending_of(&self.faults, &self.errors)
    }
}

/// The scripted motions `vessel-console --script NAME` knows, for a quick
/// session without a recording.
pub const SCRIPTS: [&str; 2] = ["poke", "slide"];

/// A scripted motion as a trace (1 kHz samples): `poke` goes out from the
/// tube's axis to 0.3 mm past the 3 mm lumen at mid-length and back
/// (1 s each way); `slide` goes out, slides 10 mm along the wall and back.
pub fn scripted(name: &str) -> Option<ToolTrace> {
    let smooth = |u: f64| {
        let u = u.clamp(0.0, 1.0);
        u * u * (3.0 - 2.0 * u)
    };
    let (duration, f): (f64, Box<dyn Fn(f64) -> [f64; 3]>) = match name {
        "poke" => (
            2.0,
            Box::new(move |t: f64| {
                let x = if t < 1.0 { smooth(t) } else { smooth(2.0 - t) };
                [0.0023 * x, 0.0, 0.015]
            }),
        ),
        "slide" => (
            4.0,
            Box::new(move |t: f64| {
                let out = smooth(t) - smooth(t - 3.0);
                let along = smooth((t - 1.0) / 2.0);
                [0.0023 * out, 0.0, 0.010 + 0.010 * along]
            }),
        ),
        _ => return None,
    };
    let mut text = String::from("t,x,y,z\n");
    let n = (duration * 1000.0) as usize;
    for k in 0..=n {
        let t = k as f64 / 1e3;
        let p = f(t);
        text.push_str(&format!("{t:.3},{:.9},{:.9},{:.9}\n", p[0], p[1], p[2]));
    }
    vesselsim_io::trace::parse(std::path::Path::new(name), &text).ok()
}

/// Replays `trace` on `conn`. `progress(trace_time)` is called about once
/// a second.
pub fn replay(
    conn: &mut Connection,
    trace: &ToolTrace,
    opts: &ReplayOptions,
    mut progress: impl FnMut(f64),
) -> Result<ConsoleReport, ClientError> {
    let span = trace.span().1;
    let duration = opts.duration_s.unwrap_or(span);
    let mut report = ConsoleReport::default();
    let mut hint = 0;
    let mut fhint = 0;
    let mut seq = 0u64;
    let start = Instant::now();
    let mut last_progress = start;
    let mut force_sum = 0.0;
    // Trace time → (loop, time within the trace).
    let at = |t: f64| -> (u64, f64) {
        if opts.repeat && span > 0.0 {
            ((t / span).floor() as u64, t % span)
        } else {
            (0, t.min(span))
        }
    };
    let mut send_pose = |conn: &mut Connection, t: f64, report: &mut ConsoleReport| {
        let (lp, tt) = at(t);
        report.loops = lp;
        let (p, q) = trace.pose_at(tt, &mut hint);
        let q = q.into_inner();
        seq += 1;
        conn.send(&Command::ServoCp(ServoCp {
            seq,
            client_time_s: t,
            position_m: [p.x, p.y, p.z],
            orientation: [q.w, q.i, q.j, q.k],
        }))?;
        report.poses_sent += 1;
        if let Some(f) = trace.force_at(tt, &mut fhint) {
            // The recorded tip force replaces the previous one.
            conn.send(&Command::ClearForces)?;
            seq += 1;
            conn.send(&Command::ServoCf(ServoCf {
                seq,
                force_n: [f.x, f.y, f.z],
                target: ForceTarget::SurfacePoint([p.x, p.y, p.z]),
            }))?;
            report.forces_sent += 1;
        }
        report.trace_time_s = t;
        Ok::<(), ClientError>(())
    };
    let mut absorb = |out: &Output, report: &mut ConsoleReport| match out {
        Output::Error(e) if report.errors.len() < 100 => {
            report.errors.push(e.message.clone());
        }
        Output::State(s) if s.state == ServerState::Fault && report.faults.len() < 100 => {
            report.faults.push(s.reason.clone());
        }
        Output::MeasuredCf(c) => {
            report.contact_samples += 1;
            if c.in_contact {
                let f = c.force_n.iter().map(|v| v * v).sum::<f64>().sqrt();
                report.steps_in_contact += 1;
                report.max_force_n = report.max_force_n.max(f);
                force_sum += f;
            }
        }
        Output::Displacements(d) => {
            let mut frame_max: f64 = 0.0;
            for u in &d.displacements_m {
                let n = ((u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) as f64).sqrt();
                frame_max = frame_max.max(n);
            }
            report.max_displacement_m = report.max_displacement_m.max(frame_max);
            report.final_max_displacement_m = frame_max;
        }
        _ => {}
    };
    // In lockstep, the simulated time of the frame the trace started
    // from: a contact sample counts if its step carried one of the
    // trace's poses (after that frame, up to the trace's end).
    let mut trace_start: Option<f64> = None;
    let is_outside_trace = |out: &Output, start: Option<f64>| match out {
        Output::MeasuredCf(c) => {
            start.is_none_or(|b| c.sim_time_s <= b + 1e-12 || c.sim_time_s - b > duration + 1e-9)
        }
        _ => false,
    };
    match opts.pacing {
        Pacing::RealTime => {
            // The server's state, to know of a FAULT (over shared memory
            // a master hears it over its lease, an observer from the
            // contact samples).
            conn.send(&Command::Subscribe(Subscribe {
                displacements: None,
                contact: false,
                state: true,
                stats: false,
            }))?;
            let period = trace
                .samples
                .windows(2)
                .map(|w| w[1].t - w[0].t)
                .fold(f64::INFINITY, f64::min)
                .clamp(1e-4, 0.1);
            let mut t = 0.0;
            while t <= duration {
                send_pose(conn, t, &mut report)?;
                while let Some(out) = conn.recv_timeout(Duration::ZERO)? {
                    absorb(&out, &mut report);
                }
                t += period;
                let due = start + Duration::from_secs_f64(t);
                let now = Instant::now();
                if due > now {
                    std::thread::sleep(due - now);
                }
                if last_progress.elapsed() >= Duration::from_secs(1) {
                    last_progress = Instant::now();
                    progress(t);
                }
            }
        }
        Pacing::Lockstep => {
            conn.send(&Command::Subscribe(Subscribe {
                displacements: Some(DisplacementStream {
                    decimation: 1,
                    nodes: NodeSet::All,
                }),
                contact: true,
                state: true,
                stats: false,
            }))?;
            // The first pose before the run starts: the server's next step.
            let mut base: Option<f64> = None;
            loop {
                let Some(out) = conn.recv_timeout(Duration::from_secs(5))? else {
                    return Err(ClientError::Lost(
                        "no frame from the server within 5 s".into(),
                    ));
                };
                if let Output::Displacements(d) = &out {
                    // Trace time runs from the first frame seen.
                    let b = *base.get_or_insert(d.sim_time_s);
                    let t = d.sim_time_s - b + opts.dt;
                    if t > duration + 1e-9 {
                        break;
                    }
                    absorb(&out, &mut report);
                    send_pose(conn, t, &mut report)?;
                    if last_progress.elapsed() >= Duration::from_secs(1) {
                        last_progress = Instant::now();
                        progress(t);
                    }
                } else if !is_outside_trace(&out, base) {
                    absorb(&out, &mut report);
                }
            }
            trace_start = base;
        }
    }
    // Whatever the server still says about the last commands (errors;
    // in lockstep the frames after the trace's end are not counted, but
    // the last steps' contact samples may come after their frames).
    let lockstep = opts.pacing == Pacing::Lockstep;
    let drain_until = Instant::now() + Duration::from_millis(50);
    while Instant::now() < drain_until {
        match conn.recv_timeout(Duration::from_millis(5))? {
            Some(Output::Error(e)) if report.errors.len() < 100 => report.errors.push(e.message),
            Some(out @ Output::State(_)) => absorb(&out, &mut report),
            Some(out @ Output::MeasuredCf(_)) if lockstep => {
                if !is_outside_trace(&out, trace_start) {
                    absorb(&out, &mut report)
                }
            }
            Some(out) if !lockstep => absorb(&out, &mut report),
            Some(_) => {}
            None => break,
        }
    }
    report.wall_s = start.elapsed().as_secs_f64();
    if report.steps_in_contact > 0 {
        report.mean_force_n = force_sum / report.steps_in_contact as f64;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripted_motions_reach_the_wall_and_come_back() {
        for name in SCRIPTS {
            let t = scripted(name).unwrap();
            let (first, last) = (
                t.samples[0].position,
                t.samples[t.samples.len() - 1].position,
            );
            let peak = t.samples.iter().map(|s| s.position.x).fold(0.0, f64::max);
            // Out to 2.3 mm (a 1 mm tool 0.3 mm past the 3 mm lumen), and
            // back to the axis at the end.
            assert!((peak - 0.0023).abs() < 1e-9, "{name}: peak {peak}");
            assert!(first.x.abs() < 1e-12 && last.x.abs() < 1e-12, "{name}");
        }
        assert!(scripted("stab").is_none());
    }
}
