//! `vesselsim.Client`: a connection to vesseld with a role. Commands are
//! sent as they are given; whether they are allowed and valid is decided
//! by the server, in the one place every transport's commands are checked,
//! and a refusal comes back as an error report (`errors()`). Blocking calls
//! take a timeout and hold the GIL while they wait (the connection's
//! shared-memory ports are tied to the thread that opened them).

use crate::outputs::{
    ErrorEstimate,
    state_name, ContactSample, DisplacementFrame, InstrumentShapes, JointSample, Scene,
};
use crate::VesselsimError;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyType;
use std::time::{Duration, Instant};
use vesselsim_clients::connection::{ClientError, Connection};
use vesselsim_proto::messages::{
    Command, DisplacementStream, ErrorReport, ForceTarget, NodeSet, Output, Role, ServoCf, ServoCp,
    ServoJoint, Subscribe,
};

fn failed(e: ClientError) -> PyErr {
    VesselsimError::new_err(e.to_string())
}

fn role(name: &str) -> PyResult<Role> {
    match name {
        "master" => Ok(Role::Master),
        "haptic" => Ok(Role::Haptic),
        "renderer" => Ok(Role::Renderer),
        "observer" => Ok(Role::Observer),
        other => Err(PyValueError::new_err(format!(
            "role={other:?}: expected \"master\", \"haptic\", \"renderer\" or \"observer\""
        ))),
    }
}

/// Connects to `url` (`tcp://HOST:PORT`, `shm://INSTANCE`,
/// `shm://INSTANCE@HOST:PORT`) as `role`, named `name` in the server's log,
/// with `token` if the server requires one.
#[pyfunction]
#[pyo3(signature = (url, role="observer", name="python", token=None))]
pub fn connect(url: &str, role: &str, name: &str, token: Option<&str>) -> PyResult<Client> {
    let r = self::role(role)?;
    let conn = Connection::connect_with_token(url, r, name, token).map_err(failed)?;
    Ok(Client {
        conn: Some(conn),
        seq: 0,
        errors: Vec::new(),
        state: None,
        reason: String::new(),
    })
}

#[pyclass(unsendable, module = "vesselsim")]
pub struct Client {
    conn: Option<Connection>,
    seq: u64,
    /// Error reports read on the way to other outputs, for `errors()`.
    errors: Vec<ErrorReport>,
    state: Option<&'static str>,
    reason: String,
}

fn now_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

impl Client {
    fn conn(&mut self) -> PyResult<&mut Connection> {
        self.conn
            .as_mut()
            .ok_or_else(|| VesselsimError::new_err("the connection is closed"))
    }

    fn send(&mut self, cmd: Command) -> PyResult<()> {
        self.conn()?.send(&cmd).map_err(failed)
    }

    /// A joint command (`Command::ServoJp` or `ServoJv`), numbered.
    fn joint_command(
        &mut self,
        kind: fn(ServoJoint) -> Command,
        instrument: u32,
        insertion: f64,
        rotation: f64,
    ) -> PyResult<u64> {
        let seq = self.next_seq();
        self.send(kind(ServoJoint {
            seq,
            client_time_s: now_s(),
            instrument,
            insertion,
            rotation,
        }))?;
        Ok(seq)
    }

    fn next_seq(&mut self) -> u64 {
        self.seq += 1;
        self.seq
    }

    /// Reads outputs until one `wanted` arrives or `timeout_s` passes;
    /// errors and state reports on the way are kept.
    fn pump(&mut self, timeout_s: f64, wanted: fn(&Output) -> bool) -> PyResult<Option<Output>> {
        if !(timeout_s >= 0.0 && timeout_s.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "timeout_s={timeout_s}: expected seconds >= 0"
            )));
        }
        let deadline = Instant::now() + Duration::from_secs_f64(timeout_s);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            let Some(out) = self.conn()?.recv_timeout(left).map_err(failed)? else {
                return Ok(None);
            };
            if wanted(&out) {
                return Ok(Some(out));
            }
            match out {
                Output::Error(e) => self.errors.push(e),
                Output::State(s) => {
                    self.state = Some(state_name(s.state));
                    self.reason = s.reason;
                }
                Output::Bye => return Err(VesselsimError::new_err("the server shut down")),
                _ => {}
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
        }
    }
}

#[pymethods]
impl Client {
    /// This client's id on the server (TCP; None over shared memory alone).
    #[getter]
    fn client_id(&self) -> Option<u64> {
        self.conn.as_ref()?.welcome.as_ref().map(|w| w.client_id)
    }

    /// Mesh nodes of the served scene (TCP).
    #[getter]
    fn nodes(&self) -> Option<u32> {
        self.conn.as_ref()?.welcome.as_ref().map(|w| w.nodes)
    }

    /// The server's step rate (Hz).
    #[getter]
    fn rate_hz(&self) -> Option<f64> {
        self.conn.as_ref()?.welcome.as_ref().map(|w| w.rate_hz)
    }

