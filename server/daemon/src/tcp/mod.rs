//! The TCP transport (tokio): the accept loop and one task pair per client
//! — a reader that checks the handshake, decodes frames, enforces roles,
//! validates commands and queues them for the simulation thread, and a
//! writer that drains the client's bounded frame queue into its socket.
//! A client that misbehaves gets an error (or is dropped); nothing it
//! does reaches another client or the loop.

use crate::config::MasterPolicy;
use crate::publish::{Client, LatestStats, Registry};
use crate::realtime::{Shared, SimCommand, MAX_FORCE_NODES};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use subtle::ConstantTimeEq;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc};
use vesselsim_proto::codec::{body_len, decode, encode, CodecError};
use vesselsim_proto::messages::{
    Command, ErrorCode, ErrorReport, ForceTarget, Hello, NodeSet, Output, Role, Welcome,
};
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

/// What every connection needs to know.
pub struct Context {
    pub shared: Arc<Shared>,
    pub registry: Registry,
    pub latest_stats: LatestStats,
    pub instance: String,
    pub rate_hz: f64,
    pub max_frame: usize,
    pub client_queue: usize,
    pub handshake_timeout: Duration,
    pub rest_positions: Vec<[f64; 3]>,
    pub surface_nodes: Vec<u32>,
    /// Vertices of the scene's visual model (0 without one).
    pub visual_vertices: u32,
    /// The token clients must present, when one is configured.
    pub token: Option<String>,
    pub master_policy: MasterPolicy,
    pub max_clients: usize,
    /// Commands a client may send per second (a one-second burst).
    pub max_commands_per_s: f64,
    /// Where the tool may be commanded (m): `(min, max)` corners.
    pub workspace: ([f64; 3], [f64; 3]),
    /// The client holding control of the tool.
    pub master: std::sync::Mutex<Option<u64>>,
    /// The encoded `Output::Scene`, built once.
    pub scene_frame: Arc<Vec<u8>>,
    pub next_id: AtomicU64,
}

/// Accepts clients until `shutdown` fires.
pub async fn serve(
    listener: TcpListener,
    ctx: Arc<Context>,
    mut shutdown: broadcast::Receiver<()>,
) {
    loop {
        tokio::select! {
            _ = shutdown.recv() => break,
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    let ctx = ctx.clone();
                    let stop = shutdown.resubscribe();
                    tokio::spawn(async move {
                        if let Err(e) = connection(stream, ctx, stop).await {
                            tracing::info!(%peer, "client closed: {e}");
                        }
                    });
                }
                Err(e) => tracing::warn!("accept failed: {e}"),
            },
        }
    }
}

fn error(seq: Option<u64>, code: ErrorCode, message: impl Into<String>) -> Output {
    Output::Error(ErrorReport {
        seq,
        code,
        message: message.into(),
    })
}

/// Reads one frame body; `Ok(None)` at a clean end of stream.
async fn read_frame(
    stream: &mut tokio::net::tcp::OwnedReadHalf,
    max: usize,
) -> Result<Option<Vec<u8>>, FrameError> {
    let mut header = [0u8; 4];
    match stream.read_exact(&mut header).await {
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(FrameError::Io(e)),
    }
    let len = body_len(header, max).map_err(FrameError::Codec)?;
    let mut body = vec![0u8; len];
    stream.read_exact(&mut body).await.map_err(FrameError::Io)?;
    Ok(Some(body))
}

