//! Deterministic replay of a server session recording
//! (`vesseld serve --record FILE`, format in `vesselsim_proto::session`):
//! the scene is rebuilt from the text the recording embeds, the recorded
//! commands are applied tick by tick through the engine's [`TickLoop`] —
//! the same code the server's loop runs — and every tick's outputs
//! (state, contact sample, node displacements) are compared with the
//! recorded ones. On the machine and build that recorded it the replay is
//! bit-identical; elsewhere differences stay at round-off, and the report
//! gives the largest one.

use serde::Serialize;
use std::path::Path;
use vesselsim::scene;
use vesselsim::tick::{RecoveryConfig, RunState, SimCommand, TickLoop, MAX_FORCE_NODES};
use vesselsim_proto::messages::ServerState;
use vesselsim_proto::session::{SessionCommand, SessionReader, SessionRecord, SessionTail};

/// The first tick whose outputs differ beyond the tolerance.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mismatch {
    pub tick: u64,
    pub what: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    pub file: String,
    pub scene: String,
    pub ticks_recorded: u64,
    pub ticks_replayed: u64,
    pub commands: u64,
    /// Largest difference between a replayed and a recorded displacement
    /// component (m), and contact force component (N).
    pub max_displacement_diff_m: f64,
    pub max_force_diff_n: f64,
    pub tolerance: f64,
    /// What the recording holds: ticks with the tool in contact, and the
    /// largest recorded displacement (m) — a replay of a still scene
    /// would check little.
    pub ticks_in_contact: u64,
    pub max_recorded_displacement_m: f64,
    pub first_mismatch: Option<Mismatch>,
    /// Ticks the server could not record (its pool ran out); the replay
    /// stops at the first gap, since the inputs after it are incomplete.
    pub gap_at_tick: Option<u64>,
    /// Whether the recording ended with the server's clean shutdown.
    pub clean_shutdown: bool,
    pub tail: SessionTail,
}

impl ReplayReport {
    /// Every replayed tick matched.
    pub fn identical(&self) -> bool {
        self.first_mismatch.is_none()
    }
}

