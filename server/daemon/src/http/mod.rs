//! The browser viewer: `vesseld serve --http ADDR` serves one page, its
//! script embedded in the binary (no CDN, no library), and a WebSocket
//! (`/ws`) that streams the display feed — the deforming surface at
//! `display_hz`, the tool, its force, sim time, step times and overruns,
//! and the server's state with a fault's reason. The page is read-only:
//! it sends no command. With a token configured, the WebSocket is opened
//! only with it (`/?token=…`, passed on by the page), compared in constant
//! time as TCP's is.

mod frame;

pub use frame::scene_message;

use crate::display::{DisplayFrame, DisplaySender};
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Query, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;
use tokio::net::TcpListener;
use tokio::sync::broadcast;
use vesselsim_proto::messages::ServerState;

const INDEX_HTML: &str = include_str!("page/index.html");
const VIEWER_JS: &str = include_str!("page/viewer.js");

/// What every viewer shares.
pub struct HttpContext {
    pub display: Arc<DisplaySender>,
    /// The scene message, built once.
    pub scene: String,
    pub token: Option<String>,
    /// A socket that takes nothing for this long is closed.
    pub stall: Duration,
    pub shutdown: broadcast::Sender<()>,
}

/// Serves the page and the stream until `shutdown` fires.
pub async fn serve(listener: TcpListener, ctx: Arc<HttpContext>) {
    let mut stop = ctx.shutdown.subscribe();
    let app = Router::new()
        .route("/", get(index))
        .route("/viewer.js", get(viewer_js))
        .route("/ws", get(ws))
        .with_state(ctx);
    let served = axum::serve(listener, app)
        .with_graceful_shutdown(async move {
            let _ = stop.recv().await;
        })
        .await;
    if let Err(e) = served {
        tracing::error!("the viewer's HTTP server stopped: {e}");
    }
}

async fn index() -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        INDEX_HTML,
    )
        .into_response()
}

async fn viewer_js() -> Response {
    (
        [(header::CONTENT_TYPE, "text/javascript; charset=utf-8")],
        VIEWER_JS,
    )
        .into_response()
}

/// The token check: none required, or the one given in the query.
fn authorised(ctx: &HttpContext, given: Option<&String>) -> Result<(), &'static str> {
    let Some(expected) = &ctx.token else {
        return Ok(());
    };
    let Some(given) = given else {
        return Err("this server requires a token: open the page as /?token=…");
    };
    let same: bool = subtle::ConstantTimeEq::ct_eq(given.as_bytes(), expected.as_bytes()).into();
    if same {
        Ok(())
    } else {
        Err("the token given is not the one this server requires")
    }
}

async fn ws(
    upgrade: WebSocketUpgrade,
    Query(query): Query<HashMap<String, String>>,
    State(ctx): State<Arc<HttpContext>>,
) -> Response {
    if let Err(why) = authorised(&ctx, query.get("token")) {
        tracing::warn!("viewer refused: {why}");
        return (StatusCode::UNAUTHORIZED, why).into_response();
    }
    // The page sends nothing but pings and a close: small messages only.
    upgrade
        .max_message_size(4096)
        .on_upgrade(move |socket| viewer(socket, ctx))
}

/// One viewer: the scene, then the newest frame whenever there is one,
/// until it closes, stalls, or the server shuts down.
async fn viewer(mut socket: WebSocket, ctx: Arc<HttpContext>) {
    tracing::info!("viewer connected");
    let mut stop = ctx.shutdown.subscribe();
    let mut frames = ctx.display.subscribe();
    frames.mark_changed();
    let mut last_state: Option<ServerState> = None;
    if send(
        &mut socket,
        Message::Text(ctx.scene.clone().into()),
        ctx.stall,
    )
    .await
    .is_err()
    {
        return;
    }
    loop {
        tokio::select! {
            _ = stop.recv() => {
                let _ = send(&mut socket, Message::Close(None), ctx.stall).await;
                break;
            }
            incoming = socket.recv() => match incoming {
                None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break,
                Some(Ok(_)) => {}
            },
            changed = frames.changed() => {
                if changed.is_err() {
                    break;
                }
                let frame = frames.borrow_and_update().clone();
                if let Some(f) = frame {
                    if send_frame(&mut socket, &f, &mut last_state, ctx.stall).await.is_err() {
                        break;
                    }
                }
            }
        }
    }
    tracing::info!("viewer disconnected");
}

async fn send_frame(
    socket: &mut WebSocket,
    f: &DisplayFrame,
    last_state: &mut Option<ServerState>,
    stall: Duration,
) -> Result<(), ()> {
    if *last_state != Some(f.state) {
        *last_state = Some(f.state);
        send(socket, Message::Text(frame::state_message(f).into()), stall).await?;
    }
    send(socket, Message::Binary(frame::frame_bytes(f).into()), stall).await
}

async fn send(socket: &mut WebSocket, m: Message, stall: Duration) -> Result<(), ()> {
    match tokio::time::timeout(stall, socket.send(m)).await {
        Ok(Ok(())) => Ok(()),
        Ok(Err(_)) => Err(()),
        Err(_) => {
            tracing::info!("a viewer's socket took nothing for {stall:?}: closed");
            Err(())
        }
    }
}