#[derive(Debug)]
enum FrameError {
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

async fn connection(
    stream: TcpStream,
    ctx: Arc<Context>,
    mut shutdown: broadcast::Receiver<()>,
) -> anyhow::Result<()> {
    stream.set_nodelay(true)?;
    let (mut rd, mut wr) = stream.into_split();
    let send_now = |out: &Output| encode(out, ctx.max_frame).unwrap_or_default();

    // Handshake: a Hello within the timeout, right magic and version.
    let hello =
        tokio::time::timeout(ctx.handshake_timeout, read_frame(&mut rd, ctx.max_frame)).await;
    let refuse = |code, msg: String| {
        Output::Refused(ErrorReport {
            seq: None,
            code,
            message: msg,
        })
    };
    let hello: Hello = match hello {
        Err(_) => {
            wr.write_all(&send_now(&refuse(
                ErrorCode::HandshakeExpected,
                "no Hello within the handshake timeout".into(),
            )))
            .await?;
            anyhow::bail!("handshake timeout");
        }
        Ok(Err(e)) => {
            wr.write_all(&send_now(&refuse(
                ErrorCode::FrameTooLarge,
                format!("handshake: {e}"),
            )))
            .await?;
            anyhow::bail!("handshake: {e}");
        }
        Ok(Ok(None)) => anyhow::bail!("closed before the handshake"),
        Ok(Ok(Some(body))) => match decode::<Hello>(&body) {
            Ok(h) => h,
            Err(e) => {
                wr.write_all(&send_now(&refuse(
                    ErrorCode::HandshakeExpected,
                    format!("expected a Hello frame: {e}"),
                )))
                .await?;
                anyhow::bail!("bad hello: {e}");
            }
        },
    };
    if hello.magic != MAGIC {
        wr.write_all(&send_now(&refuse(
            ErrorCode::BadMagic,
            format!("magic {:?}: expected {:?}", hello.magic, MAGIC),
        )))
        .await?;
        anyhow::bail!("bad magic");
    }
    if hello.version != PROTOCOL_VERSION {
        wr.write_all(&send_now(&refuse(
            ErrorCode::BadVersion,
            format!(
                "protocol version {}: this server speaks {}",
                hello.version, PROTOCOL_VERSION
            ),
        )))
        .await?;
        anyhow::bail!("bad version {}", hello.version);
    }
    // The token, compared in constant time; never logged.
    if let Some(expected) = &ctx.token {
        let given = hello.token.as_deref().unwrap_or("");
        let ok: bool = given.len() == expected.len()
            && bool::from(given.as_bytes().ct_eq(expected.as_bytes()));
        if !ok {
            wr.write_all(&send_now(&refuse(
                ErrorCode::Unauthorized,
                if hello.token.is_none() {
                    "this server requires a token; none was given".to_string()
                } else {
                    "the token given is not the one this server requires".to_string()
                },
            )))
            .await?;
            tracing::warn!(name = %hello.client_name, role = ?hello.role, "refused: bad or missing token");
            anyhow::bail!("unauthorized");
        }
    }
    let connected = ctx.registry.lock().map(|r| r.len()).unwrap_or(0);
    if connected >= ctx.max_clients {
        wr.write_all(&send_now(&refuse(
            ErrorCode::Busy,
            format!(
                "{connected} clients connected, the most this server takes (max_clients = {})",
                ctx.max_clients
            ),
        )))
        .await?;
        anyhow::bail!("too many clients");
    }
    let id = ctx.next_id.fetch_add(1, Ordering::Relaxed);
    // One master at a time (the lock is released before any await).
    let decision = if hello.role == Role::Master {
        let mut master = ctx
            .master
            .lock()
            .map_err(|_| anyhow::anyhow!("master slot poisoned"))?;
        match (*master, ctx.master_policy) {
            (Some(holder), MasterPolicy::Refuse) => Err(holder),
            (Some(holder), MasterPolicy::TakeOver) => {
                *master = Some(id);
                Ok(Some(holder))
            }
            (None, _) => {
                *master = Some(id);
                Ok(None)
            }
        }
    } else {
        Ok(None)
    };
    match decision {
        Err(holder) => {
            wr.write_all(&send_now(&refuse(
                ErrorCode::MasterTaken,
                format!("client {holder} is the master and holds the tool; only one master at a time (master_policy = \"refuse\")"),
            )))
            .await?;
            anyhow::bail!("second master refused");
        }
        Ok(Some(holder)) => {
            let told = Arc::new(send_now(&error(
                None,
                ErrorCode::MasterTaken,
                format!("client {id} took over control of the tool; you are read-only now"),
            )));
            if let Ok(reg) = ctx.registry.lock() {
                if let Some(c) = reg.get(&holder) {
                    let _ = c.tx.try_send(told);
                }
            }
            tracing::info!(old = holder, new = id, "master taken over");
        }
        Ok(None) => {}
    }
    let (tx, mut rx) = mpsc::channel::<Arc<Vec<u8>>>(ctx.client_queue);
    let welcome = Output::Welcome(Welcome {
        version: PROTOCOL_VERSION,
        client_id: id,
        instance: ctx.instance.clone(),
        rate_hz: ctx.rate_hz,
        nodes: ctx.rest_positions.len() as u32,
        visual_vertices: ctx.visual_vertices,
    });
    if let Err(e) = wr.write_all(&send_now(&welcome)).await {
        // Gone before it was welcomed: it must not keep the master slot.
        if let Ok(mut m) = ctx.master.lock() {
            if *m == Some(id) {
                *m = None;
            }
        }
        return Err(e.into());
    }
    ctx.registry
        .lock()
        .map_err(|_| anyhow::anyhow!("registry poisoned"))?
        .insert(
            id,
            Client {
                subscription: None,
                nodes: Vec::new(),
                visual: false,
                tx: tx.clone(),
                dropped: 0,
                last_state: None,
            },
        );
    ctx.shared.clients.fetch_add(1, Ordering::Relaxed);
    tracing::info!(id, role = ?hello.role, name = %hello.client_name, "client connected");

    let writer = tokio::spawn(async move {
        while let Some(frame) = rx.recv().await {
            if wr.write_all(&frame).await.is_err() {
                break;
            }
            // Bye is the last frame a client gets.
            if frame.len() >= 5
                && decode::<Output>(&frame[4..])
                    .map(|o| o == Output::Bye)
                    .unwrap_or(false)
            {
                break;
            }
        }
        let _ = wr.shutdown().await;
    });

    // Per-client command rate: a token bucket holding one second's worth.
    let rate = ctx.max_commands_per_s;
    let mut bucket = rate;
    let mut refilled = tokio::time::Instant::now();
    let mut dropped_commands = 0u64;
    let mut last_told: Option<tokio::time::Instant> = None;
    let result = loop {
        let frame = tokio::select! {
            _ = shutdown.recv() => {
                // Bye is the last frame; wait a little for queue room.
                let bye = Arc::new(send_now(&Output::Bye));
                let _ = tokio::time::timeout(Duration::from_millis(200), tx.send(bye)).await;
                break Ok(());
            }
            f = read_frame(&mut rd, ctx.max_frame) => f,
        };
        let body = match frame {
            Ok(Some(b)) => b,
            Ok(None) => break Ok(()),
            Err(FrameError::Codec(e)) => {
                // The stream cannot be resynchronised past an oversize frame.
                let _ = tx
                    .send(Arc::new(send_now(&error(
                        None,
                        ErrorCode::FrameTooLarge,
                        e.to_string(),
                    ))))
                    .await;
                break Err(anyhow::anyhow!("{e}"));
            }
            Err(FrameError::Io(e)) => break Err(e.into()),
        };
        let now = tokio::time::Instant::now();
        bucket = (bucket + (now - refilled).as_secs_f64() * rate).min(rate);
        refilled = now;
        if bucket < 1.0 {
            // Over the rate: dropped and counted; told at most once a second.
            dropped_commands += 1;
            if last_told.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                last_told = Some(now);
                let told = error(
                    None,
                    ErrorCode::Busy,
                    format!(
                        "command rate above max_commands_per_s = {rate}: {dropped_commands} commands dropped so far"
                    ),
                );
                if tx.send(Arc::new(send_now(&told))).await.is_err() {
                    break Ok(());
                }
            }
            continue;
        }
        bucket -= 1.0;
        let reply = match decode::<Command>(&body) {
            Err(e) => Some(error(
                None,
                ErrorCode::BadFrame,
                format!("cannot decode command: {e}"),
            )),
            Ok(cmd) => handle(&ctx, id, hello.role, cmd),
        };
        if let Some(out) = reply {
            if tx.send(Arc::new(send_now(&out))).await.is_err() {
                break Ok(());
            }
        }
    };
    if let Ok(mut reg) = ctx.registry.lock() {
        reg.remove(&id);
    }
    if let Ok(mut m) = ctx.master.lock() {
        if *m == Some(id) {
            *m = None;
        }
    }
    ctx.shared.clients.fetch_sub(1, Ordering::Relaxed);
    drop(tx);
    let _ = tokio::time::timeout(Duration::from_millis(200), writer).await;
    tracing::info!(id, "client disconnected");
    result
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|c| c.is_finite())
}

