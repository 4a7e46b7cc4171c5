//! The session recording `vesseld serve --record FILE` writes: every
//! command the simulation applied and every output it produced, tick by
//! tick, in a file that survives the server being killed.
//!
//! Layout (little endian): the magic `"VSESSION"`, a u16 format version,
//! then records, each `u32 body length | u32 CRC-32 of the body | body`
//! (the body is the codec's bincode encoding of a [`SessionRecord`]). The
//! first record is the [`SessionHeader`]: the scene's text and folder and
//! the loop's settings, everything a replay needs. The writer flushes and
//! syncs at an interval, so after a crash the file is whole up to the last
//! sync and may end in a torn record; the reader reports that tail — the
//! offset and how many bytes it holds — and never decodes it.

use crate::codec::{decode, encode, CodecError};
use crate::messages::{ContactSample, ServerState};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::{Path, PathBuf};

pub const SESSION_MAGIC: &[u8; 8] = b"VSESSION";
pub const SESSION_VERSION: u16 = 4;
/// Largest record accepted when reading (a length beyond it is damage,
/// not a record: a tick of a 1M-node mesh is ~12 MB).
pub const MAX_RECORD: usize = 64 * 1024 * 1024;

/// What a replay needs to rebuild the served simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionHeader {
    /// `vesseld`'s version that recorded the session.
    pub server_version: String,
    /// Where the scene came from (a path, or "embedded default scene").
    pub scene_origin: String,
    /// The scene's TOML text, as it was when the session started.
    pub scene_toml: String,
    /// The folder relative mesh paths in the scene resolve against.
    pub scene_dir: String,
    pub rate_hz: f64,
    /// The daemon's `[recovery]` table, as TOML.
    pub recovery_toml: String,
    pub started_unix_ns: u64,
}

/// A command as the simulation applied it (validated, in arrival order).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum SessionCommand {
    Pose {
        position_m: [f64; 3],
        /// `[w, x, y, z]`.
        orientation: [f64; 4],
    },
    /// A total force spread over nodes.
    Force {
        nodes: Vec<u32>,
        force_n: [f64; 3],
    },
    /// A force at the surface point nearest to `point_m`.
    ForceAt {
        point_m: [f64; 3],
        force_n: [f64; 3],
    },
    ClearForces,
    Pause,
    Resume,
    Reset,
    /// The master was gone: the tool left the vessel, forces cleared.
    ReleaseTool,
    /// An instrument's joints (servo_jp) or joint rates (servo_jv).
    Joints {
        instrument: u32,
        /// True for a position (m, rad), false for rates (m/s, rad/s).
        position: bool,
        insertion: f64,
        rotation: f64,
    },
}

/// One tick: the commands applied before its step, and what it produced.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionTick {
    pub tick: u64,
    pub sim_time_s: f64,
    pub step_end_unix_ns: u64,
    pub state: ServerState,
    pub commands: Vec<SessionCommand>,
    pub contact: ContactSample,
    /// Every node's displacement (m), as streamed.
    pub displacements: Vec<[f32; 3]>,
    /// The divergence caught in this tick, if any, and the recovery.
    pub fault: Option<String>,
    /// Ticks before this one the recorder had no room for (0 normally):
    /// a replay cannot be checked past such a gap.
    pub lost_before: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[allow(clippy::large_enum_variant)]
pub enum SessionRecord {
    Header(SessionHeader),
    Tick(SessionTick),
    /// Written on a clean shutdown.
    End {
        ticks: u64,
        lost: u64,
    },
}

#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a vesseld session recording (expected the magic \"VSESSION\")")]
    NotASession { path: PathBuf },
    #[error("{path}: format version {found}, this build reads version {SESSION_VERSION}")]
    Version { path: PathBuf, found: u16 },
    #[error("{path}: the first record is not the session header")]
    NoHeader { path: PathBuf },
    #[error("{path}: {0}", .source)]
    Encode { path: PathBuf, source: CodecError },
}

/// Appends records to a session file.
pub struct SessionWriter {
    out: BufWriter<File>,
    path: PathBuf,
    /// Bytes written so far (the file's length once flushed).
    pub bytes: u64,
}

impl SessionWriter {
    /// Creates (truncates) `path` and writes the magic and the header.
    pub fn create(path: &Path, header: &SessionHeader) -> Result<Self, SessionError> {
        let io = |source| SessionError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = File::create(path).map_err(io)?;
        let mut w = SessionWriter {
            out: BufWriter::with_capacity(1 << 20, file),
            path: path.to_path_buf(),
            bytes: 0,
        };
        w.out.write_all(SESSION_MAGIC).map_err(io)?;
        w.out
            .write_all(&SESSION_VERSION.to_le_bytes())
            .map_err(io)?;
        w.bytes = 10;
        w.append(&SessionRecord::Header(header.clone()))?;
        w.sync()?;
        Ok(w)
    }

