//! The Zenoh bridge's key space and payloads (`vesseld serve --zenoh`):
//! what a client on another host, in any language with a Zenoh binding,
//! reads and sends. Binary streams carry the shared-memory payloads' own
//! layouts ([`crate::shm`]), written little-endian field by field so that
//! they read the same on every host; JSON carries what a person or a
//! script writes by hand.
//!
//! Under `vesselsim/<instance>/`:
//!
//! | key | kind | payload |
//! |-----|------|---------|
//! | `displacements` | put, `zenoh_frame_hz` a second | [`DISPLACEMENT_HEADER_BYTES`]-byte header ([`ShmFrameHeader`]) then `node_count` × 3 f32 (m), node order |
//! | `contact` | put, every tick | [`CONTACT_BYTES`] bytes, [`ShmContact`] field order |
//! | `state` | put on each change; also a queryable | JSON `{"state", "tick", "sim_time_s", "reason"}` |
//! | `scene` | queryable | JSON scene description (rest positions, surface, tool, rates) |
//! | `claim` | queryable | asks for the tool: JSON `{"name", "token"}` → `{"client", "secret", "liveliness", "grace_s"}` or an error reply |
//! | `command` | subscribed by the server | JSON `{"client", "seq", "command": {"type": …}}`, attachment: HMAC-SHA256 of the payload under the secret, hex |
//! | `refusals` | put | JSON `{"client", "seq", "code", "message"}` for every command refused |
//! | `master/<client>/<nonce>` | liveliness token, declared by the master (the claim's answer names it) | while it lives, the master holds the tool |
//! | `server` | liveliness token, declared by the server | the server is up |
//! | `joints` | put, every tick, in scenes with instruments | [`JOINTS_HEADER_BYTES`]-byte header then `count` × [`INSTRUMENT_READING_BYTES`]-byte readings ([`crate::layout::JOINTS_HEADER`], [`crate::layout::INSTRUMENT_READING`]): each instrument's measured_js, measured_jf and tip |
//! | `error_estimate` | put once a second, with the step statistics | JSON: `messages::ErrorEstimateReading` (`state` `none`, `pending`, `ready` or `failed`; figures as on TCP, the force ones `null` when neither model touches) |
//! | `wrench` | put, every tick | the contact force and torque as ROS 2's `geometry_msgs/msg/WrenchStamped`, CDR: what a ROS 2 node subscribed to `/vesselsim/<instance>/wrench` reads through zenoh's ROS 2 bridge (`zenoh-bridge-ros2dds`) |

use crate::messages::{InstrumentReading, JointSample, ServerState};
use crate::shm::{ShmContact, ShmFrameHeader};

/// The key expressions of one instance.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BridgeKeys {
    pub prefix: String,
    pub displacements: String,
    pub contact: String,
    pub state: String,
    pub scene: String,
    pub claim: String,
    pub command: String,
    pub refusals: String,
    /// The masters' liveliness tokens are `master/<client id>/<nonce>`.
    pub masters: String,
    pub server: String,
    pub wrench: String,
    pub joints: String,
    pub error_estimate: String,
}

impl BridgeKeys {
    pub fn new(instance: &str) -> BridgeKeys {
        let prefix = format!("vesselsim/{instance}");
        let k = |s: &str| format!("{prefix}/{s}");
        BridgeKeys {
            displacements: k("displacements"),
            contact: k("contact"),
            state: k("state"),
            scene: k("scene"),
            claim: k("claim"),
            command: k("command"),
            refusals: k("refusals"),
            masters: k("master/**"),
            server: k("server"),
            wrench: k("wrench"),
            joints: k("joints"),
            error_estimate: k("error_estimate"),
            prefix,
        }
    }

    /// The liveliness token master `client` declares: the nonce, given in
    /// the claim's answer, keeps a peer that has not seen the token from
    /// declaring one that counts (once declared, every peer that subscribes
    /// to liveliness on `master/**` sees its name).
    pub fn master(&self, client: u64, nonce: u64) -> String {
        format!("{}/master/{client}/{nonce:016x}", self.prefix)
    }

