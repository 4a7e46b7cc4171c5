//! What a TCP client's commands do. Control commands go through the one
//! [`crate::command::CommandPath`] shared memory uses too; the rest are
//! the session's own: a subscription (checked by
//! [`crate::command::check_subscription`]), a ping, the cached scene
//! frame, the latest statistics.

use super::Context;
use crate::command::{self, Caller, Refusal};
use std::sync::Arc;
use vesselsim_proto::messages::{
    Command, ErrorCode, ErrorReport, NodeSet, Output, Role, Subscribe,
};

/// What the client is sent back, if anything.
pub enum Reply {
    Output(Box<Output>),
    /// A frame encoded before (the scene), sent as it is.
    Frame(Arc<Vec<u8>>),
}

impl Reply {
    pub fn encode(self, max_frame: usize) -> Arc<Vec<u8>> {
        match self {
            Reply::Frame(f) => f,
            Reply::Output(out) => Arc::new(super::reply_frame(&out, max_frame)),
        }
    }
}

pub fn error(r: Refusal) -> Reply {
    Reply::Output(Box::new(Output::Error(ErrorReport {
        seq: r.seq,
        code: r.code,
        message: r.message,
    })))
}

/// Handles one decoded command of client `caller`.
pub fn handle(ctx: &Context, caller: &Caller, cmd: Command) -> Option<Reply> {
    // A master's every frame is its heartbeat (the client library pings
    // when it has nothing else to send); a control command is heard by the
    // command path itself, as on every transport.
    if let (Role::Master, Some(id), false) = (caller.role, caller.client, command::is_control(&cmd))
    {
        ctx.path.heard(id);
    }
    match cmd {
        Command::Subscribe(sub) => subscribe(ctx, caller, sub),
        Command::Ping { seq } => Some(Reply::Output(Box::new(Output::Pong { seq }))),
        Command::GetScene => Some(Reply::Frame(ctx.scene_frame.clone())),
        Command::GetStats => Some(get_stats(ctx)),
        control => ctx.path.submit(caller, &control).err().map(error),
    }
}

fn subscribe(ctx: &Context, caller: &Caller, sub: Subscribe) -> Option<Reply> {
    let nodes =
        match command::check_subscription(&sub, &ctx.path.limits, &ctx.path.scene.surface_nodes) {
            Ok(n) => n,
            Err(r) => return Some(error(ctx.path.refused(caller, r))),
        };
    let visual = matches!(
        sub.displacements.as_ref().map(|d| &d.nodes),
        Some(NodeSet::Visual)
    );
    if let (Ok(mut reg), Some(id)) = (ctx.registry.lock(), caller.client) {
        if let Some(c) = reg.get_mut(&id) {
            c.subscription = Some(sub);
            c.nodes = nodes;
            c.visual = visual;
            c.last_state = None;
        }
    }
    None
}

fn get_stats(ctx: &Context) -> Reply {
    let latest = ctx.latest_stats.lock().ok().and_then(|s| s.clone());
    Reply::Output(Box::new(match latest {
        Some(s) => Output::Stats(s),
        None => Output::Error(ErrorReport {
            seq: None,
            code: ErrorCode::Busy,
            message: "no statistics yet (the first second is not over)".into(),
        }),
    }))
}
