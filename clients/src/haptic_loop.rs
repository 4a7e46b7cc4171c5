//! The haptic device loop over shared memory: at the device's rate it
//! reads the latest contact sample from the server's blackboard (never
//! blocking), renders the force at the device's position with the
//! [`HapticRenderer`], and at the physics rate sends the device's pose to
//! the server as `servo_cp`. The device here is a function of time (a
//! recorded trace or a test's motion), so the loop runs the same way in CI
//! as it would against hardware, minus the motors.

use crate::haptic::{HapticConfig, HapticRenderer, LocalModel};
use crate::proto::shm::{kind, ServiceNames, ShmCommand, ShmContact, CONTACT_KEY};
use iceoryx2::prelude::*;
use serde::Serialize;
use std::time::{Duration, Instant};

/// What a run of the loop did.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct HapticReport {
    /// Device ticks rendered.
    pub ticks: u64,
    pub duration_s: f64,
    /// Achieved device rate (Hz).
    pub rate_hz: f64,
    /// Distinct physics samples seen.
    pub samples: u64,
    /// Device ticks rendered in contact (non-zero force).
    pub ticks_in_contact: u64,
    /// Ticks whose force was cut to the device maximum.
    pub ticks_clamped: u64,
    /// Largest rendered force (N).
    pub max_force_n: f64,
    /// Largest change of rendered force between two device ticks (N): what
    /// the hand feels as roughness.
    pub max_force_step_n: f64,
    /// Poses sent to the server.
    pub poses_sent: u64,
}

/// Runs the loop for `duration_s` against server instance `instance`;
/// `device(t)` gives the device pose (position m, quaternion `[w,x,y,z]`)
/// at `t` seconds into the run; `physics_hz` is how often poses are sent.
pub fn run(
    instance: &str,
    cfg: &HapticConfig,
    physics_hz: f64,
    duration_s: f64,
    mut device: impl FnMut(f64) -> ([f64; 3], [f64; 4]),
    mut on_force: impl FnMut(f64, [f64; 3]),
) -> Result<HapticReport, String> {
    let names = ServiceNames::new(instance);
    let node = NodeBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| format!("iceoryx2 node: {e:?}"))?;
    let name = |s: &str| -> Result<ServiceName, String> {
        s.try_into().map_err(|e| format!("service name {s}: {e:?}"))
    };
    let commands = node
        .service_builder(&name(&names.commands)?)
        .publish_subscribe::<ShmCommand>()
        .open()
        .map_err(|e| {
            format!(
                "{}: cannot open (is vesseld serving instance {instance}?): {e:?}",
                names.commands
            )
        })?;
    let publisher = commands
        .publisher_builder()
        .create()
        .map_err(|e| format!("{}: publisher: {e:?}", names.commands))?;
    let board = node
        .service_builder(&name(&names.contact)?)
        .blackboard_opener::<u64>()
        .open()
        .map_err(|e| format!("{}: cannot open: {e:?}", names.contact))?;
    let reader = board
        .reader_builder()
        .create()
        .map_err(|e| format!("{}: reader: {e:?}", names.contact))?;
    let entry = reader
        .entry::<ShmContact>(&CONTACT_KEY)
        .map_err(|e| format!("{}: entry: {e:?}", names.contact))?;

    let renderer = HapticRenderer::new(&cfg.device);
    let period = Duration::from_secs_f64(1.0 / cfg.device.rate_hz);
    let pose_period = 1.0 / physics_hz;
    let start = Instant::now();
    let mut next = start;
    let mut next_pose = 0.0;
    let mut last_tick = u64::MAX;
    let mut seen_at: Option<Instant> = None;
    let mut report = HapticReport {
        ticks: 0,
        duration_s: 0.0,
        rate_hz: 0.0,
        samples: 0,
        ticks_in_contact: 0,
        ticks_clamped: 0,
        max_force_n: 0.0,
        max_force_step_n: 0.0,
        poses_sent: 0,
    };
    let mut last_force = [0.0; 3];
    let mut seq = 0u64;
    loop {
        let now = Instant::now();
        let t = (now - start).as_secs_f64();
        if t >= duration_s {
            break;
        }
        let (x, q) = device(t);
        if t >= next_pose {
            seq += 1;
            let cmd = ShmCommand {
                kind: kind::SERVO_CP,
                seq,
                client_time_s: t,
                position_m: x,
                orientation: q,
                ..ShmCommand::default()
            };
            if publisher.send_copy(cmd).is_ok() {
                report.poses_sent += 1;
            }
            next_pose += pose_period;
        }
        let sample = entry.get();
        if sample.tick != last_tick {
            last_tick = sample.tick;
            seen_at = Some(now);
            report.samples += 1;
        }
        let age = seen_at.map_or(f64::INFINITY, |s| (now - s).as_secs_f64());
        let r = renderer.render(&LocalModel::from_shm(&sample), x, age);
        let f = r.force;
        let norm = f.iter().map(|c| c * c).sum::<f64>().sqrt();
        let step = (0..3)
            .map(|i| (f[i] - last_force[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        last_force = f;
        report.ticks += 1;
        report.ticks_in_contact += (norm > 0.0) as u64;
        report.ticks_clamped += r.clamped as u64;
        report.max_force_n = report.max_force_n.max(norm);
        report.max_force_step_n = report.max_force_step_n.max(step);
        on_force(t, f);
        next += period;
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        } else if now - next > period * 10 {
            // Far behind (a descheduled process): skip rather than burst.
            next = now;
        }
    }
    report.duration_s = start.elapsed().as_secs_f64();
    report.rate_hz = report.ticks as f64 / report.duration_s.max(1e-9);
    Ok(report)
}