    /// The client whose liveliness token `key` would be, if it is shaped
    /// as one (the caller checks the nonce).
    pub fn master_of(&self, key: &str) -> Option<u64> {
        let (id, nonce) = key
            .strip_prefix(&self.prefix)?
            .strip_prefix("/master/")?
            .split_once('/')?;
        (nonce.len() == 16 && nonce.bytes().all(|b| b.is_ascii_hexdigit()))
            .then(|| id.parse().ok())
            .flatten()
    }
}

/// Schemas named in each binary sample's encoding
/// (`application/octet-stream;<schema>`): a reader checks it before
/// reading the bytes, and a layout change gets a new one.
pub const DISPLACEMENTS_SCHEMA: &str = "vesselsim.displacements.v1";
pub const CONTACT_SCHEMA: &str = "vesselsim.contact.v1";
pub const JOINTS_SCHEMA: &str = "vesselsim.joints.v1";

/// Bytes before the displacements ([`crate::layout::FRAME_HEADER`]).
pub const DISPLACEMENT_HEADER_BYTES: usize = crate::layout::FRAME_HEADER.size();
/// A contact sample ([`crate::layout::CONTACT`]).
pub const CONTACT_BYTES: usize = crate::layout::CONTACT.size();

/// A joint sample's head and each of its readings.
pub const JOINTS_HEADER_BYTES: usize = crate::layout::JOINTS_HEADER.size();
pub const INSTRUMENT_READING_BYTES: usize = crate::layout::INSTRUMENT_READING.size();

/// The ROS 2 type the `wrench` key carries, and the frame its force is in
/// (the scene's own coordinates).
pub const WRENCH_TYPE: &str = "geometry_msgs/msg/WrenchStamped";
pub const WRENCH_FRAME: &str = "world";

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RosTime {
    pub sec: i32,
    pub nanosec: u32,
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RosHeader {
    pub stamp: RosTime,
    pub frame_id: String,
}

/// `geometry_msgs/msg/Wrench`: force (N) then torque (N·m), each a
/// `geometry_msgs/msg/Vector3` (three f64).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RosWrench {
    pub force: [f64; 3],
    pub torque: [f64; 3],
}

/// `geometry_msgs/msg/WrenchStamped`, the `wrench` key's message.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WrenchStamped {
    pub header: RosHeader,
    pub wrench: RosWrench,
}

/// The CDR encapsulation header of a little-endian plain CDR body, as
/// ROS 2's DDS layer writes it before every message.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A `WrenchStamped` in ROS 2's wire form: [`CDR_LE_HEADER`], then the body
/// serialised by `cdr-encoding` (RustDDS's CDR serializer): the stamp
/// (i32 s, u32 ns), the frame id (u32 length with its NUL, the bytes, the
/// NUL), padding to 8 from the body's start, force then torque.
pub fn encode_wrench_stamped(
    stamp_unix_ns: u64,
    frame_id: &str,
    force: [f64; 3],
    torque: [f64; 3],
) -> Vec<u8> {
    let msg = WrenchStamped {
        header: RosHeader {
            stamp: RosTime {
                sec: (stamp_unix_ns / 1_000_000_000).min(i32::MAX as u64) as i32,
                nanosec: (stamp_unix_ns % 1_000_000_000) as u32,
            },
            frame_id: frame_id.to_string(),
        },
        wrench: RosWrench { force, torque },
    };
    let body = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(&msg)
        .expect("a WrenchStamped of numbers and a string always serialises");
    let mut out = CDR_LE_HEADER.to_vec();
    out.extend(body);
    out
}

/// Reads what [`encode_wrench_stamped`] (or a ROS 2 node) wrote.
pub fn decode_wrench_stamped(b: &[u8]) -> Result<WrenchStamped, String> {
    let body = b.strip_prefix(&CDR_LE_HEADER).ok_or_else(|| {
        format!(
            "{:02x?}: expected the little-endian CDR header 00 01 00 00",
            b.get(..4)
        )
    })?;
    cdr_encoding::from_bytes::<WrenchStamped, byteorder::LittleEndian>(body)
        .map(|(m, _)| m)
        .map_err(|e| format!("not a WrenchStamped: {e}"))
}

