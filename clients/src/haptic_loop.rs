//! The haptic device loop, over either transport: at the device's rate it
//! reads the latest contact sample without blocking, renders the force at
//! the device's position with the [`HapticRenderer`], and — when it drives
//! the tool itself, as a haptic master does — sends the device's pose as
//! `servo_cp` at the physics rate. It measures what a haptic engineer asks
//! first: sample latency (step end → seen here), staleness of the sample
//! each rendered force came from, and the loop's own wake-up jitter, as
//! HDR histograms. Latency and staleness use the server's wall clock at
//! step end, so they mean something on the same host only.
//!
//! The device is a function of time (a recorded trace or a test's motion):
//! the loop runs the same way in CI as against hardware, minus the motors.
//!
//! With an instrument named ([`LoopOptions::instrument`]), the device is
//! also the robot console's two joints: each tick renders that
//! instrument's drive effort from the newest joint sample (measured_jf:
//! the axial force, cut to the device's maximum, and the torque), zero
//! when the sample is stale or from a fault.

use crate::connection::{ClientError, Connection};
use crate::haptic::{DeviceConfig, HapticRenderer, LocalModel};
use crate::proto::messages::{Command, ServerState, ServoCp, Subscribe};
use hdrhistogram::Histogram;
use serde::Serialize;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct Quantiles {
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

fn quantiles(h: &Histogram<u64>) -> Quantiles {
    if h.is_empty() {
        return Quantiles {
            p50: 0.0,
            p99: 0.0,
            max: 0.0,
        };
    }
    Quantiles {
        p50: h.value_at_quantile(0.5) as f64,
        p99: h.value_at_quantile(0.99) as f64,
        max: h.max() as f64,
    }
}

/// What a run of the loop did (`vessel-haptic --json`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct HapticReport {
    /// Distinct physics samples seen.
    pub samples: u64,
    /// Device ticks rendered.
    pub ticks: u64,
    pub duration_s: f64,
    pub achieved_rate_hz: f64,
    /// Step end on the server → first seen here (µs).
    pub latency_us: Quantiles,
    /// Age of the sample each force was rendered from (µs).
    pub staleness_us: Quantiles,
    /// How late each device tick woke (µs).
    pub jitter_us: Quantiles,
    pub max_force_n: f64,
    /// Fraction of device ticks rendering a non-zero force.
    pub in_contact_fraction: f64,
    /// Ticks whose force was cut to the device maximum.
    pub ticks_clamped: u64,
    /// Largest change of rendered force between two ticks (N).
    pub max_force_step_n: f64,
    /// Poses sent (when the loop drives the tool).
    pub poses_sent: u64,
    /// Distinct samples the server sent in FAULT (rendered as zero).
    pub fault_samples: u64,
    /// Commands (poses) the server refused.
    pub refused: u64,
    /// The first refusal's code and message.
    pub first_refusal: Option<String>,
    /// With an instrument: distinct joint samples seen, their latency (µs),
    /// and the largest axial force (N) and torque (N·m) rendered.
    pub joint_samples: u64,
    pub joint_latency_us: Quantiles,
    pub max_axial_force_n: f64,
    pub max_torque_n_m: f64,
}

/// One rendered tick, for a CSV or a test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tick {
    pub t: f64,
    pub force: [f64; 3],
    pub clamped: bool,
    pub sample_tick: u64,
    pub staleness_us: f64,
    /// The instrument's rendered axial force (N) and torque (N·m); zero
    /// without an instrument, a sample, or with a stale one.
    pub effort: [f64; 2],
}

/// A device's pose as a function of time: position (m), quaternion
/// `[w, x, y, z]`.
pub type DeviceMotion<'a> = &'a mut dyn FnMut(f64) -> ([f64; 3], [f64; 4]);

pub struct LoopOptions {
    pub rate_hz: f64,
    pub duration_s: f64,
    /// How often poses are sent when the loop drives the tool.
    pub physics_hz: f64,
    /// The instrument (its index in the scene) whose drive effort the
    /// device renders, if any.
    pub instrument: Option<u32>,
}

