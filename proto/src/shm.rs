//! Shared-memory payloads and service names (iceoryx2 0.10): fixed-size
//! `#[repr(C)]` types that travel with no serialisation, one service per
//! stream, every name prefixed by the server's instance name.
//!
//! - `vesselsim/<instance>/displacements` — publish–subscribe of a slice
//!   of [`ShmDisplacement`] (one per node, in node order) with a
//!   [`ShmFrameHeader`] user header, every tick;
//! - `vesselsim/<instance>/contact` — publish–subscribe of every tick's
//!   [`ShmContact`], queued [`CONTACT_QUEUE_DEPTH`] deep per subscriber
//!   with a history of one: a haptic loop takes the latest at any rate, a
//!   logger drains them all and misses none. (Not an iceoryx2 blackboard:
//!   a blackboard entry whose writer was killed cannot be written again
//!   while any reader holds the service — iceoryx2 issue #2008 — so a
//!   restarted server could not publish to a surviving haptic loop.)
//! - `vesselsim/<instance>/joints` — publish–subscribe of every tick's
//!   [`ShmJoints`] (the instruments' joints and drive efforts, up to
//!   [`SHM_MAX_INSTRUMENTS`]), a history of one and a short queue: a
//!   haptic loop renders the newest;
//! - `vesselsim/<instance>/error_estimate` — publish–subscribe of a
//!   reduced model's checks against its fine model ([`ShmErrorEstimate`],
//!   one after each, tens a second), a history of one;
//! - `vesselsim/<instance>/commands/<16 hex digits>` — publish–subscribe
//!   of [`ShmCommand`] into the server, applied at the next step boundary:
//!   one service per master lease, named from the lease's key
//!   ([`ServiceNames::commands_of`]), with one publisher place (the
//!   master's) and one subscriber place (the server's), opened when the
//!   lease begins and closed when it ends.
//!
//! Shared memory carries no token: a command controls the tool only when it
//! carries the key the master was given in its TCP `Welcome` (`shm_key`),
//! so the role, the token and the one-master rule are those of TCP. The
//! key keeps other local programs out by API, not against a process of the
//! same user that reads the server's memory (the OS boundary). Its command
//! service's name comes from the key by SHA-256, not the key itself:
//! iceoryx2 lists every service's name to any local process, so the name
//! must not tell the key, and nobody without the key knows it before the
//! service exists (nobody can hold its places in advance).

use iceoryx2::prelude::ZeroCopySend;

/// Most nodes one shared-memory `servo_cf` may name.
pub const SHM_MAX_FORCE_NODES: usize = 64;
/// Most instruments a shared-memory joint sample carries (a guidewire, a
/// catheter and a sheath, and one more).
pub const SHM_MAX_INSTRUMENTS: usize = 4;
/// Joint samples queued per subscriber (a tenth of a second at 1 kHz).
pub const JOINTS_QUEUE_DEPTH: usize = 100;

/// The names of an instance's services.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ServiceNames {
    pub displacements: String,
    pub contact: String,
    pub joints: String,
    pub error_estimate: String,
    prefix: String,
}

impl ServiceNames {
    pub fn new(instance: &str) -> Self {
        ServiceNames {
            displacements: format!("vesselsim/{instance}/displacements"),
            contact: format!("vesselsim/{instance}/contact"),
            joints: format!("vesselsim/{instance}/joints"),
            error_estimate: format!("vesselsim/{instance}/error_estimate"),
            prefix: format!("vesselsim/{instance}/commands"),
        }
    }

    /// The command service of the master whose `Welcome.shm_key` is `key`.
    pub fn commands_of(&self, key: u64) -> String {
        use sha2::Digest as _;
        let mut h = sha2::Sha256::new();
        h.update(b"vesselsim shm command service\0");
        h.update(key.to_le_bytes());
        let digest = h.finalize();
        let tag: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
        format!("{}/{tag}", self.prefix)
    }

    /// What the banner says of the command services.
    pub fn commands_pattern(&self) -> String {
        format!("{}/<per master>", self.prefix)
    }
}

/// The command service's places: the master's publisher and the server's
/// subscriber, nobody else's. Both sides open it with these (whichever
/// comes first creates it).
pub const COMMAND_PUBLISHERS: usize = 1;
pub const COMMAND_SUBSCRIBERS: usize = 1;
/// Commands the service holds for the server at once.
pub const COMMAND_BUFFER: usize = 256;

/// How many contact samples the contact service holds per subscriber
/// (one second at 1 kHz): a reader stalled for less than this misses none.
pub const CONTACT_QUEUE_DEPTH: usize = 1024;