    pub fn append(&mut self, record: &SessionRecord) -> Result<(), SessionError> {
        let frame = encode(record, MAX_RECORD).map_err(|source| SessionError::Encode {
            path: self.path.clone(),
            source,
        })?;
        let body = &frame[4..];
        let io = |source| SessionError::Io {
            path: self.path.clone(),
            source,
        };
        self.out.write_all(&frame[..4]).map_err(io)?;
        self.out
            .write_all(&crc32fast::hash(body).to_le_bytes())
            .map_err(io)?;
        self.out.write_all(body).map_err(io)?;
        self.bytes += 8 + body.len() as u64;
        Ok(())
    }

    /// Flushes the buffer and makes the file durable (`fdatasync`).
    pub fn sync(&mut self) -> Result<(), SessionError> {
        let io = |source| SessionError::Io {
            path: self.path.clone(),
            source,
        };
        self.out.flush().map_err(io)?;
        self.out.get_ref().sync_data().map_err(io)
    }
}

/// How a recording ends.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum SessionTail {
    /// Every byte belongs to a whole, checksummed record.
    Clean,
    /// The last record is incomplete or fails its checksum with nothing
    /// after it: a write cut short (the server killed before a sync).
    Torn { offset: u64, bytes: u64 },
    /// A record in the middle fails its checksum or does not decode:
    /// damage, not a crash. Reading stopped there.
    Corrupt { offset: u64, reason: String },
}

/// Reads a session file record by record, stopping at the first record
/// that is not whole and sound; [`SessionReader::tail`] then says why.
pub struct SessionReader {
    input: BufReader<File>,
    pub header: SessionHeader,
    offset: u64,
    len: u64,
    tail: Option<SessionTail>,
}

impl SessionReader {
    pub fn open(path: &Path) -> Result<Self, SessionError> {
        let io = |source| SessionError::Io {
            path: path.to_path_buf(),
            source,
        };
        let file = File::open(path).map_err(io)?;
        let len = file.metadata().map_err(io)?.len();
        let mut input = BufReader::with_capacity(1 << 20, file);
        let mut head = [0u8; 10];
        if input.read_exact(&mut head).is_err() || &head[..8] != SESSION_MAGIC {
            return Err(SessionError::NotASession {
                path: path.to_path_buf(),
            });
        }
        let found = u16::from_le_bytes([head[8], head[9]]);
        if found != SESSION_VERSION {
            return Err(SessionError::Version {
                path: path.to_path_buf(),
                found,
            });
        }
        let mut r = SessionReader {
            input,
            header: SessionHeader {
                server_version: String::new(),
                scene_origin: String::new(),
                scene_toml: String::new(),
                scene_dir: String::new(),
                rate_hz: 0.0,
                recovery_toml: String::new(),
                started_unix_ns: 0,
            },
            offset: 10,
            len,
            tail: None,
        };
        match r.next() {
            Some(SessionRecord::Header(h)) => r.header = h,
            _ => {
                return Err(SessionError::NoHeader {
                    path: path.to_path_buf(),
                })
            }
        }
        Ok(r)
    }

    /// How the file ended, once [`Iterator::next`] returned `None`.
    pub fn tail(&self) -> Option<&SessionTail> {
        self.tail.as_ref()
    }

    /// Byte offset of the next record.
    pub fn offset(&self) -> u64 {
        self.offset
    }

    fn stop(&mut self, tail: SessionTail) -> Option<SessionRecord> {
        self.tail = Some(tail);
        None
    }
}

impl Iterator for SessionReader {
    type Item = SessionRecord;