    /// The last server state reported ("enabled", "fault", …) when
    /// subscribed with `state=True`, and its reason.
    #[getter]
    fn state(&self) -> (Option<&'static str>, String) {
        (self.state, self.reason.clone())
    }

    /// Chooses the streams: `displacements` None, "all", "surface",
    /// "visual" or a list of node indices, every `decimation`-th step;
    /// contact samples, state reports, statistics.
    #[pyo3(signature = (displacements=None, decimation=1, contact=false, state=false, stats=false))]
    fn subscribe(
        &mut self,
        displacements: Option<&Bound<'_, PyAny>>,
        decimation: u32,
        contact: bool,
        state: bool,
        stats: bool,
    ) -> PyResult<()> {
        let nodes = match displacements {
            None => None,
            Some(d) => Some(match d.extract::<String>() {
                Ok(s) => match s.as_str() {
                    "all" => NodeSet::All,
                    "surface" => NodeSet::Surface,
                    "visual" => NodeSet::Visual,
                    other => {
                        return Err(PyValueError::new_err(format!(
                            "displacements={other:?}: expected \"all\", \"surface\", \"visual\" or a list of node indices"
                        )))
                    }
                },
                Err(_) => NodeSet::List(d.extract::<Vec<u32>>().map_err(|_| {
                    PyValueError::new_err(
                        "displacements: expected \"all\", \"surface\", \"visual\" or a list of node indices (non-negative integers)",
                    )
                })?),
            }),
        };
        self.send(Command::Subscribe(Subscribe {
            displacements: nodes.map(|nodes| DisplacementStream { decimation, nodes }),
            contact,
            state,
            stats,
        }))
    }

    /// Moves the tool (master only): position (m) and unit quaternion
    /// `[w, x, y, z]`. Returns the command's sequence number.
    #[pyo3(signature = (position_m, orientation=[1.0, 0.0, 0.0, 0.0]))]
    fn servo_cp(&mut self, position_m: [f64; 3], orientation: [f64; 4]) -> PyResult<u64> {
        let seq = self.next_seq();
        self.send(Command::ServoCp(ServoCp {
            seq,
            client_time_s: now_s(),
            position_m,
            orientation,
        }))?;
        Ok(seq)
    }

    /// A force (N) on the mesh (master only), on exactly one target: a
    /// node, a list of nodes, the surface node nearest a point, or the
    /// surface point nearest a point (m). Returns the sequence number.
    #[pyo3(signature = (force_n, node=None, nodes=None, nearest_to=None, surface_point=None))]
    fn servo_cf(
        &mut self,
        force_n: [f64; 3],
        node: Option<u32>,
        nodes: Option<Vec<u32>>,
        nearest_to: Option<[f64; 3]>,
        surface_point: Option<[f64; 3]>,
    ) -> PyResult<u64> {
        let target = ForceTarget::exactly_one(node, nodes, nearest_to, surface_point)
            .map_err(PyValueError::new_err)?;
        let seq = self.next_seq();
        self.send(Command::ServoCf(ServoCf {
            seq,
            force_n,
            target,
        }))?;
        Ok(seq)
    }

    /// Moves instrument `instrument` (its index in `scene().instruments`)
    /// to `insertion` (m past its entry) and `rotation` (rad), at the
    /// scene's bounded rates (master only; CRTK servo_jp). Returns the
    /// sequence number.
    fn servo_jp(&mut self, instrument: u32, insertion: f64, rotation: f64) -> PyResult<u64> {
        self.joint_command(Command::ServoJp, instrument, insertion, rotation)
    }

    /// Moves instrument `instrument` at these rates (m/s, rad/s) until the
    /// next joint command (master only; CRTK servo_jv).
    fn servo_jv(&mut self, instrument: u32, insertion: f64, rotation: f64) -> PyResult<u64> {
        self.joint_command(Command::ServoJv, instrument, insertion, rotation)
    }

    /// The instruments' newest joints and efforts, without waiting (None
    /// before the first; subscribe with `contact=True`; TCP).
    fn latest_joints(&mut self, py: Python<'_>) -> PyResult<Option<JointSample>> {
        match self.conn()?.latest_joints().map_err(failed)? {
            Some(j) => Ok(Some(JointSample::new(py, &j)?)),
            None => Ok(None),
        }
    }

    /// How far off the model is, by its latest check against its fine
    /// model, waiting up to `timeout_s` for one (None when nothing came):
    /// over TCP from the step statistics (subscribe with `stats=True`;
    /// once a second), over shared memory from its `error_estimate`
    /// service. Its `state` says whether the figures mean anything:
    /// "none" (a full model, nothing finer checks it), "pending",
    /// "ready" or "failed".
    #[pyo3(signature = (timeout_s=2.0))]
    fn error_estimate(&mut self, timeout_s: f64) -> PyResult<Option<ErrorEstimate>> {
        if !(timeout_s >= 0.0 && timeout_s.is_finite()) {
            return Err(PyValueError::new_err(format!(
                "timeout_s={timeout_s}: expected seconds >= 0"
            )));
        }
        let deadline = Instant::now() + Duration::from_secs_f64(timeout_s);
        loop {
            if let Some(e) = self.conn()?.latest_error_estimate().map_err(failed)? {
                return Ok(Some(ErrorEstimate::new(&e)));
            }
            if Instant::now() >= deadline {
                return Ok(None);
            }
            // TCP: read until statistics come; shared memory: poll.
            let _ = self.pump(0.05, |o| matches!(o, Output::Stats(_)))?;
        }
    }

