//! The byte layout of every fixed-size frame the transports carry, as
//! data: field by field, type, count and unit. It is the one description:
//! its tests hold the `#[repr(C)]` shared-memory types, the Zenoh
//! payloads' and the browser frame's encoders to it, and
//! `proto/PROTOCOL.md`'s *Byte layouts* section is generated from it
//! (`proto/tests/protocol_doc.rs` fails until the two agree). All of it is
//! little endian. The TCP messages are bincode's encoding of the serde
//! types in [`crate::messages`] (framed by [`crate::codec`]) and ROS 2's
//! `WrenchStamped` is CDR's of [`crate::bridge::WrenchStamped`]: their
//! layouts are their serializers'.

/// A field's scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    U32,
    U64,
    F32,
    F64,
    /// Four ASCII bytes (a magic).
    Magic4,
}

impl Scalar {
    pub const fn bytes(self) -> usize {
        match self {
            Scalar::U32 | Scalar::F32 | Scalar::Magic4 => 4,
            Scalar::U64 | Scalar::F64 => 8,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Scalar::U32 => "u32",
            Scalar::U64 => "u64",
            Scalar::F32 => "f32",
            Scalar::F64 => "f64",
            Scalar::Magic4 => "4 bytes",
        }
    }
}

/// One field: `count` scalars of one type.
#[derive(Debug, Clone, Copy)]
pub struct Field {
    pub name: &'static str,
    pub scalar: Scalar,
    pub count: usize,
    /// What it means, with its unit.
    pub meaning: &'static str,
}

const fn f(name: &'static str, scalar: Scalar, count: usize, meaning: &'static str) -> Field {
    Field {
        name,
        scalar,
        count,
        meaning,
    }
}

/// A frame's fixed part, and what follows it (if anything).
#[derive(Debug, Clone, Copy)]
pub struct Layout {
    pub name: &'static str,
    /// Where it travels.
    pub carried_by: &'static str,
    pub fields: &'static [Field],
    /// What follows the fixed part, per element.
    pub then: Option<&'static str>,
}

impl Layout {
    /// Bytes of the fixed part.
    pub const fn size(&self) -> usize {
        let mut n = 0;
        let mut k = 0;
        while k < self.fields.len() {
            n += self.fields[k].scalar.bytes() * self.fields[k].count;
            k += 1;
        }
        n
    }

    /// The byte offset of field `name`.
    pub fn offset(&self, name: &str) -> Option<usize> {
        let mut at = 0;
        for f in self.fields {
            if f.name == name {
                return Some(at);
            }
            at += f.scalar.bytes() * f.count;
        }
        None
    }

    /// The layout as a Markdown table (PROTOCOL.md's form).
    pub fn markdown(&self) -> String {
        let mut s = format!(
            "### {} ({} bytes)\n\n{}.\n\n| offset | type | field | meaning |\n|---:|---|---|---|\n",
            self.name,
            self.size(),
            self.carried_by
        );
        let mut at = 0;
        for f in self.fields {
            let ty = match f.count {
                1 => f.scalar.name().to_string(),
                n => format!("{}×{n}", f.scalar.name()),
            };
            s += &format!("| {at} | {ty} | `{}` | {} |\n", f.name, f.meaning);
            at += f.scalar.bytes() * f.count;
        }
        if let Some(then) = self.then {
            s += &format!("\nThen {then}.\n");
        }
        s
    }
}

use Scalar::*;

const STATE: &str = "0 disabled, 1 enabled, 2 paused, 3 fault";

/// [`crate::shm::ShmFrameHeader`]: the shared-memory frame's user header,
/// and the head of the Zenoh `displacements` payload.
pub const FRAME_HEADER: Layout = Layout {
    name: "Displacement frame header",
    carried_by: "Shared memory `displacements` (the user header of `ShmFrameHeader`, the payload a slice of `ShmDisplacement`), and the head of the Zenoh `displacements` payload",
    fields: &[
        f("tick", U64, 1, "the tick that computed it"),
        f("sim_time_s", F64, 1, "simulated time (s)"),
        f("step_end_unix_ns", U64, 1, "when the step ended (ns since the Unix epoch)"),
        f("commands_applied", U64, 1, "commands applied since start"),
        f("state", U32, 1, STATE),
        f("node_count", U32, 1, "nodes *n* in the frame"),
    ],
    then: Some("*n* × f32×3: each node's displacement (m), in node order (`ShmDisplacement { u }`)"),
};

