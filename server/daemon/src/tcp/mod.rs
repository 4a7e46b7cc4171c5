//! The TCP transport (tokio): the accept loop and one task pair per client
//! — a reader that runs the handshake ([`handshake`]), reads frames
//! ([`frame`]) and hands each command to [`cmd::handle`], and a writer that
//! drains the client's bounded frame queue into its socket. A client that
//! misbehaves gets an error (or is dropped); nothing it does reaches
//! another client or the loop. What one client can hold is bounded: a
//! `Hello` of [`handshake::MAX_HELLO_BYTES`] before the handshake, one
//! command frame of `max_command_frame` bytes after it, `client_queue`
//! frames on the way out.

mod cmd;
mod frame;
mod handshake;

pub use handshake::RESERVED_SLOTS;

use crate::command::{over_rate, Caller, CommandPath, Transport};
use crate::publish::{Client, LatestStats, Registry};
use crate::rate::TokenBucket;
use crate::shared::Shared;
use frame::{FrameError, FrameReader};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{broadcast, mpsc};
use vesselsim_proto::codec::{decode, encode};
use vesselsim_proto::messages::{Command, ErrorCode, ErrorReport, Output, Role};

/// What every connection needs to know.
pub struct Context {
    pub shared: Arc<Shared>,
    pub path: Arc<CommandPath>,
    pub registry: Registry,
    pub latest_stats: LatestStats,
    pub instance: String,
    pub rate_hz: f64,
    /// The largest frame sent (the scene is the largest).
    pub max_frame: usize,
    /// The largest command frame read: a subscription listing every node.
    pub max_command_frame: usize,
    pub client_queue: usize,
    pub handshake_timeout: Duration,
    /// A client with no subscription that sends nothing for this long, or
    /// whose socket takes nothing for this long, is closed.
    pub idle_timeout: Duration,
    /// The token clients must present, when one is configured.
    pub token: Option<String>,
    pub max_clients: usize,
    /// Commands a client may send per second (a one-second burst).
    pub max_commands_per_s: f64,
    /// The encoded `Output::Scene`, built once and sent as it is.
    pub scene_frame: Arc<Vec<u8>>,
    /// The encoded `Output::Bye`: the writer stops after sending this very
    /// frame, without decoding what it sends.
    pub bye_frame: Arc<Vec<u8>>,
    /// Client ids, shared with OpenIGTLink: the tool's lease names one.
    pub next_id: Arc<AtomicU64>,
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
                Err(e) => {
                    // Out of file descriptors, say: pause rather than spin
                    // the runtime that carries the haptic stream.
                    tracing::warn!("accept failed: {e}");
                    tokio::time::sleep(std::time::Duration::from_millis(100)).await;
                }
            },
        }
    }
}

async fn connection(
    stream: TcpStream,
    ctx: Arc<Context>,
    shutdown: broadcast::Receiver<()>,
) -> anyhow::Result<()> {
    stream.set_nodelay(true)?;
    let (rd, mut wr) = stream.into_split();
    let mut rd = FrameReader::new(rd);
    let admitted = handshake::handshake(&mut rd, &mut wr, &ctx).await?;
    let (id, role) = (admitted.id, admitted.hello.role);
    let (tx, rx) = mpsc::channel::<Arc<Vec<u8>>>(ctx.client_queue);
    if let Ok(mut reg) = ctx.registry.lock() {
        reg.insert(
            id,
            Client {
                role,
                subscription: None,
                nodes: Vec::new(),
                visual: false,
                tx: tx.clone(),
                dropped: 0,
                last_state: None,
            },
        );
    }
    ctx.shared.clients.fetch_add(1, Ordering::Relaxed);
    tracing::info!(id, role = ?role, name = %admitted.hello.client_name, "client connected");
    let writer = tokio::spawn(write_frames(
        wr,
        rx,
        ctx.bye_frame.clone(),
        ctx.idle_timeout,
    ));
    let caller = Caller {
        transport: Transport::Tcp,
        client: Some(id),
        role,
    };
    let result = read_commands(&mut rd, &ctx, &caller, &tx, shutdown).await;
    if let Ok(mut reg) = ctx.registry.lock() {
        reg.remove(&id);
    }
    ctx.path.client_gone(id);
    ctx.shared.clients.fetch_sub(1, Ordering::Relaxed);
    drop(tx);
    let _ = tokio::time::timeout(Duration::from_millis(200), writer).await;
    tracing::info!(id, "client disconnected");
    result
}

/// The writer: frames from the client's queue into its socket, until the
/// queue closes, the `Bye` frame went out, or the socket took nothing for
/// `stall` (a client that stopped reading).
async fn write_frames(
    mut wr: tokio::net::tcp::OwnedWriteHalf,
    mut rx: mpsc::Receiver<Arc<Vec<u8>>>,
    bye: Arc<Vec<u8>>,
    stall: Duration,
) {
    while let Some(frame) = rx.recv().await {
        // Most frames fit the socket's buffer at once: written without a
        // timer. Only a frame the socket cannot take now waits, and no
        // longer than `stall`.
        let sent = match wr.try_write(&frame) {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => 0,
            Err(_) => break,
        };
        if sent < frame.len() {
            match tokio::time::timeout(stall, wr.write_all(&frame[sent..])).await {
                Ok(Ok(())) => {}
                Ok(Err(_)) => break,
                Err(_) => {
                    tracing::info!("a client's socket took nothing for {stall:?}: closed");
                    break;
                }
            }
        }
        if Arc::ptr_eq(&frame, &bye) {
            break;
        }
    }
    let _ = wr.shutdown().await;
}

