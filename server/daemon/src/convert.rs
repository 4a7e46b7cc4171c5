//! Every conversion between the wire (`vesselsim_proto`), the engine
//! (`vesselsim`) and the session recording, in one place: a command that
//! passed the checks of [`crate::command`] becomes a [`SimCommand`]; a
//! shared-memory command becomes the wire's [`Command`] before it is
//! checked; a tick's sample and displacements become what is published
//! and recorded.

use vesselsim::instrument::{JointCommand, Joints};
use vesselsim::sim::Simulation;
use vesselsim::tick::{PublishedSample, SimCommand, MAX_FORCE_NODES};
use vesselsim_proto::messages::{
    Command, ContactSample, ForceTarget, InstrumentReading, InstrumentShapes, JointSample,
    ServerState, ServoCf, ServoCp, ServoJoint,
};
use vesselsim_proto::session::SessionCommand;
use vesselsim_proto::shm::{kind, ShmCommand, SHM_MAX_FORCE_NODES};

/// Every node's displacement (m) into `out`, as streamed (f32).
pub fn displacements_into(sim: &Simulation, out: &mut [[f32; 3]]) {
    for ((d, x), r) in out.iter_mut().zip(&sim.state.x).zip(sim.mesh.nodes()) {
        let u = x - r;
        *d = [u.x as f32, u.y as f32, u.z as f32];
    }
}