fn unix_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// Runs the loop on `conn` (subscribing it to contact samples). With
/// `device`, the device follows `device(t)` (position m, quaternion
/// `[w,x,y,z]`) and its pose is sent; without, forces are rendered at the
/// sample's own tool position (an observer).
pub fn run(
    conn: &mut Connection,
    device_cfg: &DeviceConfig,
    opts: &LoopOptions,
    mut device: Option<DeviceMotion<'_>>,
    mut on_tick: impl FnMut(&Tick),
) -> Result<HapticReport, ClientError> {
    conn.send(&Command::Subscribe(Subscribe {
        displacements: None,
        contact: true,
        state: false,
        stats: false,
    }))?;
    let renderer = HapticRenderer::new(device_cfg);
    let hist = || Histogram::<u64>::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    let (mut latency, mut staleness, mut jitter) = (hist(), hist(), hist());
    let period = Duration::from_secs_f64(1.0 / opts.rate_hz);
    let pose_period = 1.0 / opts.physics_hz;
    let start = Instant::now();
    let mut deadline = start;
    let mut next_pose = 0.0;
    let mut last_tick = None;
    let mut report = HapticReport {
        samples: 0,
        ticks: 0,
        duration_s: 0.0,
        achieved_rate_hz: 0.0,
        latency_us: quantiles(&latency),
        staleness_us: quantiles(&staleness),
        jitter_us: quantiles(&jitter),
        max_force_n: 0.0,
        in_contact_fraction: 0.0,
        ticks_clamped: 0,
        max_force_step_n: 0.0,
        poses_sent: 0,
        fault_samples: 0,
        refused: 0,
        first_refusal: None,
        joint_samples: 0,
        joint_latency_us: quantiles(&latency),
        max_axial_force_n: 0.0,
        max_torque_n_m: 0.0,
    };
    let mut joint_latency = hist();
    let mut last_joint_tick = None;
    let mut in_contact_ticks = 0u64;
    let mut last_force = [0.0; 3];
    let mut seq = 0u64;
    loop {
        let now = Instant::now();
        let late = now.saturating_duration_since(deadline).as_micros() as u64;
        jitter.saturating_record(late.max(1));
        let t = (now - start).as_secs_f64();
        if t >= opts.duration_s {
            break;
        }
        let mut x = None;
        if let Some(dev) = device.as_deref_mut() {
            let (p, q) = dev(t);
            x = Some(p);
            if t >= next_pose {
                seq += 1;
                conn.send(&Command::ServoCp(ServoCp {
                    seq,
                    client_time_s: t,
                    position_m: p,
                    orientation: q,
                }))?;
                report.poses_sent += 1;
                next_pose += pose_period;
            }
        }
        let sample = conn.latest_contact()?;
        note_refusals(conn, &mut report)?;
        let now_ns = unix_ns();
        let (force, clamped, sample_tick, stale_us) = match &sample {
            Some(s) if s.step_end_unix_ns > 0 => {
                if last_tick != Some(s.tick) {
                    last_tick = Some(s.tick);
                    report.samples += 1;
                    report.fault_samples += (s.state == ServerState::Fault) as u64;
                    latency.saturating_record(
                        (now_ns.saturating_sub(s.step_end_unix_ns) / 1000).max(1),
                    );
                }
                // Divided, not multiplied by 1e-3: the quotient is the
                // double nearest the true value, so the CSV prints 456.225,
                // not 456.22499999999997.
                let age_us = now_ns.saturating_sub(s.step_end_unix_ns) as f64 / 1e3;
                staleness.saturating_record((age_us as u64).max(1));
                let model = LocalModel::from_wire(s);
                let r = renderer.render(&model, x.unwrap_or(model.tool_position), age_us * 1e-6);
                (r.force, r.clamped, s.tick, age_us)
            }
            _ => ([0.0; 3], false, 0, f64::INFINITY),
        };
        let effort = match opts.instrument {
            Some(k) => render_effort(
                conn,
                k as usize,
                device_cfg,
                now_ns,
                &mut last_joint_tick,
                &mut joint_latency,
                &mut report,
            )?,
            None => [0.0; 2],
        };
        let norm = force.iter().map(|c| c * c).sum::<f64>().sqrt();
        let step = (0..3)
            .map(|i| (force[i] - last_force[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        last_force = force;
        report.ticks += 1;
        in_contact_ticks += (norm > 0.0) as u64;
        report.ticks_clamped += clamped as u64;
        report.max_force_n = report.max_force_n.max(norm);
        report.max_force_step_n = report.max_force_step_n.max(step);
        on_tick(&Tick {
            t,
            force,
            clamped,
            sample_tick,
            staleness_us: stale_us,
            effort,
        });
        deadline += period;
        let now = Instant::now();
        if deadline > now {
            std::thread::sleep(deadline - now);
        } else if now - deadline > period * 10 {
            // Far behind (descheduled): skip rather than burst.
            deadline = now;
        }
    }
    report.duration_s = start.elapsed().as_secs_f64();
    report.achieved_rate_hz = report.ticks as f64 / report.duration_s.max(1e-9);
    if report.poses_sent > 0 {
        // Refusals of the last poses may still be on their way back.
        std::thread::sleep(Duration::from_millis(50));
        note_refusals(conn, &mut report)?;
    }
    report.in_contact_fraction = in_contact_ticks as f64 / report.ticks.max(1) as f64;
    report.latency_us = quantiles(&latency);
    report.staleness_us = quantiles(&staleness);
    report.jitter_us = quantiles(&jitter);
    report.joint_latency_us = quantiles(&joint_latency);
    Ok(report)
}

/// Instrument `k`'s drive effort from the newest joint sample, as the
/// device renders it: the axial force cut to the device's maximum, the
/// torque as it is; zero for a sample that is stale, from a fault, or
/// missing; an error for an instrument the scene does not have.
fn render_effort(
    conn: &mut Connection,
    k: usize,
    device: &DeviceConfig,
    now_ns: u64,
    last_tick: &mut Option<u64>,
    latency: &mut Histogram<u64>,
    report: &mut HapticReport,
) -> Result<[f64; 2], ClientError> {
    let Some(j) = conn.latest_joints()? else {
        return Ok([0.0; 2]);
    };
    let Some(r) = j.instruments.get(k) else {
        // Rendering zero for an instrument the scene lacks would look like
        // a wire meeting nothing.
        return Err(ClientError::Unsupported(format!(
            "--instrument {k}: the served scene has {} instrument(s)",
            j.instruments.len()
        )));
    };
    let age_ns = now_ns.saturating_sub(j.step_end_unix_ns);
    if *last_tick != Some(j.tick) {
        *last_tick = Some(j.tick);
        report.joint_samples += 1;
        latency.saturating_record((age_ns / 1000).max(1));
    }
    if j.state == ServerState::Fault || age_ns as f64 * 1e-6 > device.stale_after_ms {
        return Ok([0.0; 2]);
    }
    let axial = r.effort[0].clamp(-device.max_force_n, device.max_force_n);
    report.max_axial_force_n = report.max_axial_force_n.max(axial.abs());
    report.max_torque_n_m = report.max_torque_n_m.max(r.effort[1].abs());
    Ok([axial, r.effort[1]])
}

/// Counts the errors the server sent back (refused poses), keeping the
/// first one's reason for the exit message. A connection that is gone
/// ends nothing here: the loop renders until its own end, and a sample
/// gone stale is rendered as zero.
fn note_refusals(conn: &mut Connection, report: &mut HapticReport) -> Result<(), ClientError> {
    let errors = match conn.take_errors() {
        Ok(e) => e,
        Err(ClientError::Lost(_)) => return Ok(()),
        Err(e) => return Err(e),
    };
    for e in errors {
        report.refused += 1;
        report
            .first_refusal
            .get_or_insert_with(|| format!("{:?}: {}", e.code, e.message));
    }
    Ok(())
}
