//! The simulation thread: a fixed-rate loop against absolute deadlines.
//! Each tick it drains the command queue (arrival order), steps the
//! simulation unless paused, and hands a snapshot to the publisher. A
//! missed deadline is counted and skipped, never burst through.
//!
//! What it must never do: allocate, lock a mutex shared with the network,
//! or log. Commands arrive already validated in fixed-size form;
//! snapshots cycle between two bounded lock-free queues (free → ready →
//! free), so the thread only ever copies into buffers made at start-up.

use crate::config::{RecoveryConfig, RecoveryPolicy};
use crate::shm::ShmPorts;
use crate::stats::StepTimes;
use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};
use vesselsim::collision::ToolSample;
use vesselsim::guard::{Divergence, Guard, GuardSettings};
use vesselsim::sim::Simulation;
use vesselsim::Vec3;
use vesselsim_proto::messages::{ContactSample, ServerState, StepStats};
use vesselsim_proto::shm::{ShmContact, ShmFrameHeader};

/// Most nodes one `servo_cf` may name (fixed size: no allocation).
pub const MAX_FORCE_NODES: usize = 64;

/// A validated command, ready for the simulation thread. Fixed size on
/// purpose (the queue's slots are preallocated; a boxed variant would
/// allocate on the network side and free on the simulation thread).
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)]
pub enum SimCommand {
    Pose {
        position: [f64; 3],
        orientation: [f64; 4],
    },
    Force {
        nodes: [u32; MAX_FORCE_NODES],
        count: usize,
        total: [f64; 3],
    },
    /// A force at the collision surface's point nearest to `point`.
    ForceAt {
        point: [f64; 3],
        total: [f64; 3],
    },
    ClearForces,
    Pause,
    Resume,
    Reset,
}

/// One tick's output, in a buffer that is reused.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub tick: u64,
    pub sim_time_s: f64,
    pub state: ServerState,
    /// Displacements of every node (m).
    pub displacements: Vec<[f32; 3]>,
    /// Displacements of every visual-model vertex (m); empty without one.
    pub visual: Vec<[f32; 3]>,
    /// The step's contact sample (force on the tool, felt stiffness).
    pub contact: ContactSample,
    /// The divergence caught in this tick and what recovery does about it.
    pub fault: Option<Fault>,
    /// Set once a second: the last second's step statistics.
    pub stats: Option<StepStats>,
    /// The last tool pose received (position, orientation).
    pub pose: Option<([f64; 3], [f64; 4])>,
    pub step_end_unix_ns: u64,
    pub commands_applied: u64,
}

/// What the simulation thread shares with the rest of the daemon.
pub struct Shared {
    pub commands: ArrayQueue<SimCommand>,
    pub ready: ArrayQueue<Box<Snapshot>>,
    pub free: ArrayQueue<Box<Snapshot>>,
    pub stop: AtomicBool,
    pub clients: std::sync::atomic::AtomicU32,
    /// Ticks whose snapshot could not be published (no free buffer).
    pub snapshots_skipped: AtomicU64,
    pub overruns: AtomicU64,
    pub tick: AtomicU64,
    /// Set by the simulation thread once it tried to open shared memory.
    pub shm_status: std::sync::OnceLock<Result<(), String>>,
    /// Shared-memory commands refused (non-finite, bad node, unknown kind).
    pub shm_rejected: AtomicU64,
}

impl Shared {
    pub fn new(
        nodes: usize,
        visual_vertices: usize,
        command_queue: usize,
        snapshots: usize,
    ) -> Arc<Self> {
        let free = ArrayQueue::new(snapshots);
        for _ in 0..snapshots {
            let _ = free.push(Box::new(Snapshot {
                tick: 0,
                sim_time_s: 0.0,
                state: ServerState::Disabled,
                displacements: vec![[0.0; 3]; nodes],
                visual: vec![[0.0; 3]; visual_vertices],
                contact: wire_sample(0, 0.0, &ToolSample::none(), [0.0; 3], 0),
                fault: None,
                stats: None,
                pose: None,
                step_end_unix_ns: 0,
                commands_applied: 0,
            }));
        }
        Arc::new(Shared {
            commands: ArrayQueue::new(command_queue),
            ready: ArrayQueue::new(snapshots),
            free,
            stop: AtomicBool::new(false),
            clients: Default::default(),
            snapshots_skipped: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            tick: AtomicU64::new(0),
            shm_status: std::sync::OnceLock::new(),
            shm_rejected: AtomicU64::new(0),
        })
    }
}

