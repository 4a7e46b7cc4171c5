//! `vessel-record`: a session recorder. It sits between clients and the
//! server as a TCP proxy, forwards every byte unchanged, and records every
//! frame — each client's commands in and the server's outputs out — with
//! its time and connection to a file; it can list a recording and replay
//! it against a server, re-sending each connection's frames at their
//! recorded times.
//!
//! File format (little endian): `"VREC"`, u16 version 1, then entries
//! `u64 t_ns` (since the recording started), `u32 connection`, `u8
//! direction` (0 client → server, 1 server → client), `u32 len`, and the
//! frame body (the `proto` codec's bincode body, without its length).

use crate::proto::codec::{decode, FrameBuffer, DEFAULT_MAX_FRAME};
use crate::proto::messages::{Command, Hello, Output};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::{BufWriter, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const MAGIC: &[u8; 4] = b"VREC";
const VERSION: u16 = 1;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Direction {
    ToServer,
    ToClient,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    pub t_ns: u64,
    pub connection: u32,
    pub direction: Direction,
    pub body: Vec<u8>,
}

type Sink = Arc<Mutex<BufWriter<std::fs::File>>>;

fn write_entry(sink: &Sink, start: Instant, conn: u32, dir: Direction, body: &[u8]) {
    let t = start.elapsed().as_nanos() as u64;
    if let Ok(mut w) = sink.lock() {
        let _ = w.write_all(&t.to_le_bytes());
        let _ = w.write_all(&conn.to_le_bytes());
        let _ = w.write_all(&[dir as u8]);
        let _ = w.write_all(&(body.len() as u32).to_le_bytes());
        let _ = w.write_all(body);
    }
}

/// Copies `from` to `to`, recording each complete frame.
fn pump(
    mut from: TcpStream,
    mut to: TcpStream,
    sink: Sink,
    start: Instant,
    conn: u32,
    dir: Direction,
) {
    let mut frames = FrameBuffer::default();
    let mut buf = [0u8; 65536];
    loop {
        let n = match from.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        if to.write_all(&buf[..n]).is_err() {
            break;
        }
        frames.push(&buf[..n]);
        while let Ok(Some(body)) = frames.next_body(DEFAULT_MAX_FRAME) {
            write_entry(&sink, start, conn, dir, &body);
        }
    }
    let _ = to.shutdown(std::net::Shutdown::Both);
    let _ = from.shutdown(std::net::Shutdown::Both);
}

/// A running recorder.
pub struct Recorder {
    pub addr: SocketAddr,
    stop: Arc<AtomicBool>,
    accept: Option<std::thread::JoinHandle<()>>,
    sink: Sink,
}

impl Recorder {
    /// Listens on `listen`, forwarding each client to `upstream` and
    /// recording into `out`.
    pub fn start(listen: SocketAddr, upstream: SocketAddr, out: &Path) -> Result<Self, String> {
        let mut file = std::fs::File::create(out)
            .map_err(|e| format!("{}: cannot create: {e}", out.display()))?;
        file.write_all(MAGIC)
            .and_then(|_| file.write_all(&VERSION.to_le_bytes()))
            .map_err(|e| format!("{}: {e}", out.display()))?;
        let sink: Sink = Arc::new(Mutex::new(BufWriter::new(file)));
        let listener =
            TcpListener::bind(listen).map_err(|e| format!("cannot listen on {listen}: {e}"))?;
        listener.set_nonblocking(true).map_err(|e| e.to_string())?;
        let addr = listener.local_addr().map_err(|e| e.to_string())?;
        let stop = Arc::new(AtomicBool::new(false));
        let next = Arc::new(AtomicU32::new(1));
        let start = Instant::now();
        let (stop2, sink2) = (stop.clone(), sink.clone());
        let accept = std::thread::spawn(move || {
            while !stop2.load(Ordering::Acquire) {
                match listener.accept() {
                    Ok((client, _)) => {
                        let _ = client.set_nonblocking(false);
                        let Ok(server) = TcpStream::connect(upstream) else {
                            continue;
                        };
                        client.set_nodelay(true).ok();
                        server.set_nodelay(true).ok();
                        let conn = next.fetch_add(1, Ordering::Relaxed);
                        let (c2, s2) = match (client.try_clone(), server.try_clone()) {
                            (Ok(c), Ok(s)) => (c, s),
                            _ => continue,
                        };
                        let (k1, k2) = (sink2.clone(), sink2.clone());
                        std::thread::spawn(move || {
                            pump(client, server, k1, start, conn, Direction::ToServer)
                        });
                        std::thread::spawn(move || {
                            pump(s2, c2, k2, start, conn, Direction::ToClient)
                        });
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
            }
        });
        Ok(Recorder {
            addr,
            stop,
            accept: Some(accept),
            sink,
        })
    }

    /// Stops accepting and flushes what was recorded (open connections keep
    /// forwarding until they close; their later frames are still written).
    pub fn stop(mut self) -> Result<(), String> {
        self.stop.store(true, Ordering::Release);
        if let Some(a) = self.accept.take() {
            let _ = a.join();
        }
        self.flush()
    }

    pub fn flush(&self) -> Result<(), String> {
        self.sink
            .lock()
            .map_err(|_| "recorder poisoned".to_string())?
            .flush()
            .map_err(|e| e.to_string())
    }
}

/// Reads a recording.
pub fn read(path: &Path) -> Result<Vec<Entry>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
    if bytes.len() < 6 || &bytes[..4] != MAGIC {
        return Err(format!(
            "{}: not a vessel-record file (no VREC header)",
            path.display()
        ));
    }
    let v = u16::from_le_bytes([bytes[4], bytes[5]]);
    if v != VERSION {
        return Err(format!(
            "{}: recording version {v}; this tool reads {VERSION}",
            path.display()
        ));
    }
    let mut out = Vec::new();
    let mut k = 6;
    while k < bytes.len() {
        if bytes.len() - k < 17 {
            return Err(format!("{}: truncated entry at byte {k}", path.display()));
        }
        let t_ns = u64::from_le_bytes(bytes[k..k + 8].try_into().unwrap());
        let connection = u32::from_le_bytes(bytes[k + 8..k + 12].try_into().unwrap());
        let direction = match bytes[k + 12] {
            0 => Direction::ToServer,
            1 => Direction::ToClient,
            d => {
                return Err(format!(
                    "{}: byte {}: direction {d}; expected 0 or 1",
                    path.display(),
                    k + 12
                ))
            }
        };
        let len = u32::from_le_bytes(bytes[k + 13..k + 17].try_into().unwrap()) as usize;
        k += 17;
        if bytes.len() - k < len {
            return Err(format!("{}: truncated frame at byte {k}", path.display()));
        }
        out.push(Entry {
            t_ns,
            connection,
            direction,
            body: bytes[k..k + len].to_vec(),
        });
        k += len;
    }
    Ok(out)
}

/// Counts of a recording's frames by connection, direction and kind.
#[derive(Debug, Clone, Default, Serialize, PartialEq)]
pub struct Summary {
    pub connections: usize,
    pub frames: usize,
    pub duration_s: f64,
    /// "hello", "ServoCp", "MeasuredCf", … → count.
    pub to_server: BTreeMap<String, u64>,
    pub to_client: BTreeMap<String, u64>,
}

fn kind_of<T: std::fmt::Debug>(v: &T) -> String {
    let s = format!("{v:?}");
    s.split(['(', ' ', '{']).next().unwrap_or("?").to_string()
}

pub fn summarize(entries: &[Entry]) -> Summary {
    let mut s = Summary {
        frames: entries.len(),
        duration_s: entries.last().map_or(0.0, |e| e.t_ns as f64 / 1e9),
        ..Default::default()
    };
    let mut conns = std::collections::BTreeSet::new();
    let mut said_hello = std::collections::BTreeSet::new();
    for e in entries {
        conns.insert(e.connection);
        let key = match e.direction {
            Direction::ToServer => {
                if said_hello.insert(e.connection) {
                    decode::<Hello>(&e.body)
                        .map(|_| "Hello".to_string())
                        .unwrap_or("?".into())
                } else {
                    decode::<Command>(&e.body)
                        .map(|c| kind_of(&c))
                        .unwrap_or("?".into())
                }
            }
            Direction::ToClient => decode::<Output>(&e.body)
                .map(|o| kind_of(&o))
                .unwrap_or("?".into()),
        };
        let map = match e.direction {
            Direction::ToServer => &mut s.to_server,
            Direction::ToClient => &mut s.to_client,
        };
        *map.entry(key).or_insert(0) += 1;
    }
    s.connections = conns.len();
    s
}

/// Re-sends each recorded connection's client frames to `server` at their
/// recorded times (one new connection per recorded one) and summarises the
/// outputs that come back.
pub fn replay(entries: &[Entry], server: SocketAddr) -> Result<Summary, String> {
    let start = Instant::now();
    let mut streams: BTreeMap<u32, TcpStream> = BTreeMap::new();
    let received: Arc<Mutex<Vec<Entry>>> = Arc::new(Mutex::new(Vec::new()));
    let mut readers = Vec::new();
    let mut sent = Vec::new();
    for e in entries
        .iter()
        .filter(|e| e.direction == Direction::ToServer)
    {
        let due = Duration::from_nanos(e.t_ns);
        if let Some(wait) = due.checked_sub(start.elapsed()) {
            std::thread::sleep(wait);
        }
        if let std::collections::btree_map::Entry::Vacant(slot) = streams.entry(e.connection) {
            let s = TcpStream::connect(server).map_err(|err| format!("{server}: {err}"))?;
            s.set_nodelay(true).ok();
            let mut r = s.try_clone().map_err(|err| err.to_string())?;
            let (rx, conn) = (received.clone(), e.connection);
            readers.push(std::thread::spawn(move || {
                let mut frames = FrameBuffer::default();
                let mut buf = [0u8; 65536];
                while let Ok(n) = r.read(&mut buf) {
                    if n == 0 {
                        break;
                    }
                    frames.push(&buf[..n]);
                    while let Ok(Some(body)) = frames.next_body(DEFAULT_MAX_FRAME) {
                        if let Ok(mut v) = rx.lock() {
                            v.push(Entry {
                                t_ns: start.elapsed().as_nanos() as u64,
                                connection: conn,
                                direction: Direction::ToClient,
                                body,
                            });
                        }
                    }
                }
            }));
            slot.insert(s);
        }
        let s = streams.get_mut(&e.connection).expect("inserted");
        let mut frame = (e.body.len() as u32).to_le_bytes().to_vec();
        frame.extend_from_slice(&e.body);
        s.write_all(&frame)
            .map_err(|err| format!("replay: {err}"))?;
        sent.push(e.clone());
    }
    std::thread::sleep(Duration::from_millis(100));
    for s in streams.values() {
        let _ = s.shutdown(std::net::Shutdown::Both);
    }
    for r in readers {
        let _ = r.join();
    }
    let mut all = sent;
    all.extend(received.lock().map_err(|_| "poisoned")?.drain(..));
    all.sort_by_key(|e| e.t_ns);
    Ok(summarize(&all))
}