    /// The instruments' next centrelines within `timeout_s`, or None (they
    /// come with each displacement frame: subscribe to displacements).
    #[pyo3(signature = (timeout_s=1.0))]
    fn next_instruments(
        &mut self,
        py: Python<'_>,
        timeout_s: f64,
    ) -> PyResult<Option<InstrumentShapes>> {
        match self.pump(timeout_s, |o| matches!(o, Output::Instruments(_)))? {
            Some(Output::Instruments(s)) => Ok(Some(InstrumentShapes::new(py, s)?)),
            _ => Ok(None),
        }
    }

    /// The next joint sample within `timeout_s`, or None.
    #[pyo3(signature = (timeout_s=1.0))]
    fn wait_joints(&mut self, py: Python<'_>, timeout_s: f64) -> PyResult<Option<JointSample>> {
        match self.pump(timeout_s, |o| matches!(o, Output::MeasuredJs(_)))? {
            Some(Output::MeasuredJs(j)) => Ok(Some(JointSample::new(py, &j)?)),
            _ => Ok(None),
        }
    }

    fn clear_forces(&mut self) -> PyResult<()> {
        self.send(Command::ClearForces)
    }

    fn pause(&mut self) -> PyResult<()> {
        self.send(Command::Pause)
    }

    fn resume(&mut self) -> PyResult<()> {
        self.send(Command::Resume)
    }

    fn reset(&mut self) -> PyResult<()> {
        self.send(Command::Reset)
    }

    /// The newest contact sample received, without waiting (None before
    /// the first; subscribe with `contact=True`).
    fn latest_contact(&mut self, py: Python<'_>) -> PyResult<Option<ContactSample>> {
        match self.conn()?.latest_contact().map_err(failed)? {
            Some(c) => Ok(Some(ContactSample::new(py, &c)?)),
            None => Ok(None),
        }
    }

    /// The next contact sample within `timeout_s`, or None.
    #[pyo3(signature = (timeout_s=1.0))]
    fn wait_contact(&mut self, py: Python<'_>, timeout_s: f64) -> PyResult<Option<ContactSample>> {
        match self.pump(timeout_s, |o| matches!(o, Output::MeasuredCf(_)))? {
            Some(Output::MeasuredCf(c)) => Ok(Some(ContactSample::new(py, &c)?)),
            _ => Ok(None),
        }
    }

    /// The next displacement frame within `timeout_s`, or None.
    #[pyo3(signature = (timeout_s=1.0))]
    fn next_displacements(
        &mut self,
        py: Python<'_>,
        timeout_s: f64,
    ) -> PyResult<Option<DisplacementFrame>> {
        match self.pump(timeout_s, |o| matches!(o, Output::Displacements(_)))? {
            Some(Output::Displacements(f)) => Ok(Some(DisplacementFrame::new(py, f)?)),
            _ => Ok(None),
        }
    }

    /// The scene at rest (TCP): node positions, surface triangles, tool.
    #[pyo3(signature = (timeout_s=5.0))]
    fn scene(&mut self, py: Python<'_>, timeout_s: f64) -> PyResult<Scene> {
        self.send(Command::GetScene)?;
        match self.pump(timeout_s, |o| matches!(o, Output::Scene(_)))? {
            Some(Output::Scene(s)) => Scene::new(py, s),
            _ => Err(VesselsimError::new_err(format!(
                "no scene within {timeout_s} s"
            ))),
        }
    }

    /// The server's error reports since the last call (refused commands),
    /// each `(seq, code, message)`.
    fn errors(&mut self) -> PyResult<Vec<(Option<u64>, String, String)>> {
        let mut all = std::mem::take(&mut self.errors);
        all.extend(self.conn()?.take_errors().map_err(failed)?);
        Ok(all
            .into_iter()
            .map(|e| (e.seq, format!("{:?}", e.code), e.message))
            .collect())
    }

    /// Closes the connection; a master's tool is released by the server.
    fn close(&mut self) {
        self.conn = None;
    }

    #[getter]
    fn closed(&self) -> bool {
        self.conn.is_none()
    }

    fn __enter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    #[pyo3(signature = (_kind=None, _value=None, _trace=None))]
    fn __exit__(
        &mut self,
        _kind: Option<&Bound<'_, PyType>>,
        _value: Option<&Bound<'_, PyAny>>,
        _trace: Option<&Bound<'_, PyAny>>,
    ) -> bool {
        self.close();
        false
    }
}