pub fn xyz(v: vesselsim::Vec3) -> [f64; 3] {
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

/// The tick's published contact sample on the wire.
pub fn wire_sample(
    published: &PublishedSample,
    tool: [f64; 3],
    step_end_unix_ns: u64,
    state: ServerState,
) -> ContactSample {
    let s = &published.sample;
    ContactSample {
        tick: published.tick,
        sim_time_s: published.sim_time_s,
        force_n: xyz(s.force),
        torque_nm: xyz(s.torque),
        point_m: xyz(s.point),
        normal: xyz(s.normal),
        depth_m: s.depth,
        in_contact: s.in_contact,
        stiffness_n_per_m: row_major(&s.stiffness),
        tool_position_m: tool,
        step_end_unix_ns,
        state,
    }
}

/// The instruments' readings of the tick into `out` (one per
/// instrument, preallocated): joints, rates, efforts and tips. In `Fault`
/// the efforts and tip forces are zero: a force from a rejected step is
/// never rendered.
pub fn joint_sample_into(
    sim: &Simulation,
    tick: u64,
    step_end_unix_ns: u64,
    state: ServerState,
    out: &mut JointSample,
) {
    out.tick = tick;
    out.sim_time_s = sim.time;
    out.step_end_unix_ns = step_end_unix_ns;
    out.state = state;
    let Some(inv) = sim.instruments.as_deref() else {
        return;
    };
    let trusted = state != ServerState::Fault;
    for (r, s) in out.instruments.iter_mut().zip(inv.samples()) {
        *r = InstrumentReading {
            position: [s.joints.insertion, s.joints.rotation],
            velocity: [s.rates.insertion, s.rates.rotation],
            effort: if trusted {
                [s.effort.force, s.effort.torque]
            } else {
                [0.0; 2]
            },
            tip_m: xyz(s.tip),
            tip_direction: xyz(s.tip_direction),
            tip_force_n: if trusted { xyz(s.tip_force) } else { [0.0; 3] },
            contacts: s.contacts as u32,
            perforation: trusted && s.perforation,
        };
    }
}

/// The instruments' centrelines of the tick into `out` (preallocated to
/// each one's longest: no allocation).
pub fn shapes_into(sim: &Simulation, tick: u64, out: &mut InstrumentShapes) {
    out.tick = tick;
    out.sim_time_s = sim.time;
    let Some(inv) = sim.instruments.as_deref() else {
        return;
    };
    for (k, c) in out.instruments.iter_mut().enumerate() {
        let rod = inv.deployed(k).rod();
        c.radius_m = rod.radius(rod.nodes() - 1);
        c.points_m.clear();
        c.points_m.extend(
            rod.positions()
                .iter()
                .map(|p| [p.x as f32, p.y as f32, p.z as f32]),
        );
    }
}

/// The command as the session file stores it.
pub fn session_command(c: &SimCommand) -> SessionCommand {
    match *c {
        SimCommand::Pose {
            position,
            orientation,
        } => SessionCommand::Pose {
            position_m: position,
            orientation,
        },
        SimCommand::Force {
            nodes,
            count,
            total,
        } => SessionCommand::Force {
            nodes: nodes[..count].to_vec(),
            force_n: total,
        },
        SimCommand::ForceAt { point, total } => SessionCommand::ForceAt {
            point_m: point,
            force_n: total,
        },
        SimCommand::ClearForces => SessionCommand::ClearForces,
        SimCommand::Pause => SessionCommand::Pause,
        SimCommand::Resume => SessionCommand::Resume,
        SimCommand::Reset => SessionCommand::Reset,
        SimCommand::ReleaseTool => SessionCommand::ReleaseTool,
        SimCommand::Joints {
            instrument,
            command,
        } => {
            let (position, j) = match command {
                JointCommand::Position(j) => (true, j),
                JointCommand::Velocity(j) => (false, j),
            };
            SessionCommand::Joints {
                instrument,
                position,
                insertion: j.insertion,
                rotation: j.rotation,
            }
        }
    }
}

/// A shared-memory command as the wire's [`Command`], to be checked like
/// any other; `Err` names what no wire command can be (an unknown kind, a
/// node count past the payload).
pub fn command_from_shm(c: &ShmCommand) -> Result<Command, String> {
    Ok(match c.kind {
        kind::SERVO_CP => Command::ServoCp(ServoCp {
            seq: c.seq,
            client_time_s: c.client_time_s,
            position_m: c.position_m,
            orientation: c.orientation,
        }),
        kind::SERVO_CF | kind::SERVO_CF_AT => {
            let target = if c.kind == kind::SERVO_CF_AT {
                ForceTarget::SurfacePoint(c.position_m)
            } else {
                let count = c.node_count as usize;
                if count > SHM_MAX_FORCE_NODES {
                    return Err(format!(
                        "servo_cf {}: node_count {count}: expected 1 to {SHM_MAX_FORCE_NODES}",
                        c.seq
                    ));
                }
                ForceTarget::Nodes(c.nodes[..count].to_vec())
            };
            Command::ServoCf(ServoCf {
                seq: c.seq,
                force_n: c.force_n,
                target,
            })
        }
        kind::SERVO_JP | kind::SERVO_JV => {
            let joint = ServoJoint {
                seq: c.seq,
                client_time_s: c.client_time_s,
                instrument: c.node_count,
                insertion: c.position_m[0],
                rotation: c.position_m[1],
            };
            if c.kind == kind::SERVO_JP {
                Command::ServoJp(joint)
            } else {
                Command::ServoJv(joint)
            }
        }
        kind::CLEAR_FORCES => Command::ClearForces,
        kind::PAUSE => Command::Pause,
        kind::RESUME => Command::Resume,
        kind::RESET => Command::Reset,
        k => {
            return Err(format!(
            "unknown shared-memory command kind {k}: expected 1 to 9 (vesselsim_proto::shm::kind)"
        ))
        }
    })
}

/// The scene facts a command's target resolves against.
pub struct SceneIndex {
    pub rest_positions: Vec<[f64; 3]>,
    pub surface_nodes: Vec<u32>,
}

impl SceneIndex {
    /// The surface node nearest to `p` at rest.
    fn nearest_surface_node(&self, p: &[f64; 3]) -> Option<u32> {
        let d = |i: u32| {
            let q = self.rest_positions[i as usize];
            (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)
        };
        self.surface_nodes
            .iter()
            .copied()
            .min_by(|&a, &b| d(a).total_cmp(&d(b)))
    }
}

/// The engine's form of a control command that passed
/// [`crate::command::check`]; `None` for commands that are not the
/// simulation's (subscribe, ping, …) or a target that resolves to nothing.
pub fn sim_command(cmd: &Command, scene: &SceneIndex) -> Option<SimCommand> {
    Some(match cmd {
        Command::ServoCp(p) => SimCommand::Pose {
            position: p.position_m,
            orientation: p.orientation,
        },
        Command::ServoCf(f) => {
            let one;
            let list: &[u32] = match &f.target {
                ForceTarget::SurfacePoint(p) => {
                    return Some(SimCommand::ForceAt {
                        point: *p,
                        total: f.force_n,
                    })
                }
                ForceTarget::Node(i) => std::slice::from_ref(i),
                ForceTarget::Nodes(v) => v,
                ForceTarget::NearestTo(p) => {
                    one = scene.nearest_surface_node(p)?;
                    std::slice::from_ref(&one)
                }
            };
            if list.is_empty() || list.len() > MAX_FORCE_NODES {
                return None;
            }
            let mut nodes = [0u32; MAX_FORCE_NODES];
            nodes[..list.len()].copy_from_slice(list);
            SimCommand::Force {
                nodes,
                count: list.len(),
                total: f.force_n,
            }
        }
        Command::ClearForces => SimCommand::ClearForces,
        Command::Pause => SimCommand::Pause,
        Command::Resume => SimCommand::Resume,
        Command::Reset => SimCommand::Reset,
        Command::ServoJp(j) => SimCommand::Joints {
            instrument: j.instrument,
            command: JointCommand::Position(Joints {
                insertion: j.insertion,
                rotation: j.rotation,
            }),
        },
        Command::ServoJv(j) => SimCommand::Joints {
            instrument: j.instrument,
            command: JointCommand::Velocity(Joints {
                insertion: j.insertion,
                rotation: j.rotation,
            }),
        },
        Command::Subscribe(_) | Command::GetScene | Command::GetStats | Command::Ping { .. } => {
            return None
        }
    })
}
