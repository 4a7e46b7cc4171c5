//! The one place a command is checked, whatever transport brought it: TCP
//! hands over the wire's [`Command`], shared memory converts its
//! `ShmCommand` into one first ([`crate::convert::command_from_shm`]).
//! [`CommandPath::submit`] then asks, in this order, whether the caller may
//! control the tool ([`authorise`]), whether the command is one the scene
//! can take ([`check`]: finite values, unit quaternion, workspace, force
//! bound, target nodes), and queues it for the simulation thread, which
//! only steps and publishes. A refusal is answered to the caller where a
//! channel back exists, and logged the same way for both transports.

use crate::control::Control;
use crate::convert::{self, SceneIndex};
use crate::rate::TokenBucket;
use crate::shared::Shared;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use vesselsim::instrument::{JointLimits, Joints};
use vesselsim::tick::{SimCommand, MAX_FORCE_NODES};
use vesselsim_proto::messages::{
    Command, ErrorCode, ForceTarget, NodeSet, Role, ServoJoint, Subscribe,
};

/// Which transport a command came by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Transport {
    Tcp,
    Shm,
    /// OpenIGTLink (3D Slicer, PLUS).
    Igtl,
    /// The browser viewer's WebSocket.
    Http,
    /// The Zenoh bridge (clients on other hosts).
    Zenoh,
}

impl Transport {
    pub fn name(self) -> &'static str {
        match self {
            Transport::Tcp => "tcp",
            Transport::Shm => "shm",
            Transport::Igtl => "igtl",
            Transport::Http => "http",
            Transport::Zenoh => "zenoh",
        }
    }
}

/// Who sent a command: a TCP client with its handshake's role, or a
/// shared-memory publisher, who is the master's only with its key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Caller {
    pub transport: Transport,
    /// The TCP client (for shared memory: the master whose key it carried).
    pub client: Option<u64>,
    pub role: Role,
}

/// What a command may ask for: one structure for every transport.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandLimits {
    /// Where the tool may be commanded (m): `(min, max)` corners.
    pub workspace: ([f64; 3], [f64; 3]),
    /// How far a pose quaternion's norm may be from 1.
    pub quaternion_tolerance: f64,
    /// The largest `servo_cf` force (N, magnitude).
    pub max_force_n: f64,
    /// Mesh nodes (targets are below this).
    pub nodes: u32,
    /// Visual-model vertices (0 without one).
    pub visual_vertices: u32,
    /// Each instrument's joint bounds, in the scene's order.
    pub instruments: Vec<JointLimits>,
}

pub use crate::refusal::Refusal;

fn refuse(seq: Option<u64>, code: ErrorCode, message: String) -> Refusal {
    Refusal { seq, code, message }
}

/// Commands that move the tool or change the simulation.
pub fn is_control(cmd: &Command) -> bool {
    matches!(
        cmd,
        Command::ServoCp(_)
            | Command::ServoCf(_)
            | Command::ServoJp(_)
            | Command::ServoJv(_)
            | Command::ClearForces
            | Command::Pause
            | Command::Resume
            | Command::Reset
    )
}

/// The command's sequence number, for the refusal.
pub fn seq(cmd: &Command) -> Option<u64> {
    match cmd {
        Command::ServoCp(c) => Some(c.seq),
        Command::ServoCf(c) => Some(c.seq),
        Command::ServoJp(c) | Command::ServoJv(c) => Some(c.seq),
        Command::Ping { seq } => Some(*seq),
        _ => None,
    }
}

/// May `caller` send `cmd`, with `holder` holding the tool?
pub fn authorise(caller: &Caller, holder: Option<u64>, cmd: &Command) -> Result<(), Refusal> {
    if !is_control(cmd) {
        return Ok(());
    }
    let seq = seq(cmd);
    if caller.transport == Transport::Shm && caller.client.is_none() {
        return Err(refuse(
            seq,
            ErrorCode::NotAllowed,
            "a shared-memory command without the master's key may not control the tool; take the master role over TCP and send with its Welcome.shm_key".into(),
        ));
    }
    if caller.role != Role::Master {
        return Err(refuse(
            seq,
            ErrorCode::NotAllowed,
            format!(
                "a {:?} client may not send control commands; only a Master may",
                caller.role
            ),
        ));
    }
    if holder != caller.client {
        return Err(refuse(
            seq,
            ErrorCode::MasterTaken,
            match holder {
                Some(h) => format!("client {h} holds control of the tool; this client is read-only"),
                None => "no client holds the tool: this master's lease ended (silent for master_silence_s while another master claimed, or released); reconnect or claim it again".into(),
            },
        ));
    }
    Ok(())
}

