//! TCP framing: every frame is a u32 little-endian body length followed by
//! the body, a bincode 2 (serde API, standard configuration) encoding of
//! one message. Frames over the maximum size are refused before a byte of
//! their body is read, and decoding never allocates more than the frame
//! size (bincode's limit), so a hostile length cannot exhaust memory.
//!
//! This is the only module that names bincode: swapping the codec means
//! changing this file.

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Default maximum frame body (16 MiB: a 100k-node displacement frame is
/// 1.6 MB).
pub const DEFAULT_MAX_FRAME: usize = 16 * 1024 * 1024;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CodecError {
    #[error("frame of {len} bytes exceeds the maximum of {max}")]
    TooLarge { len: usize, max: usize },
    #[error("cannot decode frame: {0}")]
    Decode(String),
    #[error("cannot encode message: {0}")]
    Encode(String),
}

fn config() -> bincode::config::Configuration {
    bincode::config::standard()
}

/// Encodes `msg` as one frame (length prefix included).
pub fn encode<T: Serialize>(msg: &T, max: usize) -> Result<Vec<u8>, CodecError> {
    let body = bincode::serde::encode_to_vec(msg, config())
        .map_err(|e| CodecError::Encode(e.to_string()))?;
    if body.len() > max {
        return Err(CodecError::TooLarge {
            len: body.len(),
            max,
        });
    }
    let mut out = Vec::with_capacity(4 + body.len());
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    Ok(out)
}

/// The body length a frame header announces, checked against `max`.
pub fn body_len(header: [u8; 4], max: usize) -> Result<usize, CodecError> {
    let len = u32::from_le_bytes(header) as usize;
    if len > max {
        return Err(CodecError::TooLarge { len, max });
    }
    Ok(len)
}

/// Decodes one frame body; trailing bytes are an error.
pub fn decode<T: DeserializeOwned>(body: &[u8]) -> Result<T, CodecError> {
    // The limit caps any length-prefixed allocation at the frame's size.
    let cfg = config().with_limit::<{ DEFAULT_MAX_FRAME }>();
    let (msg, used) = bincode::serde::decode_from_slice(body, cfg)
        .map_err(|e| CodecError::Decode(e.to_string()))?;
    if used != body.len() {
        return Err(CodecError::Decode(format!(
            "{} trailing bytes after the message",
            body.len() - used
        )));
    }
    Ok(msg)
}

/// Splits a byte stream into frame bodies, for blocking clients.
#[derive(Debug, Default)]
pub struct FrameBuffer {
    buf: Vec<u8>,
}

impl FrameBuffer {
    pub fn push(&mut self, bytes: &[u8]) {
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete frame body, if one has arrived.
    pub fn next_body(&mut self, max: usize) -> Result<Option<Vec<u8>>, CodecError> {
        if self.buf.len() < 4 {
            return Ok(None);
        }
        let len = body_len([self.buf[0], self.buf[1], self.buf[2], self.buf[3]], max)?;
        if self.buf.len() < 4 + len {
            return Ok(None);
        }
        let body = self.buf[4..4 + len].to_vec();
        self.buf.drain(..4 + len);
        Ok(Some(body))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::*;

    #[test]
    fn round_trip_through_a_split_stream() {
        let msgs = vec![
            Command::ServoCp(ServoCp {
                seq: 7,
                client_time_s: 1.5,
                position_m: [0.001, -0.002, 0.03],
                orientation: [1.0, 0.0, 0.0, 0.0],
            }),
            Command::ServoCf(ServoCf {
                seq: 8,
                force_n: [0.0, 0.0, -0.1],
                target: ForceTarget::Nodes(vec![1, 2, 3]),
            }),
            Command::Pause,
        ];
        let mut stream = Vec::new();
        for m in &msgs {
            stream.extend(encode(m, DEFAULT_MAX_FRAME).unwrap());
        }
        let mut fb = FrameBuffer::default();
        let mut got = Vec::new();
        // Byte by byte: frames must reassemble across any split.
        for b in stream {
            fb.push(&[b]);
            while let Some(body) = fb.next_body(DEFAULT_MAX_FRAME).unwrap() {
                got.push(decode::<Command>(&body).unwrap());
            }
        }
        assert_eq!(got, msgs);
    }

    #[test]
    fn oversize_truncated_and_garbage_frames_are_errors() {
        let big = (1000u32).to_le_bytes();
        assert_eq!(
            body_len(big, 999),
            Err(CodecError::TooLarge {
                len: 1000,
                max: 999
            })
        );
        let frame = encode(
            &Command::ServoCp(ServoCp {
                seq: 1,
                client_time_s: 0.0,
                position_m: [0.0; 3],
                orientation: [1.0, 0.0, 0.0, 0.0],
            }),
            DEFAULT_MAX_FRAME,
        )
        .unwrap();
        assert!(
            decode::<Command>(&frame[4..frame.len() - 1]).is_err(),
            "truncated body"
        );
        assert!(matches!(
            decode::<Command>(&[0xff, 0xff, 0xff]),
            Err(CodecError::Decode(_))
        ));
        // A list claiming 2^60 elements must fail, not allocate.
        let mut hostile = vec![1u8]; // Command::ServoCf variant index
        hostile.extend([0u8; 1]);
        hostile.extend([0xfb, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x0f]);
        assert!(decode::<Command>(&hostile).is_err());
        // Trailing bytes are refused.
        let mut body = frame[4..].to_vec();
        body.push(0);
        assert!(decode::<Command>(&body).is_err());
    }
}
