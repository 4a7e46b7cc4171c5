//! Reading frames from a client: a `u32` length, then the body, refused
//! before it is read when longer than the limit. The buffer holds only the
//! bytes that actually arrived, so a client announcing a large frame and
//! sending nothing holds nothing; and [`FrameReader::next`] is
//! cancel-safe (a timeout around it loses no bytes), so an idle check
//! cannot cut a frame in two.

use tokio::io::AsyncReadExt;
use tokio::net::tcp::OwnedReadHalf;
use vesselsim_proto::codec::{body_len, CodecError};

#[derive(Debug)]
pub enum FrameError {
    Io(std::io::Error),
    Codec(CodecError),
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Io(e) => write!(f, "{e}"),
            FrameError::Codec(e) => write!(f, "{e}"),
        }
    }
}

/// One client's read half and the bytes of its next frame so far.
pub struct FrameReader {
    rd: OwnedReadHalf,
    buf: Vec<u8>,
}

impl FrameReader {
    pub fn new(rd: OwnedReadHalf) -> Self {
        FrameReader {
            rd,
            buf: Vec::new(),
        }
    }

    /// The next frame body of at most `max` bytes; `Ok(None)` at a clean
    /// end of stream.
    pub async fn next(&mut self, max: usize) -> Result<Option<Vec<u8>>, FrameError> {
        loop {
            if let Some(header) = self.buf.first_chunk::<4>() {
                let len = body_len(*header, max).map_err(FrameError::Codec)?;
                if self.buf.len() >= 4 + len {
                    let body = self.buf[4..4 + len].to_vec();
                    self.buf.drain(..4 + len);
                    return Ok(Some(body));
                }
            }
            let mut chunk = [0u8; 4096];
            let n = self.rd.read(&mut chunk).await.map_err(FrameError::Io)?;
            if n == 0 {
                if self.buf.is_empty() {
                    return Ok(None);
                }
                return Err(FrameError::Io(std::io::Error::new(
                    std::io::ErrorKind::UnexpectedEof,
                    format!("the stream ended {} bytes into a frame", self.buf.len()),
                )));
            }
            self.buf.extend_from_slice(&chunk[..n]);
        }
    }
}