/// A payload that is not what its key carries.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LayoutError {
    #[error("{what}: {got} bytes; expected {expected}")]
    Length {
        what: &'static str,
        got: usize,
        expected: usize,
    },
}

/// A displacement frame: the header, then every node's `u` (m).
pub fn encode_displacements(h: &ShmFrameHeader, u: &[[f32; 3]]) -> Vec<u8> {
    let mut out = Vec::with_capacity(DISPLACEMENT_HEADER_BYTES + 12 * u.len());
    out.extend(h.tick.to_le_bytes());
    out.extend(h.sim_time_s.to_le_bytes());
    out.extend(h.step_end_unix_ns.to_le_bytes());
    out.extend(h.commands_applied.to_le_bytes());
    out.extend(h.state.to_le_bytes());
    out.extend((u.len() as u32).to_le_bytes());
    for c in u.iter().flatten() {
        out.extend(c.to_le_bytes());
    }
    out
}

/// Reads what [`encode_displacements`] wrote.
pub fn decode_displacements(b: &[u8]) -> Result<(ShmFrameHeader, Vec<[f32; 3]>), LayoutError> {
    if b.len() < DISPLACEMENT_HEADER_BYTES {
        return Err(LayoutError::Length {
            what: "displacement frame header",
            got: b.len(),
            expected: DISPLACEMENT_HEADER_BYTES,
        });
    }
    let mut r = Reader(b);
    let h = ShmFrameHeader {
        tick: r.u64(),
        sim_time_s: r.f64(),
        step_end_unix_ns: r.u64(),
        commands_applied: r.u64(),
        state: r.u32(),
        node_count: r.u32(),
    };
    let expected = DISPLACEMENT_HEADER_BYTES + 12 * h.node_count as usize;
    if b.len() != expected {
        return Err(LayoutError::Length {
            what: "displacement frame",
            got: b.len(),
            expected,
        });
    }
    let u = (0..h.node_count)
        .map(|_| [r.f32(), r.f32(), r.f32()])
        .collect();
    Ok((h, u))
}

/// A contact sample in [`ShmContact`]'s field order.
pub fn encode_contact(c: &ShmContact) -> Vec<u8> {
    let mut out = Vec::with_capacity(CONTACT_BYTES);
    out.extend(c.tick.to_le_bytes());
    out.extend(c.sim_time_s.to_le_bytes());
    let vectors = [
        &c.force_n[..],
        &c.torque_nm,
        &c.point_m,
        &c.normal,
        &[c.depth_m],
        &c.stiffness_n_per_m,
        &c.tool_position_m,
    ];
    for v in vectors.into_iter().flatten() {
        out.extend(v.to_le_bytes());
    }
    out.extend(c.step_end_unix_ns.to_le_bytes());
    out.extend(c.in_contact.to_le_bytes());
    out.extend(c.state.to_le_bytes());
    out
}

/// Reads what [`encode_contact`] wrote.
pub fn decode_contact(b: &[u8]) -> Result<ShmContact, LayoutError> {
    if b.len() != CONTACT_BYTES {
        return Err(LayoutError::Length {
            what: "contact sample",
            got: b.len(),
            expected: CONTACT_BYTES,
        });
    }
    let mut r = Reader(b);
    let (tick, sim_time_s) = (r.u64(), r.f64());
    let mut v = |n: usize| -> Vec<f64> { (0..n).map(|_| r.f64()).collect() };
    let (force, torque, point, normal) = (v(3), v(3), v(3), v(3));
    let depth = v(1)[0];
    let (stiffness, tool) = (v(9), v(3));
    Ok(ShmContact {
        tick,
        sim_time_s,
        force_n: to3(&force),
        torque_nm: to3(&torque),
        point_m: to3(&point),
        normal: to3(&normal),
        depth_m: depth,
        stiffness_n_per_m: std::array::from_fn(|i| stiffness[i]),
        tool_position_m: to3(&tool),
        step_end_unix_ns: r.u64(),
        in_contact: r.u32(),
        state: r.u32(),
    })
}

