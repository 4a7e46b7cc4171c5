//! The handshake: a `Hello` within the timeout, the right magic and
//! version, the token, a free slot for the role, the master's lease; then
//! the `Welcome`, or a `Refused` naming why, and the connection closes.

use super::frame::FrameReader;
use super::Context;
use std::sync::Arc;
use tokio::io::AsyncWriteExt;
use tokio::net::tcp::OwnedWriteHalf;
use vesselsim_proto::codec::{decode, encode};
use vesselsim_proto::messages::{ErrorCode, ErrorReport, Hello, Output, Role, Welcome};
use vesselsim_proto::{MAGIC, PROTOCOL_VERSION};

/// The largest `Hello` read: a name and a token, never more. A client
/// that has not shaken hands holds no more memory than this.
pub const MAX_HELLO_BYTES: usize = 4096;

/// An admitted client.
pub struct Admitted {
    pub id: u64,
    pub hello: Hello,
}

fn refused(code: ErrorCode, message: String) -> Output {
    Output::Refused(ErrorReport {
        seq: None,
        code,
        message,
    })
}

/// Runs the handshake; `Err` after telling the client why it was refused.
pub async fn handshake(
    rd: &mut FrameReader,
    wr: &mut OwnedWriteHalf,
    ctx: &Context,
) -> anyhow::Result<Admitted> {
    let hello = match read_hello(rd, ctx).await {
        Ok(h) => h,
        Err((code, message)) => {
            let _ = write(wr, &refused(code, message.clone()), ctx).await;
            anyhow::bail!("handshake: {message}");
        }
    };
    if let Err((code, message)) = admit(&hello, ctx) {
        let _ = write(wr, &refused(code, message.clone()), ctx).await;
        let peer = wr.peer_addr().ok().map(|a| a.ip());
        if code == ErrorCode::Unauthorized {
            if let Some(held_back) = crate::log_gate::WARNINGS.admit(peer) {
                tracing::warn!(name = %hello.client_name, role = ?hello.role, ?peer, held_back, "refused: bad or missing token");
            }
        }
        anyhow::bail!("refused: {message}");
    }
    let id = ctx
        .next_id
        .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let shm_key = match claim_tool(&hello, id, ctx) {
        Ok(key) => key,
        Err(message) => {
            let _ = write(wr, &refused(ErrorCode::MasterTaken, message.clone()), ctx).await;
            anyhow::bail!("{message}");
        }
    };
    let welcome = Output::Welcome(Welcome {
        version: PROTOCOL_VERSION,
        client_id: id,
        instance: ctx.instance.clone(),
        rate_hz: ctx.rate_hz,
        nodes: ctx.path.limits.nodes,
        visual_vertices: ctx.path.limits.visual_vertices,
        shm_key,
    });
    if let Err(e) = write(wr, &welcome, ctx).await {
        // Gone before it was welcomed: it must not keep the master's lease.
        ctx.path.client_gone(id);
        return Err(e.into());
    }
    Ok(Admitted { id, hello })
}

async fn write(wr: &mut OwnedWriteHalf, out: &Output, ctx: &Context) -> std::io::Result<()> {
    wr.write_all(&super::reply_frame(out, ctx.max_frame)).await
}

async fn read_hello(rd: &mut FrameReader, ctx: &Context) -> Result<Hello, (ErrorCode, String)> {
    let read = tokio::time::timeout(ctx.handshake_timeout, rd.next(MAX_HELLO_BYTES)).await;
    let body = match read {
        Err(_) => {
            return Err((
                ErrorCode::HandshakeExpected,
                "no Hello within the handshake timeout".into(),
            ))
        }
        Ok(Err(e)) => return Err((ErrorCode::FrameTooLarge, format!("handshake: {e}"))),
        Ok(Ok(None)) => {
            return Err((
                ErrorCode::HandshakeExpected,
                "closed before the handshake".into(),
            ))
        }
        Ok(Ok(Some(body))) => body,
    };
    let hello: Hello = decode(&body).map_err(|e| {
        (
            ErrorCode::HandshakeExpected,
            format!("expected a Hello frame: {e}"),
        )
    })?;
    if hello.magic != MAGIC {
        return Err((
            ErrorCode::BadMagic,
            format!("magic {:?}: expected {:?}", hello.magic, MAGIC),
        ));
    }
    if hello.version != PROTOCOL_VERSION {
        return Err((
            ErrorCode::BadVersion,
            format!(
                "protocol version {}: this server speaks {}",
                hello.version, PROTOCOL_VERSION
            ),
        ));
    }
    Ok(hello)
}

/// The token (compared in constant time, never logged) and a free slot:
/// observers and renderers never take the last two, so a master and a
/// haptic loop always get in.
fn admit(hello: &Hello, ctx: &Context) -> Result<(), (ErrorCode, String)> {
    if let Some(expected) = &ctx.token {
        let given = hello.token.as_deref().unwrap_or("");
        if !crate::control::token_matches(expected, given) {
            return Err((
                ErrorCode::Unauthorized,
                if hello.token.is_none() {
                    "this server requires a token; none was given".to_string()
                } else {
                    "the token given is not the one this server requires".to_string()
                },
            ));
        }
    }
    let (total, same_class) = ctx.registry.lock().map_or((0, 0), |r| {
        let class = slot_class(hello.role);
        (
            r.len(),
            r.values().filter(|c| slot_class(c.role) >= class).count(),
        )
    });
    let limit = ctx.max_clients - reserved_above(hello.role);
    if total >= ctx.max_clients || same_class >= limit {
        return Err((
            ErrorCode::Busy,
            format!(
                "{total} clients connected: no slot left for a {:?} (max_clients = {}; the last {} kept for a master and a haptic loop)",
                hello.role,
                ctx.max_clients,
                RESERVED_SLOTS
            ),
        ));
    }
    Ok(())
}

/// Slots kept from observers and renderers: one for the master, one for a
/// haptic loop.
pub const RESERVED_SLOTS: usize = 2;

/// 0 master, 1 haptic, 2 everyone else: a class may use the slots no
/// higher class keeps.
fn slot_class(role: Role) -> u8 {
    match role {
        Role::Master => 0,
        Role::Haptic => 1,
        Role::Renderer | Role::Observer => 2,
    }
}

fn reserved_above(role: Role) -> usize {
    match role {
        Role::Master => 0,
        Role::Haptic => 1,
        Role::Renderer | Role::Observer => RESERVED_SLOTS,
    }
}

/// A master takes the tool's lease (its shared-memory key); `Err` when
/// another holds it and the policy is to refuse.
fn claim_tool(hello: &Hello, id: u64, ctx: &Context) -> Result<u64, String> {
    if hello.role != Role::Master {
        return Ok(0);
    }
    let (lease, from) = ctx
        .path
        .control
        .take_tool(id, "a TCP client")
        .map_err(|r| r.message)?;
    if let Some(from) = from {
        let told = Output::Error(ErrorReport {
            seq: None,
            code: ErrorCode::MasterTaken,
            message: format!("client {id} took over control of the tool; you are read-only now"),
        });
        if let (Ok(frame), Ok(reg)) = (encode(&told, ctx.max_frame), ctx.registry.lock()) {
            if let Some(c) = reg.get(&from) {
                let _ = c.tx.try_send(Arc::new(frame));
            }
        }
    }
    Ok(lease.shm_key)
}