/// Sleeps until `deadline`: the OS sleep for all but the last `spin`, then
/// a spin on the clock (the OS oversleeps by ~100 µs here, which a 1 kHz
/// haptic loop would feel as jitter).
fn wait_until(deadline: Instant, spin: Duration) {
    let now = Instant::now();
    if deadline > now + spin {
        thread::sleep(deadline - now - spin);
    }
    while Instant::now() < deadline {
        std::hint::spin_loop();
    }
}

/// A divergence caught in a tick, and the recovery it triggered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fault {
    pub divergence: Divergence,
    pub action: RecoveryAction,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RecoveryAction {
    /// Stepping with dt / 2^k from now on (for a while).
    HalvedDt { substeps: u32 },
    /// Damping raised (for a while).
    Damped { rayleigh_mass: f64 },
    /// Stopped until a reset.
    Stopped,
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}; rolled back to the last good state; ",
            self.divergence
        )?;
        match self.action {
            RecoveryAction::HalvedDt { substeps } => {
                write!(f, "recovering with {substeps} sub-steps per tick")
            }
            RecoveryAction::Damped { rayleigh_mass } => {
                write!(f, "recovering with Rayleigh alpha {rayleigh_mass} 1/s")
            }
            RecoveryAction::Stopped => write!(f, "stopped until reset"),
        }
    }
}

/// The recovery measure in force.
struct Recovery {
    cfg: RecoveryConfig,
    base_dt: f64,
    base_alpha: f64,
    /// Sub-step halvings (halve-dt) or 1 when damped.
    level: u32,
    /// Tick until which the measure stays.
    until: u64,
    hold_ticks: u64,
}

impl Recovery {
    fn escalate(&mut self, sim: &mut Simulation, tick: u64) -> RecoveryAction {
        self.until = tick + self.hold_ticks;
        match self.cfg.policy {
            RecoveryPolicy::HalveDt if self.level < self.cfg.max_halvings => {
                self.level += 1;
                sim.dt = self.base_dt / (1u32 << self.level) as f64;
                RecoveryAction::HalvedDt {
                    substeps: 1 << self.level,
                }
            }
            RecoveryPolicy::Damp if self.level == 0 => {
                self.level = 1;
                sim.system.rayleigh_mass = self.base_alpha * self.cfg.damping_factor;
                sim.integrator.invalidate();
                RecoveryAction::Damped {
                    rayleigh_mass: sim.system.rayleigh_mass,
                }
            }
            _ => RecoveryAction::Stopped,
        }
    }

    /// Back to the scene's own step and damping once the hold is over.
    fn relax(&mut self, sim: &mut Simulation, tick: u64) {
        if self.level > 0 && tick >= self.until {
            self.level = 0;
            sim.dt = self.base_dt;
            if sim.system.rayleigh_mass != self.base_alpha {
                sim.system.rayleigh_mass = self.base_alpha;
                sim.integrator.invalidate();
            }
        }
    }

    fn substeps(&self) -> u32 {
        match self.cfg.policy {
            RecoveryPolicy::HalveDt => 1 << self.level,
            _ => 1,
        }
    }
}

/// What the loop tracks besides the simulation.
struct LoopState {
    paused: bool,
    fault: bool,
    pose: Option<([f64; 3], [f64; 4])>,
    commands_applied: u64,
    /// A reset arrived this tick: the guard takes the reset state.
    reset_requested: bool,
}

impl LoopState {
    fn apply(&mut self, sim: &mut Simulation, cmd: SimCommand) {
        self.commands_applied += 1;
        match cmd {
            SimCommand::Pose {
                position,
                orientation,
            } => {
                self.pose = Some((position, orientation));
                sim.set_tool_pose(position, orientation);
            }
            SimCommand::ForceAt { point, total } => {
                // No surface to place it on cannot happen: the loop built
                // one at start-up (enable_surface_forces).
                let _ = sim.apply_force_at(Vec3::from(point), Vec3::from(total));
            }
            SimCommand::Force {
                nodes,
                count,
                total,
            } => {
                let share = Vec3::new(total[0], total[1], total[2]) / count.max(1) as f64;
                for &i in &nodes[..count] {
                    sim.system.applied[i as usize] += share;
                }
            }
            SimCommand::ClearForces => sim.system.applied.fill(Vec3::zeros()),
            SimCommand::Pause => self.paused = true,
            SimCommand::Resume => self.paused = false,
            SimCommand::Reset => {
                sim.reset();
                self.fault = false;
                self.reset_requested = true;
            }
        }
    }
}