/// [`crate::shm::ShmContact`]: the contact sample on shared memory and Zenoh.
pub const CONTACT: Layout = Layout {
    name: "Contact sample",
    carried_by: "Shared memory `contact` (`ShmContact`) and the Zenoh `contact` payload",
    fields: &[
        f("tick", U64, 1, "the tick that computed it"),
        f("sim_time_s", F64, 1, "simulated time (s)"),
        f("force_n", F64, 3, "force on the tool (N; zero in fault)"),
        f(
            "torque_nm",
            F64,
            3,
            "torque on the tool (N·m; zero in fault)",
        ),
        f("point_m", F64, 3, "contact point (m)"),
        f("normal", F64, 3, "contact normal (unit)"),
        f("depth_m", F64, 1, "penetration depth (m)"),
        f(
            "stiffness_n_per_m",
            F64,
            9,
            "contact stiffness dF/dx, row-major (N/m; zero in fault)",
        ),
        f("tool_position_m", F64, 3, "the tool's position (m)"),
        f(
            "step_end_unix_ns",
            U64,
            1,
            "when the step ended (ns since the Unix epoch)",
        ),
        f("in_contact", U32, 1, "1 when the tool touches the wall"),
        f("state", U32, 1, STATE),
    ],
    then: None,
};

/// [`crate::shm::ShmCommand`]: a master's command on its shared-memory
/// command service.
pub const COMMAND: Layout = Layout {
    name: "Shared-memory command",
    carried_by: "Shared memory `commands/<tag>` (`ShmCommand`), one service per master lease",
    fields: &[
        f("key", U64, 1, "the master's `Welcome.shm_key`"),
        f("kind", U32, 1, "1 servo_cp, 2 servo_cf, 3 clear_forces, 4 pause, 5 resume, 6 reset, 7 servo_cf at a surface point"),
        f("node_count", U32, 1, "nodes used in `nodes` (at most 64)"),
        f("seq", U64, 1, "the master's sequence number"),
        f("client_time_s", F64, 1, "the master's clock (s)"),
        f("position_m", F64, 3, "tool position, or the surface point of kind 7 (m)"),
        f("orientation", F64, 4, "tool orientation, unit quaternion `[w, x, y, z]`"),
        f("force_n", F64, 3, "force on the nodes (N)"),
        f("nodes", U32, 64, "the nodes a force acts on"),
    ],
    then: None,
};

/// The browser viewer's binary frame ([`crate::browser`]).
pub const BROWSER_FRAME: Layout = Layout {
    name: "Browser display frame",
    carried_by: "The viewer's WebSocket, a binary message per display frame (`serve --http`)",
    fields: &[
        f("magic", Magic4, 1, "`VSF1`"),
        f("vertex_count", U32, 1, "drawn vertices *n*"),
        f("tick", U64, 1, "the tick shown"),
        f("sim_time_s", F64, 1, "simulated time (s)"),
        f("state", U32, 1, STATE),
        f(
            "flags",
            U32,
            1,
            "bit 0: a tool pose; bit 1: statistics; bits 2–3: the error estimate's state (0 none, 1 pending, 2 ready, 3 failed)",
        ),
        f("force_n", F64, 3, "force on the tool (N; zero in fault)"),
        f("tool_position_m", F64, 3, "the tool's position (m)"),
        f(
            "tool_orientation",
            F64,
            4,
            "the tool's orientation `[w, x, y, z]`",
        ),
        f(
            "step_p50_us",
            F64,
            1,
            "step time, median of the last second (µs)",
        ),
        f(
            "step_p99_us",
            F64,
            1,
            "step time, 99th percentile of the last second (µs)",
        ),
        f("overruns", F64, 1, "ticks past their deadline since start"),
        f(
            "step_end_unix_ms",
            F64,
            1,
            "when the step ended (ms since the Unix epoch)",
        ),
        f(
            "error_force_n",
            F64,
            1,
            "the error estimate's felt force error, reduced minus fine (N); NaN unless ready and touching",
        ),
        f(
            "error_force_relative",
            F64,
            1,
            "that over the larger of the two forces; NaN likewise",
        ),
        f(
            "error_displacement_m",
            F64,
            1,
            "the error estimate's largest displacement error on the shown nodes (m); NaN unless ready",
        ),
    ],
    then: Some("*n* × f32×3: each drawn vertex's position (m)"),
};

