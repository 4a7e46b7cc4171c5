//! Every message of the wire, as plain serde types. Units: metres,
//! newtons, seconds; quaternions are `[w, x, y, z]`. Displacements travel
//! as f32 (renderers need no more); poses and forces as f64.

use serde::{Deserialize, Serialize};

/// What a client is; the server enforces what each role may send.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Role {
    /// Holds control of the tool: sends poses and forces.
    Master,
    /// Polls contact samples at haptic rate.
    Haptic,
    /// Subscribes to displacement frames.
    Renderer,
    /// Reads state and statistics.
    Observer,
}

/// The first frame a client sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hello {
    pub magic: [u8; 4],
    pub version: u16,
    pub role: Role,
    pub token: Option<String>,
    pub client_name: String,
}

/// The server's answer to an accepted [`Hello`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    pub version: u16,
    pub client_id: u64,
    pub instance: String,
    pub rate_hz: f64,
    pub nodes: u32,
    /// Vertices of the visual model (0 without one).
    pub visual_vertices: u32,
    /// For the master only, while it holds the tool: the key its
    /// shared-memory commands must carry (`ShmCommand::key`) to be taken
    /// as the master's; 0 for every other client. A new master gets a new
    /// key, and the old one stops working.
    pub shm_key: u64,
}

/// Commands from clients, applied at step boundaries in arrival order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Command {
    /// Tool pose (CRTK servo_cp).
    ServoCp(ServoCp),
    /// A force on mesh nodes (CRTK servo_cf).
    ServoCf(ServoCf),
    /// Removes every force applied with `servo_cf`.
    ClearForces,
    Pause,
    Resume,
    /// Back to the rest shape, time zero.
    Reset,
    Subscribe(Subscribe),
    /// Asks for the scene description (rest positions, surface).
    GetScene,
    /// Asks for the latest step statistics.
    GetStats,
    /// Answered at once by the transport with `Pong` (round-trip latency).
    Ping {
        seq: u64,
    },
    /// An instrument's joints: insertion (m) and rotation (rad) (CRTK
    /// servo_jp), followed at the scene's speed and turn rate.
    ServoJp(ServoJoint),
    /// An instrument's joint rates: m/s and rad/s (CRTK servo_jv), held
    /// until the next joint command.
    ServoJv(ServoJoint),
}

