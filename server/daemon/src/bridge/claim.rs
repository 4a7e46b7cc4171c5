//! Who holds the tool over Zenoh. Zenoh has no connection to end, so a
//! master is admitted by a query on `claim` (its token checked, the tool
//! taken under `master_policy` as every transport's master takes it) and
//! answered with its client id and the secret its commands are signed with
//! ([`super::auth`]). It holds the tool while two things last:
//!
//! - its liveliness token `master/<client>/<nonce>`: when the token goes
//!   (undeclared, the session closed, the host silent past Zenoh's lease)
//!   the tool is released at once, as when a TCP master disconnects; a
//!   master that declares none within [`GRACE`] loses the tool;
//! - its signature: a master that signs nothing (a command, or a
//!   keepalive: `{"client", "seq"}` with no command) for `master_silence_s`
//!   loses the tool by the lease rule every transport's master lives by
//!   ([`crate::control`]): only a signed sample counts as the master heard.
//!   The token alone cannot be trusted with it: every peer that
//!   subscribes to liveliness on `master/**` sees its name and could
//!   declare it too, and then Zenoh never reports it gone, leaving a dead
//!   master's last pose or force applied; only the master can sign.

use super::auth::CommandKey;
use crate::command::{Caller, CommandPath, Refusal, Transport};
use serde::Deserialize;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vesselsim_proto::bridge::BridgeKeys;
use vesselsim_proto::messages::{ErrorCode, Role};

/// How long a new master has to declare its liveliness token.
pub const GRACE: Duration = Duration::from_secs(5);
/// What a client asks the `claim` queryable with.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClaimRequest {
    /// Who it is, for the log.
    #[serde(default)]
    pub name: String,
    /// The server's token, when it requires one.
    pub token: Option<String>,
}

/// A lease taken over Zenoh: while its token lives and its master signs.
#[derive(Debug, Clone)]
struct Watched {
    /// Declare the token by then (none once seen).
    deadline: Option<Instant>,
    /// The liveliness token it was told to declare.
    token: String,
    /// What its commands are signed with.
    key: CommandKey,
}

/// The most a claim's payload may be: a name and a token.
pub const MAX_CLAIM_BYTES: usize = 4096;

/// The Zenoh masters and their liveliness.
pub struct Leases {
    path: Arc<CommandPath>,
    keys: BridgeKeys,
    token: Option<String>,
    next_id: Arc<AtomicU64>,
    watched: Mutex<HashMap<u64, Watched>>,
}

impl Leases {
    pub fn new(
        path: Arc<CommandPath>,
        keys: BridgeKeys,
        token: Option<String>,
        next_id: Arc<AtomicU64>,
    ) -> Leases {
        Leases {
            path,
            keys,
            token,
            next_id,
            watched: Mutex::default(),
        }
    }

    fn watched(&self) -> std::sync::MutexGuard<'_, HashMap<u64, Watched>> {
        self.watched.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A claim's payload (JSON, or nothing) answered: the reply's JSON, or
    /// the refusal.
    pub fn claim(&self, payload: &[u8]) -> Result<serde_json::Value, Refusal> {
        let caller = Caller {
            transport: Transport::Zenoh,
            client: None,
            role: Role::Observer,
        };
        let refuse = |code, message: String| {
            self.path.refused(
                &caller,
                Refusal {
                    seq: None,
                    code,
                    message,
                },
            )
        };
        if payload.len() > MAX_CLAIM_BYTES {
            return Err(refuse(
                ErrorCode::FrameTooLarge,
                format!(
                    "the claim on {} is {} bytes; at most {MAX_CLAIM_BYTES}",
                    self.keys.claim,
                    payload.len()
                ),
            ));
        }
        let req: ClaimRequest = if payload.iter().all(u8::is_ascii_whitespace) {
            ClaimRequest::default()
        } else {
            serde_json::from_slice(payload).map_err(|e| {
                refuse(
                    ErrorCode::BadFrame,
                    format!(
                        "cannot read the claim on {}: {e}; expected {{\"name\": …, \"token\": …}}",
                        self.keys.claim
                    ),
                )
            })?
        };
        if let Some(expected) = &self.token {
            let given = req.token.as_deref().unwrap_or("");
            if !crate::control::token_matches(expected, given.trim()) {
                let why = if req.token.is_none() {
                    "this server requires a token: give it as \"token\" in the claim"
                } else {
                    "the token given is not the one this server requires"
                };
                return Err(refuse(ErrorCode::Unauthorized, why.into()));
            }
        }
        // Before the tool is taken: a claim that cannot be given a secret
        // changes nothing.
        let key = CommandKey::fresh().map_err(|why| refuse(ErrorCode::Busy, why))?;
        let id = self.next_id.fetch_add(1, Ordering::Relaxed);
        self.path
            .control
            .take_tool(id, "a Zenoh client")
            .map_err(|r| self.path.refused(&caller, r))?;
        let token = self.keys.master(id, nonce());
        let secret = key.secret_hex();
        let now = Instant::now();
        self.watched().insert(
            id,
            Watched {
                deadline: Some(now + GRACE),
                token: token.clone(),
                key,
            },
        );
        // Debug-quoted: a name cannot write a line of its own into the log.
        tracing::info!(id, name = ?req.name, "a Zenoh client claimed the tool");
        Ok(serde_json::json!({
            "client": id,
            "secret": secret,
            "liveliness": token,
            "grace_s": GRACE.as_secs_f64(),
            "silence_s": self.path.control.silence.as_secs_f64(),
        }))
    }

