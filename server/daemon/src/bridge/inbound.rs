//! Commands that arrive over Zenoh, on `vesselsim/<instance>/command`:
//! JSON `{"client": id, "seq": n, "command": {"type": …}}` (the command as
//! [`crate::json_command`] reads it; without `command`, a keepalive),
//! signed: the sample's attachment is
//! the MAC of the payload's bytes under the secret the claim answered with
//! ([`super::auth`]). A command that is not the master's own — unsigned,
//! forged, edited, replayed — does not control the tool. From there each
//! command takes the one [`CommandPath`] every transport's commands take; a
//! refusal is published on `refusals` with the client, the sequence number,
//! the code and the reason.

use super::claim::Leases;
use super::feed::Outbound;
use crate::command::{over_rate, Caller, CommandPath, Refusal, Transport};
use crate::json_command::JsonCommand;
use crate::rate::TokenBucket;
use serde::Deserialize;
use std::collections::HashMap;
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex};
use vesselsim_proto::bridge::BridgeKeys;
use vesselsim_proto::messages::{ErrorCode, Role};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Envelope {
    client: Option<u64>,
    /// Required: a master that left it out would have its first command
    /// taken and every later one refused as a replay.
    seq: u64,
    /// None: a keepalive, signed like a command (see [`super::claim`]).
    command: Option<JsonCommand>,
}

/// The most a command's payload may be: a pose, a force, a few fields.
pub const MAX_COMMAND_BYTES: usize = 16 * 1024;

pub struct Inbound {
    path: Arc<CommandPath>,
    leases: Arc<Leases>,
    keys: BridgeKeys,
    rate: f64,
    /// Per master.
    buckets: Mutex<HashMap<Option<u64>, TokenBucket>>,
    /// Refusals of commands that are no master's own (unreadable, unsigned,
    /// forged, replayed, a lease that ended) published at most this often,
    /// all of them together: a flood of them must not crowd the frames out
    /// of the bridge's queue.
    anonymous_told: Mutex<TokenBucket>,
    out: SyncSender<Outbound>,
}

/// Refusals a second published for commands that are no master's own.
const ANONYMOUS_REFUSALS_PER_S: f64 = 20.0;

impl Inbound {
    pub fn new(
        path: Arc<CommandPath>,
        leases: Arc<Leases>,
        keys: BridgeKeys,
        rate: f64,
        out: SyncSender<Outbound>,
    ) -> Inbound {
        Inbound {
            path,
            leases,
            keys,
            rate,
            buckets: Mutex::default(),
            anonymous_told: Mutex::new(TokenBucket::new(ANONYMOUS_REFUSALS_PER_S)),
            out,
        }
    }

    /// One sample on `command`, with its attachment: submitted, or its
    /// refusal published.
    pub fn on_sample(&self, payload: &[u8], mac: Option<&[u8]>) {
        let (caller, refusal) = match self.handle(payload, mac) {
            Ok(()) => return,
            Err(e) => e,
        };
        // Logged always (the log holds back repeats itself).
        let r = self.path.refused(&caller, refusal);
        if caller.client.is_none()
            && !self
                .anonymous_told
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .take()
        {
            return;
        }
        let told = serde_json::json!({
            "client": caller.client,
            "seq": r.seq,
            "code": format!("{:?}", r.code),
            "message": r.message,
        });
        // Refusals share the bridge's queue: never waited on here.
        let _ = self.out.try_send(Outbound::Refusal(told.to_string()));
    }

    fn handle(&self, payload: &[u8], mac: Option<&[u8]>) -> Result<(), (Caller, Refusal)> {
        let anonymous = Caller {
            transport: Transport::Zenoh,
            client: None,
            role: Role::Observer,
        };
        let refuse = |code, message: String, seq: Option<u64>| Refusal { seq, code, message };
        if payload.len() > MAX_COMMAND_BYTES {
            let why = format!(
                "the command on {} is {} bytes; at most {MAX_COMMAND_BYTES}",
                self.keys.command,
                payload.len()
            );
            return Err((anonymous, refuse(ErrorCode::FrameTooLarge, why, None)));
        }
        let env: Envelope = serde_json::from_slice(payload).map_err(|e| {
            let why = format!(
                "cannot read the command on {}: {e}; expected {{\"client\": …, \"seq\": …, \"command\": {{\"type\": …}}}}",
                self.keys.command
            );
            (anonymous, refuse(ErrorCode::BadFrame, why, None))
        })?;
        let seq = Some(env.seq);
        let caller = self
            .caller(env.client, env.seq, payload, mac)
            .map_err(|why| (anonymous, refuse(ErrorCode::NotAllowed, why, seq)))?;
        if !self.take(caller.client) {
            return Err((caller, over_rate(seq, self.rate)));
        }
        let Some(command) = env.command else {
            return Ok(());
        };
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let cmd = command
            .into_command(env.seq, now)
            .map_err(|why| (caller, refuse(ErrorCode::InvalidCommand, why, seq)))?;
        self.path.submit(&caller, &cmd).map_err(|r| (caller, r))
    }

    /// The Zenoh master that signed this command; every command here
    /// controls the tool, so one that is not a master's own is refused
    /// with how to become one.
    fn caller(
        &self,
        client: Option<u64>,
        seq: u64,
        payload: &[u8],
        mac: Option<&[u8]>,
    ) -> Result<Caller, String> {
        let claim = &self.keys.claim;
        let (Some(client), Some(mac)) = (client, mac) else {
            return Err(format!("an unsigned command may not control the tool; claim it with a query on {claim}, then send your \"client\" id in the command and, as the sample's attachment, HMAC-SHA256 of the payload under the claim's \"secret\" in hex"));
        };
        self.leases.admit(client, seq, payload, mac)?;
        Ok(Caller {
            transport: Transport::Zenoh,
            client: Some(client),
            role: Role::Master,
        })
    }

    fn take(&self, client: Option<u64>) -> bool {
        let mut b = self.buckets.lock().unwrap_or_else(|p| p.into_inner());
        if b.len() > 1024 {
            // Leases come and go; their buckets need not stay.
            b.retain(|k, _| *k == self.path.control.holder());
        }
        b.entry(client)
            .or_insert_with(|| TokenBucket::new(self.rate))
            .take()
    }
}
