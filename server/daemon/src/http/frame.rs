//! What the browser viewer is sent over its WebSocket: the scene once, as
//! JSON (the drawn surface at rest, its triangles, the tool), then a
//! binary frame per display frame — a fixed little-endian header and the
//! vertices' positions as f32 — and a JSON state message on each change of
//! the server's state. `page/viewer.js` reads exactly this layout.

use crate::display::{DisplayFrame, DisplaySurface};
use serde_json::json;
use vesselsim_proto::messages::{ServerState, ToolDescription};

/// The binary frame's first four bytes, and its version.
pub const FRAME_MAGIC: &[u8; 4] = b"VSF1";

/// Bytes before the positions (a multiple of 8: every f64 aligned).
pub const FRAME_HEADER_BYTES: usize = 144;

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

/// One display frame. Layout (little-endian): magic `VSF1`, u32 vertex
/// count, u64 tick, f64 sim time (s), u32 state (0 disabled, 1 enabled,
/// 2 paused, 3 fault), u32 flags (bit 0: a tool pose, bit 1: statistics),
/// f64×3 contact force (N; zero in fault), f64×3 tool position (m),
/// f64×4 tool quaternion `[w, x, y, z]`, f64 step p50 (µs), f64 step p99
/// (µs), f64 overruns since start, f64 step end (ms since the Unix
/// epoch), then f32×3 per vertex (m).
pub fn frame_bytes(f: &DisplayFrame) -> Vec<u8> {
    let mut b = Vec::with_capacity(FRAME_HEADER_BYTES + 12 * f.positions_m.len());
    b.extend_from_slice(FRAME_MAGIC);
    b.extend_from_slice(&(f.positions_m.len() as u32).to_le_bytes());
    b.extend_from_slice(&f.tick.to_le_bytes());
    b.extend_from_slice(&f.sim_time_s.to_le_bytes());
    b.extend_from_slice(&(f.state as u32).to_le_bytes());
    let flags = u32::from(f.tool.is_some()) | (u32::from(f.stats.is_some()) << 1);
    b.extend_from_slice(&flags.to_le_bytes());
    let (p, q) = f.tool.unwrap_or(([0.0; 3], [1.0, 0.0, 0.0, 0.0]));
    let (p50, p99, overruns) = f.stats.as_ref().map_or((0.0, 0.0, 0.0), |s| {
        (s.step_us_p50, s.step_us_p99, s.overruns as f64)
    });
    let tail = [p50, p99, overruns, f.step_end_unix_ns as f64 * 1e-6];
    let numbers = f.force_n.iter().chain(&p).chain(&q).chain(&tail);
    for v in numbers {
        b.extend_from_slice(&v.to_le_bytes());
    }
    debug_assert_eq!(b.len(), FRAME_HEADER_BYTES);
    for v in f.positions_m.iter().flatten() {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}
