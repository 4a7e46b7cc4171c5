//! What the server sends, as Python sees it: a contact sample, a
//! displacement frame, the scene. Arrays are numpy arrays (float64 for
//! positions and forces, float32 for displacements as on the wire, uint32
//! for indices), built from Rust buffers in one copy.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods};
use pyo3::prelude::*;
use vesselsim_proto::messages as wire;

fn array3(py: Python<'_>, v: [f64; 3]) -> Py<PyArray1<f64>> {
    v.to_vec().into_pyarray(py).unbind()
}

/// A flat buffer as an `(n, 3)` array.
fn rows<T: numpy::Element>(py: Python<'_>, flat: Vec<T>) -> PyResult<Py<PyArray2<T>>> {
    let n = flat.len() / 3;
    Ok(flat.into_pyarray(py).reshape([n, 3])?.unbind())
}

pub fn state_name(s: wire::ServerState) -> &'static str {
    match s {
        wire::ServerState::Disabled => "disabled",
        wire::ServerState::Enabled => "enabled",
        wire::ServerState::Paused => "paused",
        wire::ServerState::Fault => "fault",
    }
}

/// One step's contact: the force on the tool (N) and the local stiffness
/// (N/m) a haptic loop renders as `F = F0 + K (x - x0)`. In `fault` the
/// force and stiffness are zero: a force from a rejected step is never sent.
#[pyclass(frozen, get_all, module = "vesselsim")]
pub struct ContactSample {
    pub tick: u64,
    pub sim_time_s: f64,
    pub force_n: Py<PyArray1<f64>>,
    pub torque_nm: Py<PyArray1<f64>>,
    pub point_m: Py<PyArray1<f64>>,
    pub normal: Py<PyArray1<f64>>,
    pub depth_m: f64,
    pub in_contact: bool,
    /// 3×3, row-major as on the wire.
    pub stiffness_n_per_m: Py<PyArray2<f64>>,
    pub tool_position_m: Py<PyArray1<f64>>,
    pub step_end_unix_ns: u64,
    /// "disabled", "enabled", "paused" or "fault".
    pub state: &'static str,
}

impl ContactSample {
    pub fn new(py: Python<'_>, c: &wire::ContactSample) -> PyResult<Self> {
        Ok(ContactSample {
            tick: c.tick,
            sim_time_s: c.sim_time_s,
            force_n: array3(py, c.force_n),
            torque_nm: array3(py, c.torque_nm),
            point_m: array3(py, c.point_m),
            normal: array3(py, c.normal),
            depth_m: c.depth_m,
            in_contact: c.in_contact,
            stiffness_n_per_m: rows(py, c.stiffness_n_per_m.to_vec())?,
            tool_position_m: array3(py, c.tool_position_m),
            step_end_unix_ns: c.step_end_unix_ns,
            state: state_name(c.state),
        })
    }
}

#[pymethods]
impl ContactSample {
    fn __repr__(&self, py: Python<'_>) -> String {
        let f = self.force_n.bind(py).to_vec().unwrap_or_default();
        format!(
            "ContactSample(tick={}, in_contact={}, force_n={:?}, state={:?})",
            self.tick, self.in_contact, f, self.state
        )
    }
}

/// Displacements (m) of the subscribed nodes at one step: `nodes[i]` moved
/// by `displacements_m[i]`.
#[pyclass(frozen, get_all, module = "vesselsim")]
pub struct DisplacementFrame {
    pub tick: u64,
    pub sim_time_s: f64,
    /// Frames this client missed before this one (it read too slowly).
    pub dropped_before: u64,
    pub step_end_unix_ns: u64,
    pub nodes: Py<PyArray1<u32>>,
    /// `(len(nodes), 3)`, float32 as on the wire.
    pub displacements_m: Py<PyArray2<f32>>,
}