/// A joint sample: its head, then every instrument's reading (all of
/// them: unlike shared memory's fixed array, a payload has no cap).
pub fn encode_joints(j: &JointSample) -> Vec<u8> {
    let mut out =
        Vec::with_capacity(JOINTS_HEADER_BYTES + INSTRUMENT_READING_BYTES * j.instruments.len());
    out.extend(j.tick.to_le_bytes());
    out.extend(j.sim_time_s.to_le_bytes());
    out.extend(j.step_end_unix_ns.to_le_bytes());
    out.extend((j.state as u32).to_le_bytes());
    out.extend((j.instruments.len() as u32).to_le_bytes());
    for r in &j.instruments {
        let vectors = [
            &r.position[..],
            &r.velocity,
            &r.effort,
            &r.tip_m,
            &r.tip_direction,
            &r.tip_force_n,
        ];
        for v in vectors.into_iter().flatten() {
            out.extend(v.to_le_bytes());
        }
        out.extend(r.contacts.to_le_bytes());
        out.extend(u32::from(r.perforation).to_le_bytes());
    }
    out
}

/// Reads what [`encode_joints`] wrote.
pub fn decode_joints(b: &[u8]) -> Result<JointSample, LayoutError> {
    if b.len() < JOINTS_HEADER_BYTES {
        return Err(LayoutError::Length {
            what: "joint sample header",
            got: b.len(),
            expected: JOINTS_HEADER_BYTES,
        });
    }
    let mut r = Reader(b);
    let (tick, sim_time_s, step_end_unix_ns) = (r.u64(), r.f64(), r.u64());
    let (state, count) = (r.u32(), r.u32() as usize);
    let expected = JOINTS_HEADER_BYTES + INSTRUMENT_READING_BYTES * count;
    if b.len() != expected {
        return Err(LayoutError::Length {
            what: "joint sample",
            got: b.len(),
            expected,
        });
    }
    let instruments = (0..count)
        .map(|_| {
            let mut v = |n: usize| -> Vec<f64> { (0..n).map(|_| r.f64()).collect() };
            let (position, velocity, effort) = (v(2), v(2), v(2));
            let (tip, direction, force) = (v(3), v(3), v(3));
            InstrumentReading {
                position: [position[0], position[1]],
                velocity: [velocity[0], velocity[1]],
                effort: [effort[0], effort[1]],
                tip_m: to3(&tip),
                tip_direction: to3(&direction),
                tip_force_n: to3(&force),
                contacts: r.u32(),
                perforation: r.u32() != 0,
            }
        })
        .collect();
    Ok(JointSample {
        tick,
        sim_time_s,
        step_end_unix_ns,
        state: ServerState::from_u32(state),
        instruments,
    })
}

fn to3(v: &[f64]) -> [f64; 3] {
    [v[0], v[1], v[2]]
}

