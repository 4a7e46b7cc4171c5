//! What the browser viewer is sent over its WebSocket: the scene once, as
//! JSON (the drawn surface at rest, its triangles, the tool), then a
//! binary frame per display frame — a fixed little-endian header and the
//! vertices' positions as f32 — followed, in scenes with instruments, by a
//! JSON instruments message (centrelines, joints, efforts), and a JSON
//! state message on each change of the server's state. `page/viewer.js` reads exactly this layout.

use crate::display::{DisplayFrame, DisplaySurface};
use serde_json::json;
use vesselsim_proto::browser::{encode_frame, BrowserFrame};
use vesselsim_proto::messages::{InstrumentDescription, ServerState, ToolDescription};

pub use vesselsim_proto::browser::FRAME_HEADER_BYTES;

/// The scene message: everything that does not change from frame to frame.
pub fn scene_message(
    surface: &DisplaySurface,
    tool: Option<&ToolDescription>,
    instruments: &[InstrumentDescription],
    rate_hz: f64,
    display_hz: f64,
) -> String {
    let rest: Vec<f64> = surface.rest_m.iter().flatten().copied().collect();
    let triangles: Vec<u32> = surface.triangles.iter().flatten().copied().collect();
    json!({
        "type": "scene",
        "units": "m",
        "vertices": surface.rest_m.len(),
        "rest_m": rest,
        "triangles": triangles,
        "visual": surface.visual,
        "tool": tool.map(|t| json!({"shape": t.shape, "radius_m": t.radius_m, "length_m": t.length_m})),
        "instruments": instruments,
        "rate_hz": rate_hz,
        "display_hz": display_hz,
        "frame_header_bytes": FRAME_HEADER_BYTES,
    })
    .to_string()
}

/// The instruments' message, sent with each frame of a scene that has
/// instruments: each one's inserted centreline (m, flat `x y z …`) and
/// radius, its joints (measured_js), the drive's force and torque
/// (measured_jf) and its tip. In `Fault` the efforts and tip forces are
/// already zero.
pub fn instruments_message(f: &DisplayFrame) -> Option<String> {
    if f.centrelines.is_empty() {
        return None;
    }
    let each: Vec<serde_json::Value> = f
        .centrelines
        .iter()
        .zip(&f.joints)
        .map(|(c, r)| {
            let points: Vec<f32> = c.points_m.iter().flatten().copied().collect();
            json!({
                "radius_m": c.radius_m,
                "points_m": points,
                "insertion_m": r.position[0],
                "rotation_rad": r.position[1],
                "velocity": r.velocity,
                "force_n": r.effort[0],
                "torque_nm": r.effort[1],
                "tip_m": r.tip_m,
                "tip_force_n": r.tip_force_n,
                "contacts": r.contacts,
                "perforation": r.perforation,
            })
        })
        .collect();
    Some(
        json!({
            "type": "instruments",
            "tick": f.tick,
            "instruments": each,
        })
        .to_string(),
    )
}

/// The state message, sent when the state changes: the fault's reason
/// with it.
pub fn state_message(f: &DisplayFrame) -> String {
    json!({
        "type": "state",
        "state": state_name(f.state),
        "reason": f.fault,
        "tick": f.tick,
    })
    .to_string()
}

pub fn state_name(s: ServerState) -> &'static str {
    match s {
        ServerState::Disabled => "disabled",
        ServerState::Enabled => "enabled",
        ServerState::Paused => "paused",
        ServerState::Fault => "fault",
    }
}

/// One display frame in the browser's layout
/// ([`vesselsim_proto::layout::BROWSER_FRAME`]).
pub fn frame_bytes(f: &DisplayFrame) -> Vec<u8> {
    let frame = BrowserFrame {
        tick: f.tick,
        sim_time_s: f.sim_time_s,
        state: f.state as u32,
        tool: f.tool,
        force_n: f.force_n,
        stats: f
            .stats
            .as_ref()
            .map(|s| (s.step_us_p50, s.step_us_p99, s.overruns)),
        step_end_unix_ns: f.step_end_unix_ns,
        error: f
            .stats
            .as_ref()
            .map(|s| s.error_estimate)
            .unwrap_or_default(),
    };
    encode_frame(&frame, &f.positions_m)
}
