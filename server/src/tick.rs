//! `TickLoop`: one tick of a served simulation, without the clock — the
//! commands that arrived are applied in order, then one guarded step (or
//! its recovery sub-steps) follows unless paused or stopped by a fault.
//!
//! Why it is in the engine and not in the daemon: the same code must run
//! in the real-time loop and in the deterministic replay of a session
//! recording (`vessel-record replay`), so that replaying the recorded
//! commands tick by tick reproduces the recorded outputs bit for bit.
//! Nothing here allocates after [`TickLoop::new`].

use crate::collision::ToolSample;
use crate::guard::{Divergence, GuardSettings};
use crate::instrument::JointCommand;
use crate::sim::Simulation;
use crate::Vec3;
use serde::{Deserialize, Serialize};

/// Most nodes one `servo_cf` may name (fixed size: no allocation).
pub const MAX_FORCE_NODES: usize = 64;

/// A validated command, ready for the simulation thread. Fixed size on
/// purpose (the daemon's queue slots are preallocated; a boxed variant
/// would allocate on the network side and free on the simulation thread).
#[derive(Debug, Clone, Copy, PartialEq)]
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
    /// The master is gone: the tool leaves the vessel and every applied
    /// force is cleared (never left pressing); the instruments' drives
    /// hold where they are.
    ReleaseTool,
    /// Instrument `instrument`'s drive commanded (servo_jp, servo_jv).
    Joints {
        instrument: u32,
        command: JointCommand,
    },
}

/// After a diverging step is rolled back.
#[derive(Debug, Clone, Copy, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum RecoveryPolicy {
    /// Step with dt/2 (two sub-steps per tick), again on the next failure,
    /// up to `max_halvings`; back to dt after `hold_s` without failure.
    HalveDt,
    /// Multiply Rayleigh α by `damping_factor` for `hold_s`.
    Damp,
    /// Stop stepping (FAULT) until a client resets.
    Stop,
}

/// The daemon's `[recovery]` table.
#[derive(Debug, Clone, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RecoveryConfig {
    pub policy: RecoveryPolicy,
    /// A node faster than this (m/s) is divergence.
    pub max_speed_m_s: f64,
    /// An inverted tetrahedron is divergence.
    pub check_inversion: bool,
    /// How long a recovery measure stays after the last failure (s).
    pub hold_s: f64,
    pub max_halvings: u32,
    pub damping_factor: f64,
}

impl Default for RecoveryConfig {
    fn default() -> Self {
        RecoveryConfig {
            policy: RecoveryPolicy::HalveDt,
            max_speed_m_s: 10.0,
            check_inversion: true,
            hold_s: 1.0,
            max_halvings: 3,
            damping_factor: 10.0,
        }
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
#[derive(Debug)]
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
                let _ = sim.set_dt(self.base_dt / (1u32 << self.level) as f64);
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
            let _ = sim.set_dt(self.base_dt);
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

/// Whether the served simulation is stepping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RunState {
    Enabled,
    Paused,
    Fault,
}

/// What one tick did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutcome {
    /// The tick number after this tick (1 after the first).
    pub tick: u64,
    pub state: RunState,
    /// Whether the simulation was stepped (not paused or stopped).
    pub stepped: bool,
    pub cg_iterations: usize,
    /// The divergence caught in this tick, rolled back.
    pub fault: Option<Fault>,
    /// A step was kept this tick (so its contact sample is new).
    pub committed: bool,
}

/// The contact sample a tick publishes, with the tick and simulated time
/// of the step that computed it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PublishedSample {
    pub sample: ToolSample,
    pub tick: u64,
    pub sim_time_s: f64,
    /// Computed in this tick (a kept step, or a fault's zero sample): the
    /// publisher stamps it with this tick's clock; otherwise it keeps the
    /// stamp it had (a paused server's sample ages, never re-stamped).
    pub fresh: bool,
}

/// The served simulation's loop state: pause, fault, the last pose, the
/// divergence guard and the recovery measure.
pub struct TickLoop {
    paused: bool,
    fault: bool,
    pose: Option<([f64; 3], [f64; 4])>,
    commands_applied: u64,
    /// A reset arrived this tick: the recovery measure is dropped.
    reset_requested: bool,
    recovery: Recovery,
    tick: u64,
    /// The tick and simulated time of the last kept step's sample.
    sample_tick: u64,
    sample_time: f64,
    /// The last tick's outcome: what [`Self::published_sample`] reports.
    last: Option<TickOutcome>,
}