/// Header of a displacement frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmFrameHeader")]
pub struct ShmFrameHeader {
    pub tick: u64,
    pub sim_time_s: f64,
    /// Wall-clock ns since the Unix epoch when the step ended.
    pub step_end_unix_ns: u64,
    pub commands_applied: u64,
    /// 0 disabled, 1 enabled, 2 paused, 3 fault.
    pub state: u32,
    pub node_count: u32,
}

/// One node's displacement (m).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmDisplacement")]
pub struct ShmDisplacement {
    pub u: [f32; 3],
}

/// A tick's contact sample (see `messages::ContactSample`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmContact")]
pub struct ShmContact {
    pub tick: u64,
    pub sim_time_s: f64,
    pub force_n: [f64; 3],
    pub torque_nm: [f64; 3],
    pub point_m: [f64; 3],
    pub normal: [f64; 3],
    pub depth_m: f64,
    pub stiffness_n_per_m: [f64; 9],
    /// The tool position the sample was computed at.
    pub tool_position_m: [f64; 3],
    /// Wall-clock end of the step (ns since the Unix epoch).
    pub step_end_unix_ns: u64,
    pub in_contact: u32,
    /// The server's state (`ServerState as u32`); in fault the force is
    /// zero and a haptic loop renders zero.
    pub state: u32,
}

/// Error estimates queued per subscriber (seconds of them at tens a
/// second).
pub const ERROR_ESTIMATE_QUEUE_DEPTH: usize = 64;

/// A reduced model's latest check (see `messages::ErrorEstimateReading`):
/// the force fields are NaN when neither model touches (`touching` 0).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmErrorEstimate")]
pub struct ShmErrorEstimate {
    pub tick: u64,
    pub sim_time_s: f64,
    pub displacement_m: f64,
    pub displacement_relative: f64,
    pub force_n: f64,
    pub force_relative: f64,
    pub fine_force_n: f64,
    pub took_s: f64,
    /// `EstimateState as u32`.
    pub state: u32,
    pub touching: u32,
}

impl From<&crate::messages::ErrorEstimateReading> for ShmErrorEstimate {
    fn from(e: &crate::messages::ErrorEstimateReading) -> Self {
        let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
        ShmErrorEstimate {
            tick: e.tick,
            sim_time_s: e.sim_time_s,
            displacement_m: e.displacement_m,
            displacement_relative: e.displacement_relative,
            force_n: nan(e.force_n),
            force_relative: nan(e.force_relative),
            fine_force_n: nan(e.fine_force_n),
            took_s: e.took_s,
            state: e.state as u32,
            touching: e.force_n.is_some() as u32,
        }
    }
}

impl From<&ShmErrorEstimate> for crate::messages::ErrorEstimateReading {
    fn from(e: &ShmErrorEstimate) -> Self {
        let some = |v: f64| (e.touching != 0).then_some(v);
        crate::messages::ErrorEstimateReading {
            state: crate::messages::EstimateState::from_u32(e.state),
            tick: e.tick,
            sim_time_s: e.sim_time_s,
            displacement_m: e.displacement_m,
            displacement_relative: e.displacement_relative,
            force_n: some(e.force_n),
            force_relative: some(e.force_relative),
            fine_force_n: some(e.fine_force_n),
            took_s: e.took_s,
        }
    }
}

/// One instrument's reading (see `messages::InstrumentReading`).
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmInstrumentReading")]
pub struct ShmInstrumentReading {
    pub position: [f64; 2],
    pub velocity: [f64; 2],
    pub effort: [f64; 2],
    pub tip_m: [f64; 3],
    pub tip_direction: [f64; 3],
    pub tip_force_n: [f64; 3],
    pub contacts: u32,
    pub perforation: u32,
}

/// A tick's instruments (see `messages::JointSample`): the first `count`
/// readings are used.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmJoints")]
pub struct ShmJoints {
    pub tick: u64,
    pub sim_time_s: f64,
    pub step_end_unix_ns: u64,
    /// `ServerState as u32`; in fault every effort is zero.
    pub state: u32,
    pub count: u32,
    pub readings: [ShmInstrumentReading; SHM_MAX_INSTRUMENTS],
}

impl From<&crate::messages::JointSample> for ShmJoints {
    /// The first [`SHM_MAX_INSTRUMENTS`] instruments.
    fn from(j: &crate::messages::JointSample) -> Self {
        let mut out = ShmJoints {
            tick: j.tick,
            sim_time_s: j.sim_time_s,
            step_end_unix_ns: j.step_end_unix_ns,
            state: j.state as u32,
            count: j.instruments.len().min(SHM_MAX_INSTRUMENTS) as u32,
            readings: Default::default(),
        };
        for (o, r) in out.readings.iter_mut().zip(&j.instruments) {
            *o = ShmInstrumentReading::from(r);
        }
        out
    }
}