/// Starts the simulation thread; `publisher` is woken after each tick.
/// `spin` is how long before each deadline the thread stops sleeping and
/// spins (0: sleep only). With `shm_instance` the thread also opens and
/// serves the shared-memory services of that instance.
#[allow(clippy::too_many_arguments)]
pub fn spawn(
    mut sim: Simulation,
    shared: Arc<Shared>,
    rate_hz: f64,
    recovery_cfg: RecoveryConfig,
    spin: Duration,
    shm_instance: Option<String>,
    publisher: Thread,
) -> std::io::Result<JoinHandle<Simulation>> {
    thread::Builder::new()
        .name("vesseld-sim".into())
        .spawn(move || {
            let shm = match shm_instance {
                None => None,
                Some(instance) => match ShmPorts::open(&instance, sim.mesh.nodes().len()) {
                    Ok(p) => {
                        let _ = shared.shm_status.set(Ok(()));
                        Some(p)
                    }
                    Err(e) => {
                        let _ = shared.shm_status.set(Err(e));
                        None
                    }
                },
            };
            // Matrices, factorisations and the surface that places
            // surface-point forces now, not in a tick.
            sim.enable_surface_forces();
            sim.prepare();
            let period = Duration::from_secs_f64(1.0 / rate_hz);
            let mut times = StepTimes::new(rate_hz.ceil() as usize);
            let mut late = StepTimes::new(rate_hz.ceil() as usize);
            let mut st = LoopState {
                paused: false,
                fault: false,
                pose: None,
                commands_applied: 0,
                reset_requested: false,
            };
            let mut guard = Guard::new(
                &sim,
                GuardSettings {
                    max_speed: recovery_cfg.max_speed_m_s,
                    check_inversion: recovery_cfg.check_inversion,
                },
            );
            let mut recovery = Recovery {
                cfg: recovery_cfg.clone(),
                base_dt: sim.dt,
                base_alpha: sim.system.rayleigh_mass,
                level: 0,
                until: 0,
                hold_ticks: (recovery_cfg.hold_s * rate_hz).ceil() as u64,
            };
            let mut tick = 0u64;
            let mut last_stats = Instant::now();
            let mut next = Instant::now() + period;
            let mut deadline = Instant::now();
            while !shared.stop.load(Ordering::Acquire) {
                late.record(
                    Instant::now()
                        .saturating_duration_since(deadline)
                        .as_secs_f64()
                        * 1e6,
                    0,
                );
                while let Some(cmd) = shared.commands.pop() {
                    st.apply(&mut sim, cmd);
                }
                if let Some(ports) = &shm {
                    let rejected = ports.drain_commands(|cmd| st.apply(&mut sim, cmd));
                    shared.shm_rejected.fetch_add(rejected, Ordering::Relaxed);
                }
                if st.reset_requested {
                    st.reset_requested = false;
                    recovery.level = 1;
                    recovery.until = 0;
                    recovery.relax(&mut sim, 0);
                    guard.accept(&sim);
                }
                let (paused, fault) = (st.paused, st.fault);
                let mut caught = None;
                if !paused && !fault {
                    let t0 = Instant::now();
                    let mut cg = 0;
                    for _ in 0..recovery.substeps() {
                        match guard.step(&mut sim) {
                            Ok(r) => cg += r.cg_iterations,
                            Err(divergence) => {
                                // Rolled back already; escalate the measure
                                // and report. The next tick steps again.
                                let action = recovery.escalate(&mut sim, tick);
                                st.fault = action == RecoveryAction::Stopped;
                                caught = Some(Fault { divergence, action });
                                break;
                            }
                        }
                    }
                    times.record(t0.elapsed().as_secs_f64() * 1e6, cg);
                    if caught.is_none() {
                        recovery.relax(&mut sim, tick);
                    }
                }
                tick += 1;
                shared.tick.store(tick, Ordering::Release);
                let state = if st.fault || caught.is_some() {
                    ServerState::Fault
                } else if st.paused {
                    ServerState::Paused
                } else {
                    ServerState::Enabled
                };
                let sample = sim.tool_sample();
                let tool_at = sim
                    .contact
                    .as_ref()
                    .map(|c| xyz(c.tool.pose.position))
                    .unwrap_or([0.0; 3]);
                let step_end_unix_ns = std::time::SystemTime::now()
                    .duration_since(std::time::UNIX_EPOCH)
                    .map(|d| d.as_nanos() as u64)
                    .unwrap_or(0);
                // One wire sample a tick; shared memory gets the same one.
                let contact = wire_sample(tick, sim.time, &sample, tool_at, step_end_unix_ns);
                if let Some(ports) = &shm {
                    ports.publish(
                        &sim,
                        ShmFrameHeader {
                            tick,
                            sim_time_s: sim.time,
                            step_end_unix_ns,
                            commands_applied: st.commands_applied,
                            state: state as u32,
                            node_count: sim.mesh.nodes().len() as u32,
                        },
                    );
                    ports.update_contact(ShmContact::from(&contact));
                }
                match shared.free.pop() {
                    Some(mut snap) => {
                        snap.tick = tick;
                        snap.sim_time_s = sim.time;
                        snap.state = state;
                        snap.pose = st.pose;
                        snap.commands_applied = st.commands_applied;
                        snap.step_end_unix_ns = step_end_unix_ns;
                        for ((d, x), r) in snap
                            .displacements
                            .iter_mut()
                            .zip(&sim.state.x)
                            .zip(sim.mesh.nodes())
                        {
                            let u = x - r;
                            *d = [u.x as f32, u.y as f32, u.z as f32];
                        }
                        if let Some(v) = &sim.visual {
                            v.displacements(&sim.state.x, &mut snap.visual);
                        }
                        snap.fault = caught;
                        snap.contact = contact;
                        snap.stats = None;
                        if last_stats.elapsed() >= Duration::from_secs(1) {
                            last_stats = Instant::now();
                            let mut stats = times.summary(
                                tick,
                                shared.overruns.load(Ordering::Relaxed),
                                shared.clients.load(Ordering::Relaxed),
                                st.commands_applied,
                            );
                            let wake = late.summary(tick, 0, 0, 0);
                            stats.wake_late_us_p50 = wake.step_us_p50;
                            stats.wake_late_us_p99 = wake.step_us_p99;
                            snap.stats = Some(stats);
                        }
                        if let Err(snap) = shared.ready.push(snap) {
                            let _ = shared.free.push(snap);
                            shared.snapshots_skipped.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    None => {
                        shared.snapshots_skipped.fetch_add(1, Ordering::Relaxed);
                    }
                }
                publisher.unpark();
                // Absolute deadlines: late by k periods → k ticks skipped.
                let now = Instant::now();
                if now >= next {
                    let late = (now - next).as_secs_f64() / period.as_secs_f64();
                    let missed = late.floor() as u32 + 1;
                    shared.overruns.fetch_add(missed as u64, Ordering::Relaxed);
                    next += period * missed;
                }
                wait_until(next, spin);
                deadline = next;
                next += period;
            }
            publisher.unpark();
            sim
        })
}

fn xyz(v: vesselsim::Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn row_major(m: &vesselsim::Mat3) -> [f64; 9] {
    let mut k = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            k[3 * r + c] = m[(r, c)];
        }
    }
    k
}

/// The engine's contact sample on the wire.
pub fn wire_sample(
    tick: u64,
    time: f64,
    s: &ToolSample,
    tool: [f64; 3],
    step_end_unix_ns: u64,
) -> ContactSample {
    ContactSample {
        tick,
        sim_time_s: time,
        force_n: xyz(s.force),
        torque_nm: xyz(s.torque),
        point_m: xyz(s.point),
        normal: xyz(s.normal),
        depth_m: s.depth,
        in_contact: s.in_contact,
        stiffness_n_per_m: row_major(&s.stiffness),
        tool_position_m: tool,
        step_end_unix_ns,
    }
}