/// A joint command to instrument `instrument` (its index in the scene
/// description's `instruments`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoJoint {
    pub seq: u64,
    /// The client's clock (s).
    pub client_time_s: f64,
    pub instrument: u32,
    /// m (servo_jp) or m/s (servo_jv).
    pub insertion: f64,
    /// rad (servo_jp) or rad/s (servo_jv).
    pub rotation: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoCp {
    pub seq: u64,
    /// The client's clock (s), echoed in statistics for latency.
    pub client_time_s: f64,
    pub position_m: [f64; 3],
    /// Unit quaternion `[w, x, y, z]`.
    pub orientation: [f64; 4],
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ServoCf {
    pub seq: u64,
    /// Total force (N), spread evenly over the target's nodes.
    pub force_n: [f64; 3],
    pub target: ForceTarget,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ForceTarget {
    Node(u32),
    Nodes(Vec<u32>),
    /// The surface node nearest to a point (m).
    NearestTo([f64; 3]),
    /// The collision surface's point nearest to a point (m), the force
    /// spread barycentrically onto the nodes around it (a mouse drag or an
    /// instrument stab on the rendered surface).
    SurfacePoint([f64; 3]),
}

impl ForceTarget {
    /// The target of a force named by keyword, as JSON and Python clients
    /// name it: exactly one of `node`, `nodes`, `nearest_to` and
    /// `surface_point` must be given; otherwise the error says so.
    pub fn exactly_one(
        node: Option<u32>,
        nodes: Option<Vec<u32>>,
        nearest_to: Option<[f64; 3]>,
        surface_point: Option<[f64; 3]>,
    ) -> Result<ForceTarget, &'static str> {
        let targets = [
            node.map(ForceTarget::Node),
            nodes.map(ForceTarget::Nodes),
            nearest_to.map(ForceTarget::NearestTo),
            surface_point.map(ForceTarget::SurfacePoint),
        ];
        let mut given = targets.into_iter().flatten();
        match (given.next(), given.next()) {
            (Some(target), None) => Ok(target),
            _ => Err("servo_cf: give exactly one of node, nodes, nearest_to and surface_point"),
        }
    }
}

/// Which streams a client wants; a new subscription replaces the old.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Subscribe {
    pub displacements: Option<DisplacementStream>,
    pub contact: bool,
    pub state: bool,
    pub stats: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisplacementStream {
    /// Every `decimation`-th step (≥ 1).
    pub decimation: u32,
    pub nodes: NodeSet,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum NodeSet {
    All,
    Surface,
    List(Vec<u32>),
    /// Every vertex of the scene's visual model (`[visual]`), mapped onto
    /// the mechanical nodes; `nodes` in the frames are vertex indices.
    Visual,
}

/// Everything the server sends.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Output {
    Welcome(Welcome),
    /// The handshake was refused; the connection closes.
    Refused(ErrorReport),
    Displacements(DisplacementFrame),
    MeasuredCf(ContactSample),
    /// Every instrument's joints and effort at a tick (CRTK measured_js
    /// and measured_jf), on the contact stream of a scene with instruments.
    MeasuredJs(JointSample),
    /// Every instrument's centreline with each displacement frame, in a
    /// scene with instruments: what a renderer draws of them.
    Instruments(InstrumentShapes),
    Scene(SceneDescription),
    State(StateReport),
    Stats(StepStats),
    Error(ErrorReport),
    /// The answer to `Ping`.
    Pong {
        seq: u64,
    },
    /// The server shuts down; the connection closes.
    Bye,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DisplacementFrame {
    pub tick: u64,
    pub sim_time_s: f64,
    /// Frames this client missed since the last one it got (slow reader).
    pub dropped_before: u64,
    /// Wall-clock time (ns since the Unix epoch) at which the step ended,
    /// for step-end-to-client latency on the same host.
    pub step_end_unix_ns: u64,
    /// Commands the simulation had applied when this step ended (counts
    /// every client's; a client that knows it is alone can time
    /// command-to-effect latency with it).
    pub commands_applied: u64,
    /// Node indices, in the order of `displacements_m` (the subscribed set).
    pub nodes: Vec<u32>,
    pub displacements_m: Vec<[f32; 3]>,
}

/// What a haptic loop renders (contact arrives with the tool issue; until
/// then `in_contact` is false and forces are zero).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ContactSample {
    pub tick: u64,
    pub sim_time_s: f64,
    pub force_n: [f64; 3],
    pub torque_nm: [f64; 3],
    pub point_m: [f64; 3],
    pub normal: [f64; 3],
    pub depth_m: f64,
    pub in_contact: bool,
    /// Local 3×3 stiffness (N/m), row-major.
    pub stiffness_n_per_m: [f64; 9],
    /// The tool position the sample was computed at (`x₀` of
    /// `F = F₀ + K (x − x₀)`).
    pub tool_position_m: [f64; 3],
    /// Wall-clock time (ns since the Unix epoch) at which the step that
    /// computed this sample ended (never re-stamped: a paused server's
    /// sample ages), for sample latency and staleness on the same host.
    pub step_end_unix_ns: u64,
    /// The server's state when it sent the sample. In `Fault` the force,
    /// torque and stiffness are zero and `in_contact` is false: a force
    /// from a rejected step never leaves the server, and a haptic loop
    /// renders zero on a `Fault` sample whatever it holds.
    pub state: ServerState,
}

/// The instruments at one tick, in the scene description's order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct JointSample {
    pub tick: u64,
    pub sim_time_s: f64,
    pub step_end_unix_ns: u64,
    /// As for [`ContactSample::state`]: in `Fault` every effort and tip
    /// force is zero (a force from a rejected step never leaves the
    /// server).
    pub state: ServerState,
    pub instruments: Vec<InstrumentReading>,
}