impl From<&crate::messages::InstrumentReading> for ShmInstrumentReading {
    fn from(r: &crate::messages::InstrumentReading) -> Self {
        ShmInstrumentReading {
            position: r.position,
            velocity: r.velocity,
            effort: r.effort,
            tip_m: r.tip_m,
            tip_direction: r.tip_direction,
            tip_force_n: r.tip_force_n,
            contacts: r.contacts,
            perforation: r.perforation as u32,
        }
    }
}

impl From<&ShmInstrumentReading> for crate::messages::InstrumentReading {
    fn from(r: &ShmInstrumentReading) -> Self {
        crate::messages::InstrumentReading {
            position: r.position,
            velocity: r.velocity,
            effort: r.effort,
            tip_m: r.tip_m,
            tip_direction: r.tip_direction,
            tip_force_n: r.tip_force_n,
            contacts: r.contacts,
            perforation: r.perforation != 0,
        }
    }
}

impl From<&ShmJoints> for crate::messages::JointSample {
    fn from(j: &ShmJoints) -> Self {
        let count = (j.count as usize).min(SHM_MAX_INSTRUMENTS);
        crate::messages::JointSample {
            tick: j.tick,
            sim_time_s: j.sim_time_s,
            step_end_unix_ns: j.step_end_unix_ns,
            state: crate::messages::ServerState::from_u32(j.state),
            instruments: j.readings[..count]
                .iter()
                .map(crate::messages::InstrumentReading::from)
                .collect(),
        }
    }
}

/// Command kinds of [`ShmCommand::kind`].
pub mod kind {
    pub const SERVO_CP: u32 = 1;
    pub const SERVO_CF: u32 = 2;
    pub const CLEAR_FORCES: u32 = 3;
    pub const PAUSE: u32 = 4;
    pub const RESUME: u32 = 5;
    pub const RESET: u32 = 6;
    /// `force_n` at the surface point nearest to `position_m`.
    pub const SERVO_CF_AT: u32 = 7;
    /// Instrument `node_count`'s joints: insertion `position_m[0]` (m),
    /// rotation `position_m[1]` (rad).
    pub const SERVO_JP: u32 = 8;
    /// Instrument `node_count`'s joint rates: `position_m[0]` (m/s),
    /// `position_m[1]` (rad/s).
    pub const SERVO_JV: u32 = 9;
}

/// A command into the server; which fields matter depends on `kind`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("vesselsim::ShmCommand")]
pub struct ShmCommand {
    /// The master's `Welcome::shm_key`; without it the command is refused.
    pub key: u64,
    pub kind: u32,
    /// `servo_cf`: how many of `nodes` are used; `servo_jp`, `servo_jv`:
    /// the instrument's index.
    pub node_count: u32,
    pub seq: u64,
    pub client_time_s: f64,
    pub position_m: [f64; 3],
    /// `[w, x, y, z]`.
    pub orientation: [f64; 4],
    pub force_n: [f64; 3],
    pub nodes: [u32; SHM_MAX_FORCE_NODES],
}

impl Default for ShmCommand {
    fn default() -> Self {
        ShmCommand {
            key: 0,
            kind: 0,
            node_count: 0,
            seq: 0,
            client_time_s: 0.0,
            position_m: [0.0; 3],
            orientation: [1.0, 0.0, 0.0, 0.0],
            force_n: [0.0; 3],
            nodes: [0; SHM_MAX_FORCE_NODES],
        }
    }
}

impl From<&crate::messages::ContactSample> for ShmContact {
    fn from(c: &crate::messages::ContactSample) -> Self {
        ShmContact {
            tick: c.tick,
            sim_time_s: c.sim_time_s,
            force_n: c.force_n,
            torque_nm: c.torque_nm,
            point_m: c.point_m,
            normal: c.normal,
            depth_m: c.depth_m,
            stiffness_n_per_m: c.stiffness_n_per_m,
            tool_position_m: c.tool_position_m,
            step_end_unix_ns: c.step_end_unix_ns,
            in_contact: c.in_contact as u32,
            state: c.state as u32,
        }
    }
}