impl DisplacementFrame {
    pub fn new(py: Python<'_>, f: wire::DisplacementFrame) -> PyResult<Self> {
        let flat: Vec<f32> = f.displacements_m.iter().flatten().copied().collect();
        Ok(DisplacementFrame {
            tick: f.tick,
            sim_time_s: f.sim_time_s,
            dropped_before: f.dropped_before,
            step_end_unix_ns: f.step_end_unix_ns,
            nodes: f.nodes.into_pyarray(py).unbind(),
            displacements_m: rows(py, flat)?,
        })
    }
}

#[pymethods]
impl DisplacementFrame {
    fn __repr__(&self, py: Python<'_>) -> String {
        format!(
            "DisplacementFrame(tick={}, sim_time_s={}, nodes={})",
            self.tick,
            self.sim_time_s,
            self.nodes.bind(py).len().unwrap_or(0)
        )
    }
}

/// The scene at rest: node positions (m), the surface triangles over
/// them, the tool.
#[pyclass(frozen, get_all, module = "vesselsim")]
pub struct Scene {
    pub element_kind: String,
    pub rest_positions_m: Py<PyArray2<f64>>,
    pub surface_triangles: Py<PyArray2<u32>>,
    /// "sphere" or "capsule", or None without a tool.
    pub tool_shape: Option<String>,
    pub tool_radius_m: Option<f64>,
    /// The instruments' names, in the order `servo_jp` indexes them.
    pub instruments: Vec<String>,
}

impl Scene {
    pub fn new(py: Python<'_>, s: wire::SceneDescription) -> PyResult<Self> {
        let rest: Vec<f64> = s.rest_positions_m.iter().flatten().copied().collect();
        let tris: Vec<u32> = s.surface_triangles.iter().flatten().copied().collect();
        Ok(Scene {
            element_kind: s.element_kind,
            rest_positions_m: rows(py, rest)?,
            surface_triangles: rows(py, tris)?,
            tool_shape: s.tool.as_ref().map(|t| t.shape.clone()),
            tool_radius_m: s.tool.as_ref().map(|t| t.radius_m),
            instruments: s.instruments.iter().map(|i| i.name.clone()).collect(),
        })
    }
}

/// Every instrument at one step, one row each in the scene's order:
/// joints (insertion m, rotation rad; CRTK measured_js), their rates, the
/// drive's axial force (N) and torque (N·m) (measured_jf), the tip and the
/// wall's force on it. In `fault` the efforts and tip forces are zero.
#[pyclass(frozen, get_all, module = "vesselsim")]
pub struct JointSample {
    pub tick: u64,
    pub sim_time_s: f64,
    pub step_end_unix_ns: u64,
    pub state: &'static str,
    /// `(n, 2)`: insertion (m), rotation (rad).
    pub position: Py<PyArray2<f64>>,
    /// `(n, 2)`: m/s, rad/s.
    pub velocity: Py<PyArray2<f64>>,
    /// `(n, 2)`: axial force (N, > 0 pushing in), torque (N·m).
    pub effort: Py<PyArray2<f64>>,
    /// `(n, 3)` each.
    pub tip_m: Py<PyArray2<f64>>,
    pub tip_force_n: Py<PyArray2<f64>>,
    pub contacts: Vec<u32>,
    pub perforation: Vec<bool>,
}

/// A flat buffer as an `(n, 2)` array.
fn pairs(py: Python<'_>, flat: Vec<f64>) -> PyResult<Py<PyArray2<f64>>> {
    let n = flat.len() / 2;
    Ok(flat.into_pyarray(py).reshape([n, 2])?.unbind())
}