    /// Whether a command `payload` with `mac` comes from Zenoh master
    /// `client` and is new ([`CommandKey::admit`]); if so, the master has
    /// signed in time.
    pub fn admit(&self, client: u64, seq: u64, payload: &[u8], mac: &[u8]) -> Result<(), String> {
        let claim = &self.keys.claim;
        let mut watched = self.watched();
        match watched.get_mut(&client) {
            Some(w) => {
                w.key.admit(seq, payload, mac)?;
                if !self.path.control.holds_or_lapsed(client) {
                    watched.remove(&client);
                    return Err(format!(
                        "client {client} holds no lease over Zenoh any more (it fell silent for master_silence_s and another master claimed the tool, or took it over); claim the tool again with a query on {claim}"
                    ));
                }
                self.path.heard(client);
                Ok(())
            }
            None => Err(format!(
                "client {client} holds no lease over Zenoh (never claimed, or its lease ended); claim the tool with a query on {claim}"
            )),
        }
    }

    /// A liveliness token under `master/**` appeared.
    pub fn alive(&self, key: &str) {
        if let Some(id) = self.keys.master_of(key) {
            if let Some(w) = self.watched().get_mut(&id).filter(|w| w.token == key) {
                w.deadline = None;
            }
        }
    }

    /// A liveliness token under `master/**` went: if it is the one a
    /// master was told to declare, that master is gone.
    pub fn gone(&self, key: &str) {
        let Some(id) = self.keys.master_of(key) else {
            return;
        };
        let mut watched = self.watched();
        if watched.get(&id).is_some_and(|w| w.token == key) {
            watched.remove(&id);
            drop(watched);
            tracing::info!(id, "a Zenoh master's liveliness token is gone");
            self.path.client_gone(id);
        }
    }

    /// Masters that declared no token in time lose the tool (one that
    /// signs nothing loses it by the common rule,
    /// [`CommandPath::lapse_silent`]).
    pub fn expire(&self, now: Instant) {
        let mut late = Vec::new();
        // Decided and removed under one lock: a token seen meanwhile cannot
        // be removed on an old reading.
        self.watched().retain(|&id, w| {
            let why = if w.deadline.is_some_and(|d| d <= now) {
                "declared no liveliness token in time"
            } else {
                return true;
            };
            late.push((id, why));
            false
        });
        for (id, why) in late {
            tracing::warn!(id, "a Zenoh master {why}: tool released");
            self.path.client_gone(id);
        }
    }

    /// Every Zenoh master's lease ends (the bridge is stopping).
    pub fn release_all(&self) {
        let ids: Vec<u64> = self.watched().drain().map(|(id, _)| id).collect();
        for id in ids {
            self.path.client_gone(id);
        }
    }
}

/// 64 bits from the OS's generator: a token name no other peer can guess.
fn nonce() -> u64 {
    let mut b = [0u8; 8];
    // On failure the name is still unique by its client id; only the
    // protection against other peers is lost, and that is logged.
    if let Err(e) = getrandom::fill(&mut b) {
        tracing::warn!("no randomness for a liveliness token's name: {e}");
    }
    u64::from_le_bytes(b)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::command::CommandLimits;
    use crate::config::MasterPolicy;
    use crate::control::Control;
    use crate::convert::SceneIndex;

    fn leases() -> Leases {
        let limits = CommandLimits {
            workspace: ([-1.0; 3], [1.0; 3]),
            quaternion_tolerance: 1e-3,
            max_force_n: 1.0,
            nodes: 4,
            visual_vertices: 0,
            instruments: Vec::new(),
        };
        let scene = SceneIndex {
            rest_positions: vec![[0.0; 3]; 4],
            surface_nodes: vec![0, 1, 2, 3],
        };
        let shared = crate::shared::Shared::new(4, 0, &[], 16, 1);
        let control = Control::new(MasterPolicy::Refuse, crate::control::MASTER_SILENCE);
        let path = Arc::new(CommandPath::new(limits, scene, control, shared));
        Leases::new(
            path,
            BridgeKeys::new("t"),
            None,
            Arc::new(AtomicU64::new(1)),
        )
    }

    /// A keepalive as a client signs it.
    fn keepalive(answer: &serde_json::Value, seq: u64) -> (Vec<u8>, Vec<u8>) {
        let client = answer["client"].as_u64().unwrap();
        let body = format!(r#"{{"client":{client},"seq":{seq}}}"#).into_bytes();
        let mac = super::super::auth::sign(answer["secret"].as_str().unwrap(), &body);
        (body, mac)
    }

    #[test]
    fn a_master_that_signs_nothing_loses_the_tool_though_its_token_lives() {
        let l = leases();
        let answer = l.claim(b"").unwrap();
        let id = answer["client"].as_u64().unwrap();
        l.alive(answer["liveliness"].as_str().unwrap());
        let before = Instant::now();
        let (body, mac) = keepalive(&answer, 1);
        assert_eq!(l.admit(id, 1, &body, &mac), Ok(()));
        // Signed just now: held until the silence ends, not past it.
        l.path
            .lapse_silent(before + crate::control::MASTER_SILENCE - Duration::from_millis(1));
        assert_eq!(l.path.control.holder(), Some(id));
        l.expire(Instant::now() + crate::control::MASTER_SILENCE);
        assert_eq!(l.path.control.holder(), Some(id), "its token is declared");
        l.path
            .lapse_silent(Instant::now() + crate::control::MASTER_SILENCE);
        assert_eq!(
            l.path.control.holder(),
            None,
            "the token alone held the tool"
        );
        // Another master takes the free tool: the silent one's signature
        // no longer resumes anything.
        let other = l.claim(b"").unwrap();
        assert_ne!(other["client"], answer["client"]);
        let (body, mac) = keepalive(&answer, 2);
        let refused = l.admit(id, 2, &body, &mac).unwrap_err();
        assert!(refused.contains("holds no lease"), "{refused}");
    }
}