impl From<&ShmContact> for crate::messages::ContactSample {
    fn from(c: &ShmContact) -> Self {
        crate::messages::ContactSample {
            tick: c.tick,
            sim_time_s: c.sim_time_s,
            force_n: c.force_n,
            torque_nm: c.torque_nm,
            point_m: c.point_m,
            normal: c.normal,
            depth_m: c.depth_m,
            in_contact: c.in_contact != 0,
            stiffness_n_per_m: c.stiffness_n_per_m,
            tool_position_m: c.tool_position_m,
            step_end_unix_ns: c.step_end_unix_ns,
            state: crate::messages::ServerState::from_u32(c.state),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::ContactSample;

    #[test]
    fn contact_samples_cross_between_the_transports_unchanged() {
        let c = ContactSample {
            tick: 7,
            sim_time_s: 0.007,
            force_n: [-0.1, 0.02, 0.0],
            torque_nm: [0.0, 1e-4, 0.0],
            point_m: [0.003, 0.0, 0.015],
            normal: [-1.0, 0.0, 0.0],
            depth_m: 1e-5,
            in_contact: true,
            stiffness_n_per_m: [-200.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0],
            tool_position_m: [0.0023, 0.0, 0.015],
            step_end_unix_ns: 123,
            state: crate::messages::ServerState::Enabled,
        };
        assert_eq!(ContactSample::from(&ShmContact::from(&c)), c);
        let off = ContactSample {
            in_contact: false,
            ..c
        };
        assert_eq!(ShmContact::from(&off).in_contact, 0);
        let fault = ContactSample {
            state: crate::messages::ServerState::Fault,
            ..c
        };
        assert_eq!(ContactSample::from(&ShmContact::from(&fault)), fault);
    }

    #[test]
    fn error_estimates_cross_between_the_transports_unchanged() {
        use crate::messages::{ErrorEstimateReading, EstimateState};
        let touching = ErrorEstimateReading {
            state: EstimateState::Ready,
            tick: 2000,
            sim_time_s: 2.0,
            displacement_m: 6e-5,
            displacement_relative: 0.2,
            force_n: Some(4e-4),
            force_relative: Some(0.05),
            fine_force_n: Some(7.7e-3),
            took_s: 0.05,
        };
        assert_eq!(
            ErrorEstimateReading::from(&ShmErrorEstimate::from(&touching)),
            touching
        );
        // Out of contact the force fields are NaN on shared memory and
        // none again on the way back, never a force of zero.
        let free = ErrorEstimateReading {
            force_n: None,
            force_relative: None,
            fine_force_n: None,
            ..touching
        };
        let shm = ShmErrorEstimate::from(&free);
        assert!(shm.force_n.is_nan() && shm.touching == 0);
        assert_eq!(ErrorEstimateReading::from(&shm), free);
        for state in [
            EstimateState::None,
            EstimateState::Pending,
            EstimateState::Failed,
        ] {
            let e = ErrorEstimateReading { state, ..free };
            assert_eq!(
                ErrorEstimateReading::from(&ShmErrorEstimate::from(&e)).state,
                state
            );
        }
    }

    #[test]
    fn joint_samples_cross_between_the_transports_unchanged() {
        use crate::messages::{InstrumentReading, JointSample, ServerState};
        let r = InstrumentReading {
            position: [0.03, -1.5],
            velocity: [0.2, 6.0],
            effort: [0.12, -3e-4],
            tip_m: [0.001, -0.03, 0.002],
            tip_direction: [0.0, -1.0, 0.0],
            tip_force_n: [0.0, 0.05, 0.01],
            contacts: 3,
            perforation: true,
        };
        let j = JointSample {
            tick: 9,
            sim_time_s: 0.009,
            step_end_unix_ns: 5,
            state: ServerState::Enabled,
            instruments: vec![r, InstrumentReading::default()],
        };
        assert_eq!(JointSample::from(&ShmJoints::from(&j)), j);
        // More than the payload holds: the first ones, no overrun.
        let many = JointSample {
            instruments: vec![r; SHM_MAX_INSTRUMENTS + 2],
            ..j
        };
        assert_eq!(
            JointSample::from(&ShmJoints::from(&many)).instruments.len(),
            SHM_MAX_INSTRUMENTS
        );
    }
}

#[cfg(test)]
mod command_service_tests {
    use super::*;

    #[test]
    fn each_key_names_its_own_service_and_the_name_does_not_show_the_key() {
        let n = ServiceNames::new("lab");
        let key = 0x0123_4567_89ab_cdef_u64;
        let a = n.commands_of(key);
        assert!(
            a.starts_with("vesselsim/lab/commands/") && a.len() == 23 + 16,
            "{a}"
        );
        assert_eq!(a, n.commands_of(key), "the same key, the same name");
        assert_ne!(a, n.commands_of(key ^ 1));
        for shown in [
            format!("{key:016x}"),
            format!("{:016x}", key.swap_bytes()),
            key.to_string(),
        ] {
            assert!(!a.contains(&shown), "{a} shows the key");
        }
    }
}
