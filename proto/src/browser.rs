//! The browser viewer's binary display frame: a fixed little-endian header
//! ([`crate::layout::BROWSER_FRAME`]) and the drawn vertices' positions as
//! f32. The daemon fills a [`BrowserFrame`] from its display feed;
//! `server/daemon/src/http/page/viewer.js` reads exactly this layout.

use crate::layout::BROWSER_FRAME;

/// The binary frame's first four bytes, and its version.
pub const FRAME_MAGIC: &[u8; 4] = b"VSF1";

/// Bytes before the positions (a multiple of 8: every f64 aligned).
pub const FRAME_HEADER_BYTES: usize = BROWSER_FRAME.size();

/// What one frame shows besides the positions.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BrowserFrame {
    pub tick: u64,
    pub sim_time_s: f64,
    /// 0 disabled, 1 enabled, 2 paused, 3 fault.
    pub state: u32,
    /// The tool's pose: position (m), `[w, x, y, z]`.
    pub tool: Option<([f64; 3], [f64; 4])>,
    /// N; zero in fault.
    pub force_n: [f64; 3],
    /// Step time p50 and p99 (µs) and overruns since start.
    pub stats: Option<(f64, f64, u64)>,
    pub step_end_unix_ns: u64,
    /// The model's latest error estimate (with the statistics).
    pub error: crate::messages::ErrorEstimateReading,
}

/// The frame's bytes: the header, then f32×3 per vertex.
pub fn encode_frame(f: &BrowserFrame, positions_m: &[[f32; 3]]) -> Vec<u8> {
    let mut b = Vec::with_capacity(FRAME_HEADER_BYTES + 12 * positions_m.len());
    b.extend_from_slice(FRAME_MAGIC);
    b.extend_from_slice(&(positions_m.len() as u32).to_le_bytes());
    b.extend_from_slice(&f.tick.to_le_bytes());
    b.extend_from_slice(&f.sim_time_s.to_le_bytes());
    b.extend_from_slice(&f.state.to_le_bytes());
    let flags = u32::from(f.tool.is_some())
        | (u32::from(f.stats.is_some()) << 1)
        | ((f.error.state as u32) << 2);
    b.extend_from_slice(&flags.to_le_bytes());
    let (p, q) = f.tool.unwrap_or(([0.0; 3], [1.0, 0.0, 0.0, 0.0]));
    let (p50, p99, overruns) = f.stats.unwrap_or((0.0, 0.0, 0));
    let ready = f.error.state == crate::messages::EstimateState::Ready;
    let figure = |v: Option<f64>| v.filter(|_| ready).unwrap_or(f64::NAN);
    let tail = [
        p50,
        p99,
        overruns as f64,
        f.step_end_unix_ns as f64 * 1e-6,
        figure(f.error.force_n),
        figure(f.error.force_relative),
        figure(Some(f.error.displacement_m)),
    ];
    for v in f.force_n.iter().chain(&p).chain(&q).chain(&tail) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    debug_assert_eq!(b.len(), FRAME_HEADER_BYTES);
    for v in positions_m.iter().flatten() {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::field_value as at;

    #[test]
    fn every_field_is_where_the_layout_says() {
        let f = BrowserFrame {
            tick: 9,
            sim_time_s: 1.5,
            state: 2,
            tool: Some(([0.1, 0.2, 0.3], [0.0, 1.0, 0.0, 0.0])),
            force_n: [-1.0, 0.0, 2.0],
            stats: Some((40.0, 90.0, 3)),
            step_end_unix_ns: 2_000_000,
            error: crate::messages::ErrorEstimateReading {
                state: crate::messages::EstimateState::Ready,
                force_n: Some(4e-4),
                force_relative: Some(0.05),
                displacement_m: 6e-5,
                ..Default::default()
            },
        };
        let b = encode_frame(&f, &[[1.0, 2.0, 3.0]]);
        assert_eq!(FRAME_HEADER_BYTES, 168);
        assert_eq!(b.len(), FRAME_HEADER_BYTES + 12);
        assert_eq!(&b[..4], FRAME_MAGIC);
        let l = &BROWSER_FRAME;
        assert_eq!(at(l, &b, "vertex_count", 0), 1.0);
        assert_eq!(at(l, &b, "tick", 0), 9.0);
        // Tool, statistics, and the estimate ready (2 << 2).
        assert_eq!(at(l, &b, "flags", 0), 11.0);
        assert_eq!(at(l, &b, "force_n", 2), 2.0);
        assert_eq!(at(l, &b, "tool_position_m", 1), 0.2);
        assert_eq!(at(l, &b, "tool_orientation", 1), 1.0);
        assert_eq!(at(l, &b, "step_p99_us", 0), 90.0);
        assert_eq!(at(l, &b, "overruns", 0), 3.0);
        assert_eq!(at(l, &b, "step_end_unix_ms", 0), 2.0);
        assert_eq!(at(l, &b, "error_force_n", 0), 4e-4);
        assert_eq!(at(l, &b, "error_force_relative", 0), 0.05);
        assert_eq!(at(l, &b, "error_displacement_m", 0), 6e-5);
        assert_eq!(f32::from_le_bytes(b[168..172].try_into().unwrap()), 1.0);
        // Out of contact, and any state but ready, the figures are NaN:
        // never a zero that reads as "exact".
        let free = BrowserFrame {
            error: crate::messages::ErrorEstimateReading {
                force_n: None,
                force_relative: None,
                ..f.error
            },
            ..f
        };
        let b = encode_frame(&free, &[]);
        assert!(at(l, &b, "error_force_n", 0).is_nan());
        assert_eq!(at(l, &b, "error_displacement_m", 0), 6e-5);
        let pending = BrowserFrame {
            error: crate::messages::ErrorEstimateReading {
                state: crate::messages::EstimateState::Pending,
                ..f.error
            },
            ..f
        };
        let b = encode_frame(&pending, &[]);
        assert_eq!(at(l, &b, "flags", 0), 7.0);
        assert!(at(l, &b, "error_displacement_m", 0).is_nan());
    }
}