impl JointSample {
    pub fn new(py: Python<'_>, j: &wire::JointSample) -> PyResult<Self> {
        let each = |f: &dyn Fn(&wire::InstrumentReading) -> Vec<f64>| -> Vec<f64> {
            j.instruments.iter().flat_map(f).collect()
        };
        Ok(JointSample {
            tick: j.tick,
            sim_time_s: j.sim_time_s,
            step_end_unix_ns: j.step_end_unix_ns,
            state: state_name(j.state),
            position: pairs(py, each(&|r| r.position.to_vec()))?,
            velocity: pairs(py, each(&|r| r.velocity.to_vec()))?,
            effort: pairs(py, each(&|r| r.effort.to_vec()))?,
            tip_m: rows(py, each(&|r| r.tip_m.to_vec()))?,
            tip_force_n: rows(py, each(&|r| r.tip_force_n.to_vec()))?,
            contacts: j.instruments.iter().map(|r| r.contacts).collect(),
            perforation: j.instruments.iter().map(|r| r.perforation).collect(),
        })
    }
}

#[pymethods]
impl JointSample {
    fn __repr__(&self, py: Python<'_>) -> String {
        let p = self.position.bind(py).to_vec().unwrap_or_default();
        let e = self.effort.bind(py).to_vec().unwrap_or_default();
        format!(
            "JointSample(tick={}, position={p:?}, effort={e:?}, state={:?})",
            self.tick, self.state
        )
    }
}

/// The instruments' centrelines at one step, in the scene's order: each a
/// `(nodes, 3)` float32 array from the entry to the tip (m), and its
/// outer radius (m).
#[pyclass(frozen, get_all, module = "vesselsim")]
pub struct InstrumentShapes {
    pub tick: u64,
    pub sim_time_s: f64,
    pub radius_m: Vec<f64>,
    pub centrelines: Vec<Py<PyArray2<f32>>>,
}

impl InstrumentShapes {
    pub fn new(py: Python<'_>, s: wire::InstrumentShapes) -> PyResult<Self> {
        Ok(InstrumentShapes {
            tick: s.tick,
            sim_time_s: s.sim_time_s,
            radius_m: s.instruments.iter().map(|c| c.radius_m).collect(),
            centrelines: s
                .instruments
                .into_iter()
                .map(|c| rows(py, c.points_m.into_iter().flatten().collect()))
                .collect::<PyResult<_>>()?,
        })
    }
}

#[pymethods]
impl InstrumentShapes {
    fn __repr__(&self, py: Python<'_>) -> String {
        let n: Vec<usize> = self
            .centrelines
            .iter()
            .map(|c| {
                use numpy::PyUntypedArrayMethods;
                c.bind(py).shape()[0]
            })
            .collect();
        format!("InstrumentShapes(tick={}, nodes={n:?})", self.tick)
    }
}

/// A reduced model's latest check against its fine model brought to
/// equilibrium under the same step's inputs (quasi-static). `state`:
/// "none" (the model approximates nothing finer: no estimate), "pending",
/// "ready" (the figures are the check's) or "failed". The force figures
/// are None when neither model touches.
#[pyclass(frozen, get_all, module = "vesselsim")]
pub struct ErrorEstimate {
    pub state: &'static str,
    pub tick: u64,
    pub sim_time_s: f64,
    pub displacement_m: f64,
    pub displacement_relative: f64,
    pub force_n: Option<f64>,
    pub force_relative: Option<f64>,
    pub fine_force_n: Option<f64>,
    pub took_s: f64,
}

impl ErrorEstimate {
    pub fn new(e: &wire::ErrorEstimateReading) -> Self {
        ErrorEstimate {
            state: e.state.name(),
            tick: e.tick,
            sim_time_s: e.sim_time_s,
            displacement_m: e.displacement_m,
            displacement_relative: e.displacement_relative,
            force_n: e.force_n,
            force_relative: e.force_relative,
            fine_force_n: e.fine_force_n,
            took_s: e.took_s,
        }
    }
}

#[pymethods]
impl ErrorEstimate {
    fn __repr__(&self) -> String {
        format!(
            "ErrorEstimate(state={:?}, tick={}, displacement_m={:.3e}, force_n={:?}, force_relative={:?})",
            self.state, self.tick, self.displacement_m, self.force_n, self.force_relative
        )
    }
}