    fn next(&mut self) -> Option<SessionRecord> {
        if self.tail.is_some() {
            return None;
        }
        let at = self.offset;
        let left = self.len - at;
        if left == 0 {
            return self.stop(SessionTail::Clean);
        }
        let torn = SessionTail::Torn {
            offset: at,
            bytes: left,
        };
        if left < 8 {
            return self.stop(torn);
        }
        let mut head = [0u8; 8];
        if self.input.read_exact(&mut head).is_err() {
            return self.stop(torn);
        }
        let body_len = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as u64;
        let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
        if body_len > MAX_RECORD as u64 {
            // A length past the end of the file is what a torn length
            // field looks like too; only a sane length inside the file
            // makes it damage.
            return self.stop(if 8 + body_len >= left {
                torn
            } else {
                SessionTail::Corrupt {
                    offset: at,
                    reason: format!("record length {body_len} beyond the {MAX_RECORD}-byte limit"),
                }
            });
        }
        if 8 + body_len > left {
            return self.stop(torn);
        }
        let mut body = vec![0u8; body_len as usize];
        if self.input.read_exact(&mut body).is_err() {
            return self.stop(torn);
        }
        let last = 8 + body_len == left;
        if crc32fast::hash(&body) != crc {
            return self.stop(if last {
                torn
            } else {
                SessionTail::Corrupt {
                    offset: at,
                    reason: "checksum mismatch".into(),
                }
            });
        }
        match decode::<SessionRecord>(&body) {
            Ok(record) => {
                self.offset += 8 + body_len;
                Some(record)
            }
            Err(e) => self.stop(SessionTail::Corrupt {
                offset: at,
                reason: format!("checksum matches but the record does not decode: {e}"),
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> SessionHeader {
        SessionHeader {
            server_version: "test".into(),
            scene_origin: "inline".into(),
            scene_toml: "[mesh]\n".into(),
            scene_dir: ".".into(),
            rate_hz: 1000.0,
            recovery_toml: String::new(),
            started_unix_ns: 1,
        }
    }

    fn tick(k: u64) -> SessionRecord {
        SessionRecord::Tick(SessionTick {
            tick: k,
            sim_time_s: k as f64 * 1e-3,
            step_end_unix_ns: k,
            state: ServerState::Enabled,
            commands: vec![SessionCommand::Pose {
                position_m: [k as f64, 0.0, 0.0],
                orientation: [1.0, 0.0, 0.0, 0.0],
            }],
            contact: ContactSample::default(),
            displacements: vec![[k as f32, 0.5, -0.25]; 10],
            fault: None,
            lost_before: 0,
        })
    }

    fn write(path: &Path, n: u64) -> Vec<u64> {
        let mut w = SessionWriter::create(path, &header()).unwrap();
        let mut ends = vec![];
        for k in 1..=n {
            w.append(&tick(k)).unwrap();
            ends.push(w.bytes);
        }
        w.sync().unwrap();
        ends
    }

    fn read_all(path: &Path) -> (Vec<SessionRecord>, SessionTail) {
        let mut r = SessionReader::open(path).unwrap();
        let records: Vec<_> = r.by_ref().collect();
        (records, r.tail().unwrap().clone())
    }

    #[test]
    fn every_cut_of_the_last_record_is_a_torn_tail_never_a_record() {
        let dir = std::env::temp_dir().join(format!("vs-session-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("cut.vsession");
        let ends = write(&path, 5);
        let full = std::fs::read(&path).unwrap();
        let (records, tail) = read_all(&path);
        assert_eq!(records.len(), 5);
        assert_eq!(records[4], tick(5));
        assert_eq!(tail, SessionTail::Clean);
        // Cut the file at every byte inside the last record: four whole
        // records and a torn tail of exactly the cut-off bytes.
        for cut in ends[3] + 1..ends[4] {
            std::fs::write(&path, &full[..cut as usize]).unwrap();
            let (records, tail) = read_all(&path);
            assert_eq!(records.len(), 4, "cut at {cut}");
            assert_eq!(
                tail,
                SessionTail::Torn {
                    offset: ends[3],
                    bytes: cut - ends[3]
                },
                "cut at {cut}"
            );
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_flipped_byte_in_the_middle_is_corruption_at_that_record() {
        let dir = std::env::temp_dir().join(format!("vs-session-flip-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("flip.vsession");
        let ends = write(&path, 5);
        let mut bytes = std::fs::read(&path).unwrap();
        // A byte inside record 3's body (after its 8-byte head).
        let at = (ends[1] + 12) as usize;
        bytes[at] ^= 0x40;
        std::fs::write(&path, &bytes).unwrap();
        let (records, tail) = read_all(&path);
        assert_eq!(records.len(), 2);
        match tail {
            SessionTail::Corrupt { offset, reason } => {
                assert_eq!(offset, ends[1]);
                assert!(reason.contains("checksum"), "{reason}");
            }
            other => panic!("expected corruption, got {other:?}"),
        }
        // Not a session at all: refused by name.
        std::fs::write(&path, b"VREC\x01\x00garbage").unwrap();
        let err = SessionReader::open(&path).err().expect("refused");
        assert!(err.to_string().contains("not a vesseld session"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
