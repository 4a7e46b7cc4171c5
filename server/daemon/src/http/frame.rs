//! What the browser viewer is sent over its WebSocket: the scene once, as
//! JSON (the drawn surface at rest, its triangles, the tool), then a
//! binary frame per display frame — a fixed little-endian header and the
//! vertices' positions as f32 — and a JSON state message on each change of
//! the server's state. `page/viewer.js` reads exactly this layout.

use crate::display::{DisplayFrame, DisplaySurface};
use serde_json::json;
use vesselsim_proto::browser::{encode_frame, BrowserFrame};
use vesselsim_proto::messages::{ServerState, ToolDescription};

pub use vesselsim_proto::browser::FRAME_HEADER_BYTES;

/// The scene message: everything that does not change from frame to frame.
pub fn scene_message(
    surface: &DisplaySurface,
    tool: Option<&ToolDescription>,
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
        "rate_hz": rate_hz,
        "display_hz": display_hz,
        "frame_header_bytes": FRAME_HEADER_BYTES,
    })
    .to_string()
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
    };
    encode_frame(&frame, &f.positions_m)
}