/// Validates a command and queues it, or answers it directly.
fn handle(ctx: &Context, id: u64, role: Role, cmd: Command) -> Option<Output> {
    let controls = matches!(
        cmd,
        Command::ServoCp(_)
            | Command::ServoCf(_)
            | Command::ClearForces
            | Command::Pause
            | Command::Resume
            | Command::Reset
    );
    let seq = match &cmd {
        Command::ServoCp(c) => Some(c.seq),
        Command::ServoCf(c) => Some(c.seq),
        _ => None,
    };
    if controls && role != Role::Master {
        return Some(error(
            seq,
            ErrorCode::NotAllowed,
            format!("a {role:?} client may not send control commands; only a Master may"),
        ));
    }
    if controls {
        let holder = ctx.master.lock().ok().and_then(|m| *m);
        if holder != Some(id) {
            return Some(error(
                seq,
                ErrorCode::MasterTaken,
                format!(
                    "client {} holds control of the tool; this client is read-only",
                    holder.map_or("none".to_string(), |h| h.to_string())
                ),
            ));
        }
    }
    let n = ctx.rest_positions.len() as u32;
    let sim_cmd = match cmd {
        Command::ServoCp(p) => {
            if !finite(&p.position_m) || !finite(&p.orientation) {
                return Some(error(
                    seq,
                    ErrorCode::InvalidCommand,
                    format!("servo_cp {}: non-finite pose", p.seq),
                ));
            }
            let (lo, hi) = ctx.workspace;
            if (0..3).any(|k| p.position_m[k] < lo[k] || p.position_m[k] > hi[k]) {
                return Some(error(
                    seq,
                    ErrorCode::InvalidCommand,
                    format!(
                        "servo_cp {}: position {:?} m outside the workspace {:?}..{:?} m",
                        p.seq, p.position_m, lo, hi
                    ),
                ));
            }
            let qn = p.orientation.iter().map(|c| c * c).sum::<f64>().sqrt();
            if (qn - 1.0).abs() > 1e-3 {
                return Some(error(
                    seq,
                    ErrorCode::InvalidCommand,
                    format!(
                        "servo_cp {}: quaternion norm {qn}: expected a unit quaternion",
                        p.seq
                    ),
                ));
            }
            SimCommand::Pose {
                position: p.position_m,
                orientation: p.orientation,
            }
        }
        Command::ServoCf(f) => {
            if !finite(&f.force_n) {
                return Some(error(
                    seq,
                    ErrorCode::InvalidCommand,
                    format!("servo_cf {}: non-finite force", f.seq),
                ));
            }
            if let ForceTarget::SurfacePoint(p) = &f.target {
                if !finite(p) {
                    return Some(error(
                        seq,
                        ErrorCode::InvalidCommand,
                        format!("servo_cf {}: non-finite surface point", f.seq),
                    ));
                }
                let cmd = SimCommand::ForceAt {
                    point: *p,
                    total: f.force_n,
                };
                return match ctx.shared.commands.push(cmd) {
                    Ok(()) => None,
                    Err(_) => Some(error(
                        seq,
                        ErrorCode::Busy,
                        "command queue full; command dropped",
                    )),
                };
            }
            let list: Vec<u32> = match &f.target {
                ForceTarget::SurfacePoint(_) => unreachable!("handled above"),
                ForceTarget::Node(i) => vec![*i],
                ForceTarget::Nodes(v) => v.clone(),
                ForceTarget::NearestTo(p) => {
                    if !finite(p) {
                        return Some(error(
                            seq,
                            ErrorCode::InvalidCommand,
                            format!("servo_cf {}: non-finite point", f.seq),
                        ));
                    }
                    let d = |i: u32| {
                        let q = ctx.rest_positions[i as usize];
                        (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)
                    };
                    ctx.surface_nodes
                        .iter()
                        .copied()
                        .min_by(|&a, &b| d(a).total_cmp(&d(b)))
                        .into_iter()
                        .collect()
                }
            };
            if list.is_empty() || list.len() > MAX_FORCE_NODES {
                return Some(error(
                    seq,
                    ErrorCode::InvalidCommand,
                    format!(
                        "servo_cf {}: {} target nodes: expected 1 to {MAX_FORCE_NODES}",
                        f.seq,
                        list.len()
                    ),
                ));
            }
            if let Some(&bad) = list.iter().find(|&&i| i >= n) {
                return Some(error(
                    seq,
                    ErrorCode::InvalidCommand,
                    format!(
                        "servo_cf {}: node {bad} out of range; the mesh has {n} nodes",
                        f.seq
                    ),
                ));
            }
            let mut nodes = [0u32; MAX_FORCE_NODES];
            nodes[..list.len()].copy_from_slice(&list);
            SimCommand::Force {
                nodes,
                count: list.len(),
                total: f.force_n,
            }
        }
        Command::ClearForces => SimCommand::ClearForces,
        Command::Pause => SimCommand::Pause,
        Command::Resume => SimCommand::Resume,
        Command::Reset => SimCommand::Reset,
        Command::Subscribe(sub) => {
            let visual = matches!(
                sub.displacements.as_ref().map(|d| &d.nodes),
                Some(NodeSet::Visual)
            );
            let nodes: Vec<u32> = match sub.displacements.as_ref().map(|d| &d.nodes) {
                None => Vec::new(),
                Some(NodeSet::Visual) => {
                    if ctx.visual_vertices == 0 {
                        return Some(error(
                            None,
                            ErrorCode::InvalidCommand,
                            "subscribe: nodes = Visual, but the scene has no [visual] model",
                        ));
                    }
                    (0..ctx.visual_vertices).collect()
                }
                Some(NodeSet::All) => (0..n).collect(),
                Some(NodeSet::Surface) => ctx.surface_nodes.clone(),
                Some(NodeSet::List(v)) => {
                    if let Some(&bad) = v.iter().find(|&&i| i >= n) {
                        return Some(error(
                            None,
                            ErrorCode::InvalidCommand,
                            format!("subscribe: node {bad} out of range; the mesh has {n} nodes"),
                        ));
                    }
                    v.clone()
                }
            };
            if let Some(d) = &sub.displacements {
                if d.decimation == 0 || d.decimation > 100_000 {
                    return Some(error(
                        None,
                        ErrorCode::InvalidCommand,
                        format!(
                            "subscribe: decimation {}: expected 1 to 100000",
                            d.decimation
                        ),
                    ));
                }
            }
            if let Ok(mut reg) = ctx.registry.lock() {
                if let Some(c) = reg.get_mut(&id) {
                    c.subscription = Some(sub);
                    c.nodes = nodes;
                    c.visual = visual;
                    c.last_state = None;
                }
            }
            return None;
        }
        Command::Ping { seq } => return Some(Output::Pong { seq }),
        Command::GetScene => {
            return Some(decode::<Output>(&ctx.scene_frame[4..]).unwrap_or(Output::Bye))
        }
        Command::GetStats => {
            let latest = ctx.latest_stats.lock().ok().and_then(|s| s.clone());
            return latest.map(Output::Stats).or(Some(error(
                None,
                ErrorCode::Busy,
                "no statistics yet (the first second is not over)",
            )));
        }
    };
    match ctx.shared.commands.push(sim_cmd) {
        Ok(()) => None,
        Err(_) => Some(error(
            seq,
            ErrorCode::Busy,
            "command queue full; command dropped",
        )),
    }
}