/// One instrument's joints (measured_js), what its drive applies
/// (measured_jf), and its tip.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct InstrumentReading {
    /// Insertion (m past the entry) and rotation (rad).
    pub position: [f64; 2],
    /// Their rates over the tick (m/s, rad/s).
    pub velocity: [f64; 2],
    /// The drive's axial force (N, > 0 pushing in) and torque about the
    /// axis (N·m).
    pub effort: [f64; 2],
    pub tip_m: [f64; 3],
    /// Unit tangent at the tip.
    pub tip_direction: [f64; 3],
    /// The wall's force on the tip (N).
    pub tip_force_n: [f64; 3],
    /// Nodes touching the wall.
    pub contacts: u32,
    /// The tip force is above the scene's `perforation_force_n`.
    pub perforation: bool,
}

/// The instruments' shapes at one tick, in the scene description's order.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct InstrumentShapes {
    pub tick: u64,
    pub sim_time_s: f64,
    pub instruments: Vec<Centreline>,
}

/// One instrument's inserted part: its nodes from the entry to the tip
/// (m, f32 as displacements are) and its outer radius (m).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Centreline {
    pub radius_m: f64,
    pub points_m: Vec<[f32; 3]>,
}

/// An instrument as the scene declares it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InstrumentDescription {
    pub name: String,
    /// `guidewire` or `catheter`.
    pub kind: String,
    pub length_m: f64,
    pub outer_diameter_m: f64,
    /// The insertion joint's travel (m) and the joints' fastest rates
    /// (m/s, rad/s): `servo_jp` beyond the travel and `servo_jv` beyond
    /// the rates are refused.
    pub travel_m: [f64; 2],
    pub max_speed_m_s: f64,
    pub max_turn_rate_rad_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneDescription {
    pub units: String,
    pub element_kind: String,
    pub rest_positions_m: Vec<[f64; 3]>,
    pub surface_triangles: Vec<[u32; 3]>,
    /// The visual model, when the scene has one.
    pub visual: Option<VisualDescription>,
    /// The tool, when the scene has one.
    pub tool: Option<ToolDescription>,
    /// The scene's instruments, in the order joint commands index them.
    pub instruments: Vec<InstrumentDescription>,
}

/// A renderer's surface at rest, streamed with `NodeSet::Visual`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VisualDescription {
    pub rest_positions_m: Vec<[f64; 3]>,
    pub triangles: Vec<[u32; 3]>,
}

/// The rigid tool the master drives.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ToolDescription {
    /// `sphere` or `capsule`.
    pub shape: String,
    pub radius_m: f64,
    /// Capsules: the core length behind the tip, along the tool's −z.
    pub length_m: f64,
}

/// Also sent over shared memory as its discriminant (0–3).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[repr(u32)]
pub enum ServerState {
    #[default]
    Disabled = 0,
    Enabled = 1,
    Paused = 2,
    Fault = 3,
}