/// [`crate::shm::ShmJoints`]'s head: the instruments' tick on shared
/// memory, and the head of the Zenoh `joints` payload.
pub const JOINTS_HEADER: Layout = Layout {
    name: "Joint sample header",
    carried_by: "Shared memory `joints` (the head of `ShmJoints`, then `SHM_MAX_INSTRUMENTS` readings of which the first `count` are used), and the head of the Zenoh `joints` payload (then exactly `count` readings)",
    fields: &[
        f("tick", U64, 1, "the tick that computed it"),
        f("sim_time_s", F64, 1, "simulated time (s)"),
        f("step_end_unix_ns", U64, 1, "when the step ended (ns since the Unix epoch)"),
        f("state", U32, 1, STATE),
        f("count", U32, 1, "instruments *n*, in the scene description's order"),
    ],
    then: Some("*n* instrument readings"),
};

/// [`crate::shm::ShmInstrumentReading`]: one instrument's measured_js and
/// measured_jf, and its tip.
pub const INSTRUMENT_READING: Layout = Layout {
    name: "Instrument reading",
    carried_by: "Each of a joint sample's readings (`ShmInstrumentReading`)",
    fields: &[
        f("position", F64, 2, "measured_js: insertion past the entry (m), rotation (rad)"),
        f("velocity", F64, 2, "their rates over the tick (m/s, rad/s)"),
        f("effort", F64, 2, "measured_jf: the drive's axial force (N, > 0 pushing in) and torque about the axis (N·m); zero in fault"),
        f("tip_m", F64, 3, "the tip's position (m)"),
        f("tip_direction", F64, 3, "the unit tangent at the tip"),
        f("tip_force_n", F64, 3, "the wall's force on the tip (N; zero in fault)"),
        f("contacts", U32, 1, "nodes touching the wall"),
        f("perforation", U32, 1, "1 when the tip force is above the scene's `perforation_force_n`"),
    ],
    then: None,
};

/// [`crate::shm::ShmErrorEstimate`]: a reduced model's latest check
/// against its fine model (`messages::ErrorEstimateReading`).
pub const ERROR_ESTIMATE: Layout = Layout {
    name: "Error estimate",
    carried_by: "Shared memory `error_estimate` (`ShmErrorEstimate`), sent after each check",
    fields: &[
        f("tick", U64, 1, "the tick whose state was checked"),
        f("sim_time_s", F64, 1, "its simulated time (s)"),
        f("displacement_m", F64, 1, "largest distance of a shown node from the fine model's answer (m)"),
        f("displacement_relative", F64, 1, "that over the larger of the fine answer's largest displacement and itself"),
        f("force_n", F64, 1, "felt force along the contact normal, reduced minus fine (N); NaN when neither touches"),
        f("force_relative", F64, 1, "its size over the larger of the two forces; NaN when neither touches"),
        f("fine_force_n", F64, 1, "the fine model's force along that normal (N); NaN when neither touches"),
        f("took_s", F64, 1, "wall seconds the check took"),
        f("state", U32, 1, "0 none (the model approximates nothing finer, or checks are off), 1 pending, 2 ready, 3 failed (the figures are not an estimate)"),
        f("touching", U32, 1, "1 when the force fields hold figures"),
    ],
    then: None,
};

/// Every layout, in PROTOCOL.md's order.
pub const LAYOUTS: [&Layout; 7] = [
    &FRAME_HEADER,
    &CONTACT,
    &COMMAND,
    &JOINTS_HEADER,
    &INSTRUMENT_READING,
    &ERROR_ESTIMATE,
    &BROWSER_FRAME,
];