fn error_frame(ctx: &Context, seq: Option<u64>, code: ErrorCode, message: String) -> Arc<Vec<u8>> {
    let out = Output::Error(ErrorReport { seq, code, message });
    Arc::new(reply_frame(&out, ctx.max_frame))
}

/// A reply as one frame. A reply that cannot be encoded (larger than the
/// frame limit) is logged with its cause and replaced by an error saying
/// so, never sent as an empty or partial frame.
pub(crate) fn reply_frame(out: &Output, max_frame: usize) -> Vec<u8> {
    match encode(out, max_frame) {
        Ok(frame) => frame,
        Err(e) => {
            tracing::error!("a reply could not be encoded: {e}");
            let report = Output::Error(ErrorReport {
                seq: None,
                code: ErrorCode::FrameTooLarge,
                message: format!("the server's reply could not be encoded: {e}"),
            });
            // A short report, under any frame limit a config may set.
            encode(&report, usize::MAX).unwrap_or_else(|e| {
                tracing::error!("an error report could not be encoded: {e}");
                Vec::new()
            })
        }
    }
}

/// The reader: one frame at a time, each command handled in turn, until
/// the client leaves, errs, idles or the server shuts down.
async fn read_commands(
    rd: &mut FrameReader,
    ctx: &Context,
    caller: &Caller,
    tx: &mpsc::Sender<Arc<Vec<u8>>>,
    mut shutdown: broadcast::Receiver<()>,
) -> anyhow::Result<()> {
    let mut bucket = TokenBucket::new(ctx.max_commands_per_s);
    let mut dropped_commands = 0u64;
    let mut last_told: Option<tokio::time::Instant> = None;
    loop {
        let frame = tokio::select! {
            _ = shutdown.recv() => {
                // Bye is the last frame; wait a little for queue room.
                let _ = tokio::time::timeout(Duration::from_millis(200), tx.send(ctx.bye_frame.clone())).await;
                return Ok(());
            }
            f = tokio::time::timeout(ctx.idle_timeout, rd.next(ctx.max_command_frame)) => f,
        };
        let body = match frame {
            Err(_) if is_idle(ctx, caller) => {
                let told = format!(
                    "idle: nothing sent for {:?} and no subscription (idle_timeout_s); closed",
                    ctx.idle_timeout
                );
                let _ = tx
                    .send(error_frame(ctx, None, ErrorCode::Busy, told.clone()))
                    .await;
                anyhow::bail!("{told}");
            }
            Err(_) => continue,
            Ok(Ok(Some(b))) => b,
            Ok(Ok(None)) => return Ok(()),
            Ok(Err(FrameError::Codec(e))) => {
                // The stream cannot be resynchronised past an oversize frame.
                let r = ctx.path.refused(
                    caller,
                    crate::command::Refusal {
                        seq: None,
                        code: ErrorCode::FrameTooLarge,
                        message: e.to_string(),
                    },
                );
                let _ = tx.send(error_frame(ctx, None, r.code, r.message)).await;
                anyhow::bail!("{e}");
            }
            Ok(Err(FrameError::Io(e))) => return Err(e.into()),
        };
        if !bucket.take() {
            // Over the rate: dropped, logged, told at most once a second.
            dropped_commands += 1;
            let r = ctx.path.refused(caller, over_rate(None, bucket.rate));
            let now = tokio::time::Instant::now();
            if last_told.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                last_told = Some(now);
                let told = format!("{}; {dropped_commands} commands dropped so far", r.message);
                if tx.send(error_frame(ctx, None, r.code, told)).await.is_err() {
                    return Ok(());
                }
            }
            continue;
        }
        let reply = match decode::<Command>(&body) {
            Err(e) => Some(cmd::error(ctx.path.refused(
                caller,
                crate::command::Refusal {
                    seq: None,
                    code: ErrorCode::BadFrame,
                    message: format!("cannot decode command: {e}"),
                },
            ))),
            Ok(c) => cmd::handle(ctx, caller, c),
        };
        if let Some(reply) = reply {
            if tx.send(reply.encode(ctx.max_frame)).await.is_err() {
                return Ok(());
            }
        }
    }
}

/// A client is idle when it has no subscription: it neither commands nor
/// listens (a master holding still keeps its slot).
fn is_idle(ctx: &Context, caller: &Caller) -> bool {
    if caller.role == Role::Master {
        return false;
    }
    let Some(id) = caller.client else {
        return true;
    };
    ctx.registry
        .lock()
        .map(|r| r.get(&id).is_none_or(|c| c.subscription.is_none()))
        .unwrap_or(true)
}