impl ServerState {
    /// From the `u32` of a shared-memory payload; an unknown value is
    /// taken as `Fault` (what cannot be read is not trusted).
    pub fn from_u32(v: u32) -> Self {
        match v {
            0 => ServerState::Disabled,
            1 => ServerState::Enabled,
            2 => ServerState::Paused,
            _ => ServerState::Fault,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StateReport {
    pub state: ServerState,
    pub tick: u64,
    pub sim_time_s: f64,
    /// Why, for `Fault` (the divergence caught and what recovery does);
    /// empty otherwise.
    pub reason: String,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StepStats {
    pub tick: u64,
    pub step_us_p50: f64,
    pub step_us_p99: f64,
    pub step_us_max: f64,
    pub overruns: u64,
    /// How late the loop woke for its ticks (µs past the deadline): the
    /// loop's jitter.
    pub wake_late_us_p50: f64,
    pub wake_late_us_p99: f64,
    /// The step's CPU time on its own thread (µs), p50 and p99: the
    /// computation without the time the OS gave the core to others, so
    /// load on a shared machine shows here only as cache and memory
    /// effects, and in `step_us_*` as preemption too.
    pub step_cpu_us_p50: f64,
    pub step_cpu_us_p99: f64,
    pub cg_iterations_mean: f64,
    pub clients: u32,
    pub commands_applied: u64,
    /// How far off the model is, by its latest check.
    pub error_estimate: ErrorEstimateReading,
}

/// Whether the model's error is known.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[repr(u32)]
pub enum EstimateState {
    /// No estimate: the model approximates no finer model (a full model
    /// on its own mesh), or the server's checks are off
    /// (`estimate_hz = 0`).
    #[default]
    None = 0,
    /// A reduced model whose fine model is still being built, or that has
    /// not been checked yet.
    Pending = 1,
    /// The figures are the latest check's.
    Ready = 2,
    /// The latest check failed (its fine step was refused; the log says
    /// why): the figures are not an estimate.
    Failed = 3,
}

impl EstimateState {
    /// As JSON and the clients name it.
    pub fn name(self) -> &'static str {
        match self {
            EstimateState::None => "none",
            EstimateState::Pending => "pending",
            EstimateState::Ready => "ready",
            EstimateState::Failed => "failed",
        }
    }

    pub fn from_u32(v: u32) -> Self {
        match v {
            0 => EstimateState::None,
            1 => EstimateState::Pending,
            2 => EstimateState::Ready,
            _ => EstimateState::Failed,
        }
    }
}

/// A reduced model checked against its fine model brought to equilibrium
/// under the same step's tool pose, loads and forces (quasi-static: the
/// reduced model's inertia is not in it). The figures are zero unless
/// `state` is `Ready`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorEstimateReading {
    pub state: EstimateState,
    /// The tick whose state was checked, and its simulated time.
    pub tick: u64,
    pub sim_time_s: f64,
    /// The largest distance between a shown node and the fine model's
    /// answer there (m), and that over the larger of the fine answer's
    /// largest displacement and itself (at most 1).
    pub displacement_m: f64,
    pub displacement_relative: f64,
    /// The felt force along the contact normal, reduced minus fine (N),
    /// its size over the larger of the two, and the fine model's; none
    /// when neither touches.
    pub force_n: Option<f64>,
    pub force_relative: Option<f64>,
    pub fine_force_n: Option<f64>,
    /// Wall seconds the check took.
    pub took_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ErrorCode {
    BadMagic,
    BadVersion,
    BadFrame,
    FrameTooLarge,
    NotAllowed,
    InvalidCommand,
    Busy,
    HandshakeExpected,
    /// The server requires a token and the one given (or none) is wrong.
    Unauthorized,
    /// Another master holds control of the tool.
    MasterTaken,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ErrorReport {
    /// The offending command's sequence number, when it had one.
    pub seq: Option<u64>,
    pub code: ErrorCode,
    pub message: String,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_force_names_exactly_one_target() {
        assert_eq!(
            ForceTarget::exactly_one(None, None, Some([0.0, 0.0, 0.01]), None),
            Ok(ForceTarget::NearestTo([0.0, 0.0, 0.01]))
        );
        assert_eq!(
            ForceTarget::exactly_one(None, Some(vec![1, 2]), None, None),
            Ok(ForceTarget::Nodes(vec![1, 2]))
        );
        for (node, point) in [(None, None), (Some(3), Some([0.0; 3]))] {
            let e = ForceTarget::exactly_one(node, None, None, point).unwrap_err();
            assert!(e.contains("exactly one of node"), "{e}");
        }
    }
}