/// PROTOCOL.md's *Byte layouts* section, as generated.
pub fn protocol_section() -> String {
    let mut s = String::from(
        "## Byte layouts\n\n<!-- Generated from proto/src/layout.rs; proto/tests/protocol_doc.rs checks it. -->\n\nEvery fixed-size frame, little endian, with no padding.\n\n",
    );
    for l in LAYOUTS {
        s += &l.markdown();
        s += "\n";
    }
    s
}

/// `b`'s value at `layout`'s field `name` (element `k`), as f64.
#[cfg(test)]
pub(crate) fn field_value(layout: &Layout, b: &[u8], name: &str, k: usize) -> f64 {
    let field = layout.fields.iter().find(|f| f.name == name).unwrap();
    let o = layout.offset(name).unwrap() + k * field.scalar.bytes();
    let w4: [u8; 4] = b[o..o + 4].try_into().unwrap();
    let w8 = || -> [u8; 8] { b[o..o + 8].try_into().unwrap() };
    match field.scalar {
        U32 | Magic4 => u32::from_le_bytes(w4) as f64,
        U64 => u64::from_le_bytes(w8()) as f64,
        F32 => f32::from_le_bytes(w4) as f64,
        F64 => f64::from_le_bytes(w8()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shm::{
        ShmCommand, ShmContact, ShmDisplacement, ShmErrorEstimate, ShmFrameHeader,
        ShmInstrumentReading, ShmJoints, SHM_MAX_INSTRUMENTS,
    };
    use std::mem::{offset_of, size_of};

    /// Each named field of a `#[repr(C)]` type sits where the layout says,
    /// and the type is exactly the layout's size.
    macro_rules! same_layout {
        ($ty:ty, $layout:expr, $($field:ident),+) => {{
            assert_eq!(size_of::<$ty>(), $layout.size(), stringify!($ty));
            let named = [$(stringify!($field)),+];
            assert_eq!(named.len(), $layout.fields.len(), "{}: every field named", stringify!($ty));
            $(assert_eq!(
                Some(offset_of!($ty, $field)),
                $layout.offset(stringify!($field)),
                "{}.{}", stringify!($ty), stringify!($field)
            );)+
        }};
    }

    #[test]
    fn the_shared_memory_types_are_laid_out_as_described() {
        same_layout!(
            ShmFrameHeader,
            FRAME_HEADER,
            tick,
            sim_time_s,
            step_end_unix_ns,
            commands_applied,
            state,
            node_count
        );
        assert_eq!(size_of::<ShmDisplacement>(), 12);
        same_layout!(
            ShmContact,
            CONTACT,
            tick,
            sim_time_s,
            force_n,
            torque_nm,
            point_m,
            normal,
            depth_m,
            stiffness_n_per_m,
            tool_position_m,
            step_end_unix_ns,
            in_contact,
            state
        );
        same_layout!(
            ShmCommand,
            COMMAND,
            key,
            kind,
            node_count,
            seq,
            client_time_s,
            position_m,
            orientation,
            force_n,
            nodes
        );
        same_layout!(
            ShmInstrumentReading,
            INSTRUMENT_READING,
            position,
            velocity,
            effort,
            tip_m,
            tip_direction,
            tip_force_n,
            contacts,
            perforation
        );
        same_layout!(
            ShmErrorEstimate,
            ERROR_ESTIMATE,
            tick,
            sim_time_s,
            displacement_m,
            displacement_relative,
            force_n,
            force_relative,
            fine_force_n,
            took_s,
            state,
            touching
        );
        // ShmJoints is the header, then a fixed array of readings.
        for name in ["tick", "sim_time_s", "step_end_unix_ns", "state", "count"] {
            let at = match name {
                "tick" => offset_of!(ShmJoints, tick),
                "sim_time_s" => offset_of!(ShmJoints, sim_time_s),
                "step_end_unix_ns" => offset_of!(ShmJoints, step_end_unix_ns),
                "state" => offset_of!(ShmJoints, state),
                _ => offset_of!(ShmJoints, count),
            };
            assert_eq!(Some(at), JOINTS_HEADER.offset(name), "ShmJoints.{name}");
        }
        assert_eq!(offset_of!(ShmJoints, readings), JOINTS_HEADER.size());
        assert_eq!(
            size_of::<ShmJoints>(),
            JOINTS_HEADER.size() + SHM_MAX_INSTRUMENTS * INSTRUMENT_READING.size()
        );
    }

    #[test]
    fn the_zenoh_encoders_put_every_field_where_the_layout_says() {
        let c = ShmContact {
            tick: 11,
            sim_time_s: 0.5,
            force_n: [1.0, 2.0, 3.0],
            torque_nm: [4.0, 5.0, 6.0],
            point_m: [7.0, 8.0, 9.0],
            normal: [0.0, 0.0, 1.0],
            depth_m: 1e-4,
            stiffness_n_per_m: [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0, 17.0, 18.0],
            tool_position_m: [19.0, 20.0, 21.0],
            step_end_unix_ns: 22,
            in_contact: 1,
            state: 3,
        };
        let b = crate::bridge::encode_contact(&c);
        assert_eq!(b.len(), CONTACT.size());
        assert_eq!(field_value(&CONTACT, &b, "tick", 0), 11.0);
        assert_eq!(field_value(&CONTACT, &b, "torque_nm", 2), 6.0);
        assert_eq!(field_value(&CONTACT, &b, "depth_m", 0), 1e-4);
        assert_eq!(field_value(&CONTACT, &b, "stiffness_n_per_m", 8), 18.0);
        assert_eq!(field_value(&CONTACT, &b, "tool_position_m", 0), 19.0);
        assert_eq!(field_value(&CONTACT, &b, "step_end_unix_ns", 0), 22.0);
        assert_eq!(field_value(&CONTACT, &b, "state", 0), 3.0);
        let h = ShmFrameHeader {
            tick: 5,
            sim_time_s: 0.25,
            step_end_unix_ns: 6,
            commands_applied: 7,
            state: 2,
            node_count: 2,
        };
        let b = crate::bridge::encode_displacements(&h, &[[1.0, 2.0, 3.0], [4.0, 5.0, 6.5]]);
        assert_eq!(b.len(), FRAME_HEADER.size() + 2 * 12);
        assert_eq!(field_value(&FRAME_HEADER, &b, "commands_applied", 0), 7.0);
        assert_eq!(field_value(&FRAME_HEADER, &b, "state", 0), 2.0);
        assert_eq!(field_value(&FRAME_HEADER, &b, "node_count", 0), 2.0);
        let last = f32::from_le_bytes(b[b.len() - 4..].try_into().unwrap());
        assert_eq!(last, 6.5);
        let j = crate::messages::JointSample {
            tick: 8,
            sim_time_s: 0.125,
            step_end_unix_ns: 9,
            state: crate::messages::ServerState::Paused,
            instruments: vec![crate::messages::InstrumentReading {
                position: [0.02, 1.5],
                effort: [0.3, -2e-4],
                tip_force_n: [0.0, 0.0, -0.4],
                contacts: 12,
                perforation: true,
                ..Default::default()
            }],
        };
        let b = crate::bridge::encode_joints(&j);
        assert_eq!(field_value(&JOINTS_HEADER, &b, "state", 0), 2.0);
        assert_eq!(field_value(&JOINTS_HEADER, &b, "count", 0), 1.0);
        let r = &b[JOINTS_HEADER.size()..];
        assert_eq!(r.len(), INSTRUMENT_READING.size());
        assert_eq!(field_value(&INSTRUMENT_READING, r, "position", 1), 1.5);
        assert_eq!(field_value(&INSTRUMENT_READING, r, "effort", 1), -2e-4);
        assert_eq!(field_value(&INSTRUMENT_READING, r, "tip_force_n", 2), -0.4);
        assert_eq!(field_value(&INSTRUMENT_READING, r, "contacts", 0), 12.0);
        assert_eq!(field_value(&INSTRUMENT_READING, r, "perforation", 0), 1.0);
    }

    #[test]
    fn the_markdown_names_each_field_at_its_offset() {
        let md = CONTACT.markdown();
        assert!(md.contains("### Contact sample (232 bytes)"), "{md}");
        assert!(md.contains("| 216 | u64 | `step_end_unix_ns` |"), "{md}");
        assert!(md.contains("| 16 | f64×3 | `force_n` |"), "{md}");
    }
}