/// The engine command a recorded command stands for.
pub fn sim_command(c: &SessionCommand) -> Result<SimCommand, String> {
    Ok(match c {
        SessionCommand::Pose {
            position_m,
            orientation,
        } => SimCommand::Pose {
            position: *position_m,
            orientation: *orientation,
        },
        SessionCommand::Force { nodes, force_n } => {
            if nodes.is_empty() || nodes.len() > MAX_FORCE_NODES {
                return Err(format!(
                    "a recorded force on {} nodes: expected 1 to {MAX_FORCE_NODES}",
                    nodes.len()
                ));
            }
            let mut list = [0u32; MAX_FORCE_NODES];
            list[..nodes.len()].copy_from_slice(nodes);
            SimCommand::Force {
                nodes: list,
                count: nodes.len(),
                total: *force_n,
            }
        }
        SessionCommand::ForceAt { point_m, force_n } => SimCommand::ForceAt {
            point: *point_m,
            total: *force_n,
        },
        SessionCommand::ClearForces => SimCommand::ClearForces,
        SessionCommand::Pause => SimCommand::Pause,
        SessionCommand::Resume => SimCommand::Resume,
        SessionCommand::Reset => SimCommand::Reset,
        SessionCommand::ReleaseTool => SimCommand::ReleaseTool,
        SessionCommand::Joints {
            instrument,
            position,
            insertion,
            rotation,
        } => {
            let j = vesselsim::instrument::Joints {
                insertion: *insertion,
                rotation: *rotation,
            };
            SimCommand::Joints {
                instrument: *instrument,
                command: if *position {
                    vesselsim::instrument::JointCommand::Position(j)
                } else {
                    vesselsim::instrument::JointCommand::Velocity(j)
                },
            }
        }
    })
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Replays `path`, comparing outputs to `tolerance` (absolute, m and N;
/// 0 demands bit-identical floats).
pub fn replay(path: &Path, tolerance: f64) -> Result<ReplayReport, String> {
    let mut reader = SessionReader::open(path).map_err(|e| e.to_string())?;
    let h = reader.header.clone();
    let origin = format!("{} (recorded in {})", h.scene_origin, path.display());
    let mut sim = scene::build(
        &origin,
        &h.scene_toml,
        &vesselsim_io::SceneDir::new(Path::new(&h.scene_dir)),
    )
    .map_err(|e| e.to_string())?;
    let recovery: RecoveryConfig = toml::from_str(&h.recovery_toml)
        .map_err(|e| format!("{}: the recorded recovery settings: {e}", path.display()))?;
    if !(h.rate_hz > 0.0 && h.rate_hz.is_finite()) {
        return Err(format!(
            "{}: recorded rate_hz = {}: expected > 0",
            path.display(),
            h.rate_hz
        ));
    }
    let mut tl = TickLoop::new(&mut sim, recovery, h.rate_hz);
    let mut report = ReplayReport {
        file: path.display().to_string(),
        scene: h.scene_origin.clone(),
        ticks_recorded: 0,
        ticks_replayed: 0,
        commands: 0,
        max_displacement_diff_m: 0.0,
        max_force_diff_n: 0.0,
        tolerance,
        ticks_in_contact: 0,
        max_recorded_displacement_m: 0.0,
        first_mismatch: None,
        gap_at_tick: None,
        clean_shutdown: false,
        tail: SessionTail::Clean,
    };
    let mismatch = |report: &mut ReplayReport, tick: u64, what: String| {
        if report.first_mismatch.is_none() {
            report.first_mismatch = Some(Mismatch { tick, what });
        }
    };
    let mut u = vec![[0f32; 3]; sim.mesh.nodes().len()];
    for record in reader.by_ref() {
        let t = match record {
            SessionRecord::Tick(t) => t,
            SessionRecord::End { .. } => {
                report.clean_shutdown = true;
                continue;
            }
            SessionRecord::Header(_) => {
                return Err(format!("{}: a second session header", path.display()))
            }
        };
        report.ticks_recorded += 1;
        report.ticks_in_contact += t.contact.in_contact as u64;
        let umax = t
            .displacements
            .iter()
            .map(|d| (d[0] as f64).hypot(d[1] as f64).hypot(d[2] as f64))
            .fold(0.0, f64::max);
        report.max_recorded_displacement_m = report.max_recorded_displacement_m.max(umax);
        if report.gap_at_tick.is_some() || report.first_mismatch.is_some() {
            continue;
        }
        if t.lost_before > 0 {
            report.gap_at_tick = Some(t.tick);
            continue;
        }
        for c in &t.commands {
            let cmd =
                sim_command(c).map_err(|e| format!("{}: tick {}: {e}", path.display(), t.tick))?;
            if let SimCommand::Force { nodes, count, .. } = &cmd {
                if nodes[..*count].iter().any(|&i| i as usize >= u.len()) {
                    return Err(format!(
                        "{}: tick {}: a recorded force names a node beyond the mesh's {}",
                        path.display(),
                        t.tick,
                        u.len()
                    ));
                }
            }
            tl.apply(&mut sim, cmd);
            report.commands += 1;
        }
        let out = tl.step(&mut sim);
        report.ticks_replayed += 1;
        if out.tick != t.tick {
            mismatch(
                &mut report,
                t.tick,
                format!("replayed tick number {} for recorded {}", out.tick, t.tick),
            );
            continue;
        }
        let state = match out.state {
            RunState::Enabled => ServerState::Enabled,
            RunState::Paused => ServerState::Paused,
            RunState::Fault => ServerState::Fault,
        };
        if state != t.state {
            mismatch(
                &mut report,
                t.tick,
                format!("state {state:?}, recorded {:?}", t.state),
            );
        }
        if u.len() != t.displacements.len() {
            return Err(format!(
                "{}: tick {}: {} displacements recorded for a mesh of {} nodes",
                path.display(),
                t.tick,
                t.displacements.len(),
                u.len()
            ));
        }
        for ((d, x), r) in u.iter_mut().zip(&sim.state.x).zip(sim.mesh.nodes()) {
            let v = x - r;
            *d = [v.x as f32, v.y as f32, v.z as f32];
        }
        let du = u
            .iter()
            .zip(&t.displacements)
            .flat_map(|(a, b)| (0..3).map(move |k| (a[k] as f64 - b[k] as f64).abs()))
            .fold(0.0, f64::max);
        report.max_displacement_diff_m = report.max_displacement_diff_m.max(du);
        if du > tolerance {
            mismatch(
                &mut report,
                t.tick,
                format!("displacements differ by up to {du:e} m"),
            );
        }
        // What the server published: zero in fault, as recorded.
        let s = tl.published_sample(&sim).sample;
        let f = [s.force.x, s.force.y, s.force.z];
        let df = max_diff(&f, &t.contact.force_n);
        report.max_force_diff_n = report.max_force_diff_n.max(df);
        if df > tolerance || s.in_contact != t.contact.in_contact {
            mismatch(
                &mut report,
                t.tick,
                format!(
                    "contact force {f:?} (in contact {}), recorded {:?} (in contact {})",
                    s.in_contact, t.contact.force_n, t.contact.in_contact
                ),
            );
        }
    }
    report.tail = reader.tail().cloned().unwrap_or(SessionTail::Clean);
    Ok(report)
}

/// What a session recording holds, read without rebuilding the scene
/// (`vessel-record show`).
#[derive(Debug, Clone, Serialize)]
pub struct SessionSummary {
    pub file: String,
    pub server_version: String,
    pub scene: String,
    pub rate_hz: f64,
    pub ticks: u64,
    /// Simulation time of the first and last recorded tick (s).
    pub first_sim_time_s: f64,
    pub last_sim_time_s: f64,
    pub commands: u64,
    pub ticks_in_contact: u64,
    pub faults: u64,
    /// Ticks the server could not record.
    pub lost: u64,
    pub clean_shutdown: bool,
    pub tail: SessionTail,
}

/// Reads `path` through and says what it holds.
pub fn summarize(path: &Path) -> Result<SessionSummary, String> {
    let mut reader = SessionReader::open(path).map_err(|e| e.to_string())?;
    let h = reader.header.clone();
    let mut s = SessionSummary {
        file: path.display().to_string(),
        server_version: h.server_version,
        scene: h.scene_origin,
        rate_hz: h.rate_hz,
        ticks: 0,
        first_sim_time_s: 0.0,
        last_sim_time_s: 0.0,
        commands: 0,
        ticks_in_contact: 0,
        faults: 0,
        lost: 0,
        clean_shutdown: false,
        tail: SessionTail::Clean,
    };
    for record in reader.by_ref() {
        match record {
            SessionRecord::Tick(t) => {
                if s.ticks == 0 {
                    s.first_sim_time_s = t.sim_time_s;
                }
                s.ticks += 1;
                s.last_sim_time_s = t.sim_time_s;
                s.commands += t.commands.len() as u64;
                s.ticks_in_contact += u64::from(t.contact.in_contact);
                s.faults += u64::from(t.fault.is_some());
                s.lost += t.lost_before;
            }
            SessionRecord::End { .. } => s.clean_shutdown = true,
            SessionRecord::Header(_) => {}
        }
    }
    s.tail = reader.tail().cloned().unwrap_or(SessionTail::Clean);
    Ok(s)
}