impl TickLoop {
    /// Prepares `sim` for serving (surface forces, matrices and
    /// factorisations now, not in a tick) and the loop around it, at
    /// `rate_hz` ticks per second (the recovery's hold is in ticks).
    pub fn new(sim: &mut Simulation, recovery: RecoveryConfig, rate_hz: f64) -> Self {
        sim.enable_surface_forces();
        sim.prepare();
        sim.set_guard(GuardSettings {
            max_speed: recovery.max_speed_m_s,
            check_inversion: recovery.check_inversion,
        });
        let hold_ticks = (recovery.hold_s * rate_hz).ceil() as u64;
        TickLoop {
            paused: false,
            fault: false,
            pose: None,
            commands_applied: 0,
            reset_requested: false,
            recovery: Recovery {
                cfg: recovery,
                base_dt: sim.dt(),
                base_alpha: sim.system.rayleigh_mass,
                level: 0,
                until: 0,
                hold_ticks,
            },
            tick: 0,
            sample_tick: 0,
            sample_time: sim.time,
            last: None,
        }
    }

    /// Ticks done so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The last tool pose received (position, orientation `[w, x, y, z]`).
    pub fn pose(&self) -> Option<([f64; 3], [f64; 4])> {
        self.pose
    }

    /// Commands applied since the start.
    pub fn commands_applied(&self) -> u64 {
        self.commands_applied
    }

    /// Applies one command (they take effect in the next [`Self::step`]).
    pub fn apply(&mut self, sim: &mut Simulation, cmd: SimCommand) {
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
                // No surface to place it on cannot happen: `new` built one
                // (enable_surface_forces).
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
            SimCommand::ReleaseTool => {
                self.pose = None;
                sim.release_tool();
            }
            SimCommand::Joints {
                instrument,
                command,
            } => {
                // The command path checked the index against the scene.
                let _ = sim.command_instrument(instrument as usize, command);
            }
            SimCommand::Reset => {
                sim.reset();
                self.fault = false;
                self.reset_requested = true;
            }
        }
    }

    /// The tick after the commands: one guarded step (or the recovery's
    /// sub-steps) unless paused or stopped; a diverging step is rolled
    /// back and the recovery escalated.
    pub fn step(&mut self, sim: &mut Simulation) -> TickOutcome {
        if self.reset_requested {
            self.reset_requested = false;
            self.recovery.level = 1;
            self.recovery.until = 0;
            self.recovery.relax(sim, 0);
            self.sample_tick = self.tick;
            self.sample_time = sim.time;
        }
        let stepped = !self.paused && !self.fault;
        let mut caught = None;
        let mut cg = 0;
        let mut committed = false;
        if stepped {
            for _ in 0..self.recovery.substeps() {
                match sim.step() {
                    Ok(r) => {
                        cg += r.cg_iterations;
                        committed = true;
                    }
                    Err(divergence) => {
                        // Rolled back already; escalate the measure and
                        // report. The next tick steps again.
                        let action = self.recovery.escalate(sim, self.tick);
                        self.fault = action == RecoveryAction::Stopped;
                        caught = Some(Fault { divergence, action });
                        break;
                    }
                }
            }
            if caught.is_none() {
                self.recovery.relax(sim, self.tick);
            }
        }
        self.tick += 1;
        if committed && caught.is_none() {
            self.sample_tick = self.tick;
            self.sample_time = sim.time;
        }
        let state = if self.fault || caught.is_some() {
            RunState::Fault
        } else if self.paused {
            RunState::Paused
        } else {
            RunState::Enabled
        };
        let out = TickOutcome {
            tick: self.tick,
            state,
            stepped,
            cg_iterations: cg,
            fault: caught,
            committed: committed && caught.is_none(),
        };
        self.last = Some(out);
        out
    }

    /// The contact sample this tick publishes. In fault — the tick that
    /// caught a divergence, and every tick while stopped — it is zero (no
    /// force from a rejected step, nor a frozen one from before it, may
    /// reach a haptic device); otherwise the last kept step's sample.
    pub fn published_sample(&self, sim: &Simulation) -> PublishedSample {
        let fault = self.last.is_some_and(|o| o.state == RunState::Fault);
        if fault {
            return PublishedSample {
                sample: ToolSample::none(),
                tick: self.tick,
                sim_time_s: sim.time,
                fresh: true,
            };
        }
        PublishedSample {
            sample: sim.tool_sample(),
            tick: self.sample_tick,
            sim_time_s: self.sample_time,
            fresh: self.last.is_some_and(|o| o.committed),
        }
    }
}