/// Little-endian fields in order; lengths are checked by the caller.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let (head, rest) = self.0.split_at(N);
        self.0 = rest;
        head.try_into().expect("split at N")
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_reads_back_as_written_and_a_short_one_is_refused() {
        let h = ShmFrameHeader {
            tick: 9,
            sim_time_s: 0.009,
            step_end_unix_ns: 1_700_000_000_000_000_000,
            commands_applied: 4,
            state: 1,
            node_count: 2,
        };
        let u = [[1e-4, -2e-5, 0.0], [f32::MIN_POSITIVE, 3.5, -0.25]];
        let b = encode_displacements(&h, &u);
        assert_eq!(b.len(), DISPLACEMENT_HEADER_BYTES + 24);
        assert_eq!(decode_displacements(&b), Ok((h, u.to_vec())));
        assert!(matches!(
            decode_displacements(&b[..b.len() - 1]),
            Err(LayoutError::Length { expected: 64, .. })
        ));
    }

    #[test]
    fn a_contact_sample_reads_back_field_by_field() {
        let c = ShmContact {
            tick: 3,
            sim_time_s: 0.003,
            force_n: [-0.1, 0.2, 0.3],
            torque_nm: [1e-4, 0.0, -1e-4],
            point_m: [0.003, 0.0, 0.015],
            normal: [-1.0, 0.0, 0.0],
            depth_m: 2e-5,
            stiffness_n_per_m: std::array::from_fn(|i| i as f64 - 4.0),
            tool_position_m: [0.002, 0.0, 0.015],
            step_end_unix_ns: 77,
            in_contact: 1,
            state: 3,
        };
        let b = encode_contact(&c);
        assert_eq!(b.len(), CONTACT_BYTES);
        // The layout is ShmContact's: same size, fields in the same order.
        assert_eq!(CONTACT_BYTES, std::mem::size_of::<ShmContact>());
        assert_eq!(f64::from_le_bytes(b[16..24].try_into().unwrap()), -0.1);
        assert_eq!(decode_contact(&b), Ok(c));
        assert!(decode_contact(&b[1..]).is_err());
    }

    #[test]
    fn a_joint_sample_reads_back_with_every_instrument_and_a_short_one_is_refused() {
        let reading = |k: f64| InstrumentReading {
            position: [0.01 * k, -0.5 * k],
            velocity: [1e-3, 0.2],
            effort: [0.03 * k, -1e-5],
            tip_m: [k, 2.0, 3.0],
            tip_direction: [0.0, 0.0, 1.0],
            tip_force_n: [0.1, -0.2, k],
            contacts: 7 + k as u32,
            perforation: k > 1.0,
        };
        // More instruments than shared memory's array holds: all are sent.
        let n = crate::shm::SHM_MAX_INSTRUMENTS + 1;
        let j = JointSample {
            tick: 12,
            sim_time_s: 0.012,
            step_end_unix_ns: 99,
            state: ServerState::Enabled,
            instruments: (0..n).map(|k| reading(k as f64)).collect(),
        };
        let b = encode_joints(&j);
        assert_eq!(b.len(), JOINTS_HEADER_BYTES + n * INSTRUMENT_READING_BYTES);
        assert_eq!(decode_joints(&b), Ok(j));
        assert!(matches!(
            decode_joints(&b[..b.len() - 4]),
            Err(LayoutError::Length { .. })
        ));
        assert!(decode_joints(&b[..8]).is_err());
    }

    #[test]
    fn a_wrench_is_laid_out_as_ros_2_writes_it() {
        // The bytes rosbags (a ROS 2 CDR implementation we did not write)
        // serialises for stamp 5 s 7 ns, frame "world", force (1, 2, 3),
        // torque (0, 0, -1); server/daemon/tests/it/zenoh.rs reads the live
        // stream back with it too.
        let want = "00010000050000000700000006000000776f726c6400000000000000000000000000f03f0000000000000040000000000000084000000000000000000000000000000000000000000000f0bf";
        let got = encode_wrench_stamped(5_000_000_007, "world", [1.0, 2.0, 3.0], [0.0, 0.0, -1.0]);
        let hex: String = got.iter().map(|b| format!("{b:02x}")).collect();
        assert_eq!(hex, want);
        let back = decode_wrench_stamped(&got).unwrap();
        assert_eq!(back.header.stamp, RosTime { sec: 5, nanosec: 7 });
        assert_eq!(back.header.frame_id, "world");
        assert_eq!(back.wrench.torque, [0.0, 0.0, -1.0]);
        assert!(decode_wrench_stamped(&got[1..]).is_err());
    }

    #[test]
    fn liveliness_keys_name_their_client() {
        let k = BridgeKeys::new("or-2");
        let token = k.master(17, 0xab);
        assert_eq!(token, "vesselsim/or-2/master/17/00000000000000ab");
        assert_eq!(k.master_of(&token), Some(17));
        assert_eq!(
            k.master_of("vesselsim/or-3/master/17/00000000000000ab"),
            None
        );
        assert_eq!(k.master_of("vesselsim/or-2/master/17"), None);
        assert_eq!(
            k.master_of("vesselsim/or-2/master/x/00000000000000ab"),
            None
        );
    }
}
