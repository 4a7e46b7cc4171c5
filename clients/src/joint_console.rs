//! The console of a vascular robot: a recorded push-and-turn at the
//! instruments' joints (a [`JointTrace`]) sent to the server as
//! `servo_jp`, each instrument of the trace matched by name to the
//! scene's, at the trace's times on the wall clock (as a console sends
//! it); what the drive met comes back on the contact stream as
//! `MeasuredJs` (measured_js, measured_jf), summarised in the report.

use crate::connection::{ClientError, Connection};
use crate::proto::messages::{Command, Output, ServerState, ServoJoint, Subscribe};
use serde::Serialize;
use std::time::{Duration, Instant};
use vesselsim_core::joint_trace::JointTrace;

/// How often joint commands go out: 1 kHz, the server's usual rate (a
/// console logs at its own rate; between samples the trace is linear).
pub const COMMAND_PERIOD: Duration = Duration::from_millis(1);

/// What the console sent, and what the drive met.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct JointConsoleReport {
    pub commands_sent: u64,
    pub trace_time_s: f64,
    pub wall_s: f64,
    /// Joint samples received (one a tick while subscribed), and the
    /// ticks of the first and the last: a console that missed none got
    /// `last − first + 1`.
    pub joint_samples: u64,
    pub first_tick: Option<u64>,
    pub last_tick: Option<u64>,
    /// Per instrument of the scene: the largest axial force and torque
    /// (magnitude) the drive applied, and its joints at the last sample.
    pub max_axial_force_n: Vec<f64>,
    pub max_torque_n_m: Vec<f64>,
    pub final_joints: Vec<[f64; 2]>,
    /// Samples that flagged the tip force above the perforation force.
    pub perforation_samples: u64,
    pub errors: Vec<String>,
    pub faults: Vec<String>,
}

impl JointConsoleReport {
    /// A fault first, then a refused command, for the exit status.
    pub fn ending(&self) -> Result<(), crate::cli::Ending> {
        crate::cli::ending_of(&self.faults, &self.errors)
    }

    fn absorb(&mut self, out: &Output) {
        match out {
            Output::Error(e) if self.errors.len() < 100 => self.errors.push(e.message.clone()),
            Output::State(s) if s.state == ServerState::Fault && self.faults.len() < 100 => {
                self.faults.push(s.reason.clone())
            }
            Output::MeasuredJs(j) => {
                self.joint_samples += 1;
                self.first_tick.get_or_insert(j.tick);
                self.last_tick = Some(j.tick);
                let n = j.instruments.len();
                self.max_axial_force_n.resize(n, 0.0);
                self.max_torque_n_m.resize(n, 0.0);
                self.final_joints.resize(n, [0.0; 2]);
                for (k, r) in j.instruments.iter().enumerate() {
                    self.max_axial_force_n[k] = self.max_axial_force_n[k].max(r.effort[0].abs());
                    self.max_torque_n_m[k] = self.max_torque_n_m[k].max(r.effort[1].abs());
                    self.final_joints[k] = r.position;
                    self.perforation_samples += u64::from(r.perforation);
                }
            }
            _ => {}
        }
    }
}

/// The scene's index of each instrument of the trace, by name; the error
/// names the first the scene lacks and those it has.
pub fn match_instruments(trace: &JointTrace, scene: &[String]) -> Result<Vec<u32>, String> {
    trace
        .instruments
        .iter()
        .map(|name| {
            scene
                .iter()
                .position(|s| s == name)
                .map(|k| k as u32)
                .ok_or_else(|| {
                    format!(
                        "instrument \"{name}\" of the joint trace is not in the served scene; expected one of: {}",
                        scene.join(", ")
                    )
                })
        })
        .collect()
}

/// Replays `trace` on `conn` in real time, instrument `c` of the trace as
/// the scene's `indices[c]`, and reads the joint samples after its end
/// until the instruments are where it ends, or for `settle` at most.
/// `progress(trace_time)` about once a second.
pub fn replay(
    conn: &mut Connection,
    trace: &JointTrace,
    indices: &[u32],
    settle: Duration,
    mut progress: impl FnMut(f64),
) -> Result<JointConsoleReport, ClientError> {
    conn.send(&Command::Subscribe(Subscribe {
        displacements: None,
        contact: true,
        state: true,
        stats: false,
    }))?;
    let mut report = JointConsoleReport::default();
    let duration = trace.duration();
    let start = Instant::now();
    let mut last_progress = start;
    let mut hint = 0;
    let mut seq = 0u64;
    let mut next = start;
    loop {
        let t = start.elapsed().as_secs_f64().min(duration);
        for (c, &k) in indices.iter().enumerate() {
            let (insertion, rotation) = trace.joints_at(c, t, &mut hint);
            seq += 1;
            conn.send(&Command::ServoJp(ServoJoint {
                seq,
                client_time_s: t,
                instrument: k,
                insertion,
                rotation,
            }))?;
            report.commands_sent += 1;
        }
        report.trace_time_s = t;
        if last_progress.elapsed() >= Duration::from_secs(1) {
            progress(t);
            last_progress = Instant::now();
        }
        if t >= duration {
            break;
        }
        next += COMMAND_PERIOD;
        // Read what arrived until the next command is due.
        while let Some(left) = next.checked_duration_since(Instant::now()) {
            match conn.recv_timeout(left)? {
                Some(out) => report.absorb(&out),
                None => break,
            }
        }
    }
    // The drive follows at the scene's rates in simulated time: a server
    // slower than the wall clock is still on its way. Read until every
    // instrument is where the trace ends, or `settle` has passed.
    let end_joints: Vec<(u32, [f64; 2])> = indices
        .iter()
        .enumerate()
        .map(|(c, &k)| {
            let (i, r) = trace.joints_at(c, duration, &mut hint);
            (k, [i, r])
        })
        .collect();
    let arrived = |r: &JointConsoleReport| {
        end_joints
            .iter()
            .all(|(k, j)| r.final_joints.get(*k as usize) == Some(j))
    };
    let end = Instant::now() + settle;
    while let Some(left) = end.checked_duration_since(Instant::now()) {
        if arrived(&report) {
            break;
        }
        match conn.recv_timeout(left)? {
            Some(out) => report.absorb(&out),
            None => break,
        }
    }
    report.wall_s = start.elapsed().as_secs_f64();
    Ok(report)
}