/// `|v|` without overflow (1e300 N is 1e300 N, not infinity).
fn norm(v: &[f64; 3]) -> f64 {
    let scale = v.iter().fold(0.0_f64, |m, c| m.max(c.abs()));
    if scale == 0.0 || !scale.is_finite() {
        return scale;
    }
    scale * v.iter().map(|c| (c / scale).powi(2)).sum::<f64>().sqrt()
}

/// A number as a person reads it: `1e300`, not three hundred digits.
pub fn number(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Is `cmd` one the scene can take within `limits`?
pub fn check(cmd: &Command, limits: &CommandLimits) -> Result<(), Refusal> {
    let seq = seq(cmd);
    let invalid = |m: String| Err(refuse(seq, ErrorCode::InvalidCommand, m));
    match cmd {
        Command::ServoCp(p) => {
            if !finite(&p.position_m) || !finite(&p.orientation) {
                return invalid(format!("servo_cp {}: non-finite pose", p.seq));
            }
            let (lo, hi) = limits.workspace;
            if (0..3).any(|k| p.position_m[k] < lo[k] || p.position_m[k] > hi[k]) {
                return invalid(format!(
                    "servo_cp {}: position {:?} m outside the workspace {:?}..{:?} m",
                    p.seq, p.position_m, lo, hi
                ));
            }
            let qn = p.orientation.iter().map(|c| c * c).sum::<f64>().sqrt();
            if (qn - 1.0).abs() > limits.quaternion_tolerance {
                return invalid(format!(
                    "servo_cp {}: quaternion norm {qn}: expected a unit quaternion (within {})",
                    p.seq, limits.quaternion_tolerance
                ));
            }
            Ok(())
        }
        Command::ServoCf(f) => {
            if !finite(&f.force_n) {
                return invalid(format!("servo_cf {}: non-finite force", f.seq));
            }
            let magnitude = norm(&f.force_n);
            if magnitude > limits.max_force_n {
                return invalid(format!(
                    "servo_cf {}: force {} N: expected at most max_force_n = {} N",
                    f.seq,
                    number(magnitude),
                    number(limits.max_force_n)
                ));
            }
            check_force_target(f.seq, &f.target, limits)
        }
        Command::ServoJp(j) => check_joints("servo_jp", j, limits),
        Command::ServoJv(j) => check_joints("servo_jv", j, limits),
        _ => Ok(()),
    }
}

/// A joint command: an instrument of the scene, finite joints, a
/// position within the travel (servo_jp) or rates within the bounds
/// (servo_jv).
fn check_joints(name: &str, j: &ServoJoint, limits: &CommandLimits) -> Result<(), Refusal> {
    let invalid = |m: String| Err(refuse(Some(j.seq), ErrorCode::InvalidCommand, m));
    let Some(bounds) = limits.instruments.get(j.instrument as usize) else {
        return invalid(format!(
            "{name} {}: instrument {}: the scene has {} instrument(s)",
            j.seq,
            j.instrument,
            limits.instruments.len()
        ));
    };
    if !j.insertion.is_finite() || !j.rotation.is_finite() {
        return invalid(format!(
            "{name} {}: non-finite joints ({}, {})",
            j.seq, j.insertion, j.rotation
        ));
    }
    let checked = if name == "servo_jp" {
        bounds.check_insertion(j.insertion)
    } else {
        bounds.check_rates(Joints {
            insertion: j.insertion,
            rotation: j.rotation,
        })
    };
    match checked {
        Ok(()) => Ok(()),
        Err(m) => invalid(format!(
            "{name} {}: instrument {}: {m}",
            j.seq, j.instrument
        )),
    }
}

fn check_force_target(
    seq: u64,
    target: &ForceTarget,
    limits: &CommandLimits,
) -> Result<(), Refusal> {
    let invalid = |m: String| Err(refuse(Some(seq), ErrorCode::InvalidCommand, m));
    let list: &[u32] = match target {
        ForceTarget::SurfacePoint(p) | ForceTarget::NearestTo(p) => {
            if !finite(p) {
                return invalid(format!("servo_cf {seq}: non-finite point"));
            }
            return Ok(());
        }
        ForceTarget::Node(i) => std::slice::from_ref(i),
        ForceTarget::Nodes(v) => v,
    };
    if list.is_empty() || list.len() > MAX_FORCE_NODES {
        return invalid(format!(
            "servo_cf {seq}: {} target nodes: expected 1 to {MAX_FORCE_NODES}",
            list.len()
        ));
    }
    if let Some(&bad) = list.iter().find(|&&i| i >= limits.nodes) {
        return invalid(format!(
            "servo_cf {seq}: node {bad} out of range; the mesh has {} nodes",
            limits.nodes
        ));
    }
    Ok(())
}

/// Checks a subscription and resolves its node list: every index in range,
/// none twice (a list is at most the mesh: a client cannot make a frame
/// larger than the whole mesh's), decimation 1 to 100 000.
pub fn check_subscription(
    sub: &Subscribe,
    limits: &CommandLimits,
    surface: &[u32],
) -> Result<Vec<u32>, Refusal> {
    let invalid = |m: String| Err(refuse(None, ErrorCode::InvalidCommand, m));
    let Some(d) = &sub.displacements else {
        return Ok(Vec::new());
    };
    if d.decimation == 0 || d.decimation > 100_000 {
        return invalid(format!(
            "subscribe: decimation {}: expected 1 to 100000",
            d.decimation
        ));
    }
    let n = limits.nodes;
    match &d.nodes {
        NodeSet::Visual if limits.visual_vertices == 0 => {
            invalid("subscribe: nodes = Visual, but the scene has no [visual] model".into())
        }
        NodeSet::Visual => Ok((0..limits.visual_vertices).collect()),
        NodeSet::All => Ok((0..n).collect()),
        NodeSet::Surface => Ok(surface.to_vec()),
        NodeSet::List(v) => {
            if v.len() > n as usize {
                return invalid(format!(
                    "subscribe: {} nodes listed; the mesh has {n} (use nodes = All)",
                    v.len()
                ));
            }
            if let Some(&bad) = v.iter().find(|&&i| i >= n) {
                return invalid(format!(
                    "subscribe: node {bad} out of range; the mesh has {n} nodes"
                ));
            }
            let mut seen = vec![false; n as usize];
            for &i in v {
                if std::mem::replace(&mut seen[i as usize], true) {
                    return invalid(format!("subscribe: node {i} listed twice"));
                }
            }
            Ok(v.clone())
        }
    }
}

/// The path every control command takes into the simulation.
pub struct CommandPath {
    pub limits: CommandLimits,
    pub scene: SceneIndex,
    pub control: Control,
    shared: Arc<Shared>,
    log: RefusalLog,
}

impl CommandPath {
    pub fn new(
        limits: CommandLimits,
        scene: SceneIndex,
        control: Control,
        shared: Arc<Shared>,
    ) -> Self {
        CommandPath {
            limits,
            scene,
            control,
            shared,
            log: RefusalLog::default(),
        }
    }

    /// Authorises, checks and queues a control command; a refusal is
    /// logged here and returned for the caller to be told.
    pub fn submit(&self, caller: &Caller, cmd: &Command) -> Result<(), Refusal> {
        self.admit(caller, cmd).map_err(|r| self.refused(caller, r))
    }

    /// The scene's checks alone, for a sender about to take the tool in
    /// order to send `cmd` (OpenIGTLink's first TRANSFORM): a command that
    /// would be refused must not claim the tool on its way to the refusal.
    /// The same [`check`] as [`Self::submit`]'s, logged the same way.
    pub fn check_before_claim(&self, caller: &Caller, cmd: &Command) -> Result<(), Refusal> {
        check(cmd, &self.limits).map_err(|r| self.refused(caller, r))
    }

    /// Logs a refusal decided before the checks (a malformed frame or
    /// payload, a rate exceeded) the way every refusal is logged.
    pub fn refused(&self, caller: &Caller, r: Refusal) -> Refusal {
        self.log.refused(caller, &r);
        r
    }

    fn admit(&self, caller: &Caller, cmd: &Command) -> Result<(), Refusal> {
        if let (Role::Master, Some(id)) = (caller.role, caller.client) {
            self.heard(id);
        }
        authorise(caller, self.control.holder(), cmd)?;
        if matches!(cmd, Command::Ping { .. }) {
            // A heartbeat: heard above, nothing for the simulation.
            return Ok(());
        }
        check(cmd, &self.limits)?;
        let Some(sim) = convert::sim_command(cmd, &self.scene) else {
            return Err(refuse(
                seq(cmd),
                ErrorCode::InvalidCommand,
                "the scene has no surface node to place this force on".into(),
            ));
        };
        self.shared.commands.push(sim).map_err(|_| {
            refuse(
                seq(cmd),
                ErrorCode::Busy,
                "command queue full; command dropped".into(),
            )
        })
    }

    /// Master `id` was heard from on its own channel (any frame on its
    /// connection, a command with its key, a signed Zenoh sample): its
    /// lease is renewed, or resumed if it had lapsed and the tool is free.
    pub fn heard(&self, id: u64) {
        if self.control.heard(id).is_some() {
            tracing::info!(
                client = id,
                "the silent master is heard again and the tool was free: its lease resumes"
            );
        }
    }

    /// The master not heard from for `master_silence_s`, if any, loses
    /// the tool as if it had disconnected: a frozen console's last pose
    /// or force is not left applied. Called a few dozen times a second.
    pub fn lapse_silent(&self, now: Instant) {
        if let Some(id) = self.control.lapse_silent(now) {
            self.release_tool();
            tracing::warn!(
                client = id,
                silence_s = %number(self.control.silence.as_secs_f64()),
                "the master fell silent: tool released, its forces cleared (its next message resumes its lease while the tool is free)"
            );
        }
    }

    /// Client `id` is gone: if it held the tool, the tool is released (no
    /// contact, its forces cleared) at the next tick, never left pressing.
    pub fn client_gone(&self, id: u64) {
        if self.control.release(id) {
            self.release_tool();
            tracing::warn!(
                client = id,
                "the master is gone: tool released, its forces cleared"
            );
        }
    }

    fn release_tool(&self) {
        // In the queue, after the master's last commands; a full queue
        // leaves it to the flag, applied once the queue is drained.
        if self.shared.commands.push(SimCommand::ReleaseTool).is_err() {
            self.shared
                .release_tool
                .store(true, std::sync::atomic::Ordering::Release);
        }
    }
}

/// Logs refusals at WARN, at most [`REFUSALS_LOGGED_PER_S`] lines a second
/// per caller (the next line says how many were held back), so a flood of
/// bad commands cannot flood the log.
#[derive(Default)]
struct RefusalLog {
    callers: Mutex<HashMap<CallerKey, (TokenBucket, u64)>>,
}

/// A caller as the refusal log counts it: the transport and the client.
type CallerKey = (Transport, Option<u64>);

/// Refusals logged per caller and second before the rest are counted.
pub const REFUSALS_LOGGED_PER_S: f64 = 10.0;

impl RefusalLog {
    fn refused(&self, caller: &Caller, r: &Refusal) {
        let mut callers = self.callers.lock().unwrap_or_else(|p| p.into_inner());
        if callers.len() > 1024 {
            callers.retain(|_, (b, _)| b.full());
        }
        let (bucket, held_back) = callers
            .entry((caller.transport, caller.client))
            .or_insert_with(|| (TokenBucket::new(REFUSALS_LOGGED_PER_S), 0));
        if !bucket.take() {
            *held_back += 1;
            return;
        }
        // Every caller together, too: a flood of new callers is one flood.
        let Some(others_held_back) = crate::log_gate::WARNINGS.admit(None) else {
            *held_back += 1;
            return;
        };
        tracing::warn!(
            transport = caller.transport.name(),
            client = caller.client.map_or("-".to_string(), |c| c.to_string()),
            code = ?r.code,
            held_back = std::mem::take(held_back),
            others_held_back,
            "command refused: {}",
            r.message
        );
    }
}

/// The refusal of a command past the caller's rate.
pub fn over_rate(seq: Option<u64>, rate: f64) -> Refusal {
    refuse(
        seq,
        ErrorCode::Busy,
        format!("command rate above max_commands_per_s = {rate}: command dropped"),
    )
}
