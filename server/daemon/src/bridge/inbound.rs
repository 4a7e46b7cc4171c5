//! Commands that arrive over Zenoh, on `vesselsim/<instance>/command`:
//! JSON `{"key": "<hex>", "seq": n, "command": {"type": …}}` (the command
//! as [`crate::json_command`] reads it). The key is the one a claim
//! answered with; it names the master, and a command without the current
//! master's key does not control the tool. From there each command takes
//! the one [`CommandPath`] every transport's commands take; a refusal is
//! published on `refusals` with the client, the sequence number, the code
//! and the reason.

use super::feed::Outbound;
use crate::command::{over_rate, Caller, CommandPath, Refusal, TokenBucket, Transport};
use crate::json_command::JsonCommand;
use serde::Deserialize;
use std::collections::HashMap;
use std::sync::mpsc::SyncSender;
use std::sync::{Arc, Mutex};
use vesselsim_proto::bridge::BridgeKeys;
use vesselsim_proto::messages::{ErrorCode, Role};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Envelope {
    key: Option<String>,
    #[serde(default)]
    seq: u64,
    command: JsonCommand,
}

pub struct Inbound {
    path: Arc<CommandPath>,
    keys: BridgeKeys,
    rate: f64,
    /// Per master.
    buckets: Mutex<HashMap<Option<u64>, TokenBucket>>,
    /// Refusals of senders without the master's key (unreadable, keyless,
    /// a stale key) published at most this often, all of them together:
    /// a flood of them must not crowd the frames out of the bridge's queue.
    anonymous_told: Mutex<TokenBucket>,
    out: SyncSender<Outbound>,
}

/// Refusals a second published for senders without the master's key.
const ANONYMOUS_REFUSALS_PER_S: f64 = 20.0;

impl Inbound {
    pub fn new(
        path: Arc<CommandPath>,
        keys: BridgeKeys,
        rate: f64,
        out: SyncSender<Outbound>,
    ) -> Inbound {
        Inbound {
            path,
            keys,
            rate,
            buckets: Mutex::default(),
            anonymous_told: Mutex::new(TokenBucket::new(ANONYMOUS_REFUSALS_PER_S)),
            out,
        }
    }

    /// One sample on `command`: submitted, or its refusal published.
    pub fn on_sample(&self, payload: &[u8]) {
        let (caller, refusal) = match self.handle(payload) {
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

    fn handle(&self, payload: &[u8]) -> Result<(), (Caller, Refusal)> {
        let anonymous = Caller {
            transport: Transport::Zenoh,
            client: None,
            role: Role::Observer,
        };
        let refuse = |code, message: String, seq: Option<u64>| Refusal { seq, code, message };
        let env: Envelope = serde_json::from_slice(payload).map_err(|e| {
            let why = format!(
                "cannot read the command on {}: {e}; expected {{\"key\": …, \"seq\": …, \"command\": {{\"type\": …}}}}",
                self.keys.command
            );
            (anonymous, refuse(ErrorCode::BadFrame, why, None))
        })?;
        let seq = Some(env.seq);
        let caller = self
            .caller(env.key.as_deref())
            .map_err(|why| (anonymous, refuse(ErrorCode::NotAllowed, why, seq)))?;
        if !self.take(caller.client) {
            return Err((caller, over_rate(seq, self.rate)));
        }
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0.0, |d| d.as_secs_f64());
        let cmd = env
            .command
            .into_command(env.seq, now)
            .map_err(|why| (caller, refuse(ErrorCode::InvalidCommand, why, seq)))?;
        self.path.submit(&caller, &cmd).map_err(|r| (caller, r))
    }

    /// The master whose key `key` is; every command here controls the
    /// tool, so one without it is refused with how to get one.
    fn caller(&self, key: Option<&str>) -> Result<Caller, String> {
        let claim = &self.keys.claim;
        let Some(key) = key else {
            return Err(format!("a command without the master's key may not control the tool; claim it with a query on {claim} and send its \"key\""));
        };
        let master = u64::from_str_radix(key, 16)
            .ok()
            .and_then(|k| self.path.control.by_key(k));
        match master {
            Some(id) => Ok(Caller {
                transport: Transport::Zenoh,
                client: Some(id),
                role: Role::Master,
            }),
            None => Err(format!("the key {key:?} does not hold the tool (never given, or its lease ended); claim again with a query on {claim}")),
        }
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
