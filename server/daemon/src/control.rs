//! Who holds the tool: at most one master, a TCP client that passed the
//! handshake (token, role, `master_policy`), and the key its shared-memory
//! commands must carry. Shared memory has no handshake of its own, so a
//! shared-memory command is the master's only with the master's key; a new
//! master gets a new key, and the old one stops working at once.
//!
//! A lease is also a heartbeat, on every transport: a master not heard
//! from for `master_silence_s` (its own traffic: a frame on its
//! connection, a command with its key, a signed Zenoh sample) loses the
//! tool, released as when it disconnects, so a frozen console's last pose
//! or force is not left applied. Its lease is kept aside: when the master
//! is heard again and the tool is still free, the same lease (the same
//! shared-memory key) resumes; another master's claim in between ends it.

use crate::refusal::Refusal;
use serde::Deserialize;
use std::sync::Mutex;
use std::time::Instant;
use vesselsim_proto::messages::ErrorCode;

/// What a second master's claim does while one holds the tool
/// (`master_policy`).
#[derive(Debug, Clone, Copy, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum MasterPolicy {
    Refuse,
    TakeOver,
}

/// The master's lease on the tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Lease {
    /// The TCP client holding the tool.
    pub client: u64,
    /// What its shared-memory commands carry (never 0).
    pub shm_key: u64,
}

/// What a new master's claim came to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Claim {
    /// The tool was free.
    Granted(Lease),
    /// Taken over from `from` (`master_policy = "take-over"`).
    TookOver { lease: Lease, from: u64 },
    /// Held by `holder` (`master_policy = "refuse"`).
    Refused { holder: u64 },
}

pub struct Control {
    policy: MasterPolicy,
    /// How long a master may fall silent and keep the tool
    /// (`master_silence_s`), whatever its transport.
    pub silence: std::time::Duration,
    lease: Mutex<Leases>,
}

/// The lease held, when its master was last heard, and the lease that
/// lapsed last (resumable while the tool stays free).
#[derive(Default)]
struct Leases {
    held: Option<(Lease, Instant)>,
    lapsed: Option<Lease>,
}

impl Control {
    pub fn new(policy: MasterPolicy, silence: std::time::Duration) -> Self {
        Control {
            policy,
            silence,
            lease: Mutex::new(Leases::default()),
        }
    }

    fn leases(&self) -> std::sync::MutexGuard<'_, Leases> {
        self.lease.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Client `id` asks for the tool.
    pub fn claim(&self, id: u64) -> Claim {
        let mut leases = self.leases();
        let new = Lease {
            client: id,
            shm_key: fresh_key(),
        };
        let now = Instant::now();
        let claim = match (leases.held, self.policy) {
            (Some((held, _)), MasterPolicy::Refuse) => {
                return Claim::Refused {
                    holder: held.client,
                }
            }
            (Some((held, _)), MasterPolicy::TakeOver) => Claim::TookOver {
                lease: new,
                from: held.client,
            },
            (None, _) => Claim::Granted(new),
        };
        *leases = Leases {
            held: Some((new, now)),
            lapsed: None,
        };
        claim
    }

    /// Client `id` was heard from on its own channel: if it holds the
    /// tool its lease is renewed; if its lease lapsed and the tool is
    /// still free, the lease resumes (returned, for the log).
    pub fn heard(&self, id: u64) -> Option<Lease> {
        let mut guard = self.leases();
        let leases = &mut *guard;
        let now = Instant::now();
        match (&mut leases.held, leases.lapsed) {
            (Some((l, at)), _) if l.client == id => {
                *at = now;
                None
            }
            (None, Some(l)) if l.client == id => {
                *leases = Leases {
                    held: Some((l, now)),
                    lapsed: None,
                };
                Some(l)
            }
            _ => None,
        }
    }

    /// The master not heard from for `silence` at `now`, whose lease
    /// lapses here (kept aside to resume); none if the holder is live.
    pub fn lapse_silent(&self, now: Instant) -> Option<u64> {
        let mut leases = self.leases();
        let (lease, at) = leases.held?;
        if now.saturating_duration_since(at) < self.silence {
            return None;
        }
        *leases = Leases {
            held: None,
            lapsed: Some(lease),
        };
        Some(lease.client)
    }

    /// Client `id`, a master arriving by `by` ("a TCP client", "an
    /// OpenIGTLink tracker", …), takes the tool: its lease, and the master
    /// it took the tool from under `take-over`. Refused with the one text
    /// every transport answers a second master with.
    pub fn take_tool(&self, id: u64, by: &str) -> Result<(Lease, Option<u64>), Refusal> {
        let (lease, from) = match self.claim(id) {
            Claim::Granted(lease) => (lease, None),
            Claim::TookOver { lease, from } => {
                tracing::info!(old = from, new = id, "master taken over by {by}");
                (lease, Some(from))
            }
            Claim::Refused { holder } => {
                return Err(Refusal {
                    seq: None,
                    code: ErrorCode::MasterTaken,
                    message: format!(
                        "client {holder} is the master and holds the tool; only one master at a time (master_policy = \"refuse\")"
                    ),
                })
            }
        };
        tracing::info!(id, "{by} is the master");
        Ok((lease, from))
    }

    /// Client `id` is gone (or never finished its handshake): its lease,
    /// if it still held one, ends. Returns whether it was the master.
    pub fn release(&self, id: u64) -> bool {
        let mut leases = self.leases();
        if leases.lapsed.is_some_and(|l| l.client == id) {
            leases.lapsed = None;
        }
        if leases.held.is_some_and(|(l, _)| l.client == id) {
            leases.held = None;
            return true;
        }
        false
    }

    /// Whether `id` holds the tool, or held it until it fell silent and
    /// may still resume it.
    pub fn holds_or_lapsed(&self, id: u64) -> bool {
        let leases = self.leases();
        leases.held.is_some_and(|(l, _)| l.client == id)
            || leases.lapsed.is_some_and(|l| l.client == id)
    }

    /// The key of the lease held, or lapsed and resumable: whose
    /// shared-memory command service is open.
    pub fn shm_key(&self) -> Option<u64> {
        let leases = self.leases();
        leases
            .held
            .map(|(l, _)| l)
            .or(leases.lapsed)
            .map(|l| l.shm_key)
    }

    /// The client holding the tool.
    pub fn holder(&self) -> Option<u64> {
        self.leases().held.map(|(l, _)| l.client)
    }

    /// The master whose key `key` is, if any: the holder's, or a lapsed
    /// lease's (which its next command resumes, if the tool is free).
    pub fn by_key(&self, key: u64) -> Option<u64> {
        let leases = self.leases();
        leases
            .held
            .map(|(l, _)| l)
            .into_iter()
            .chain(leases.lapsed)
            .find(|l| key != 0 && l.shm_key == key)
            .map(|l| l.client)
    }
}

/// `master_silence_s`'s default: how long a master that holds the tool
/// without a connection of its own (a Zenoh lease, an OpenIGTLink
/// tracker's stream) may fall silent before it loses the tool.
pub const MASTER_SILENCE: std::time::Duration = std::time::Duration::from_secs(2);

/// Whether `given` is the server's token: compared in constant time, the
/// one comparison every transport's admission uses (TCP's `Hello`, the
/// viewer's query, OpenIGTLink's STRING).
pub fn token_matches(expected: &str, given: &str) -> bool {
    use subtle::ConstantTimeEq;
    given.len() == expected.len() && bool::from(given.as_bytes().ct_eq(expected.as_bytes()))
}

/// A key no other process can guess: 64 bits from the OS's generator.
fn fresh_key() -> u64 {
    loop {
        if let Ok(b) = crate::secret::random_bytes::<8>() {
            let k = u64::from_le_bytes(b);
            if k != 0 {
                return k;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_master_and_its_key_only() {
        let c = Control::new(MasterPolicy::Refuse, MASTER_SILENCE);
        let Claim::Granted(a) = c.claim(1) else {
            panic!("first claim refused")
        };
        assert_eq!(c.claim(2), Claim::Refused { holder: 1 });
        assert_eq!(c.by_key(a.shm_key), Some(1));
        assert_eq!(c.by_key(0), None);
        assert_eq!(c.by_key(a.shm_key ^ 1), None);
        assert!(!c.release(2));
        assert!(c.release(1));
        assert_eq!(c.by_key(a.shm_key), None, "a released key still works");
    }

    #[test]
    fn a_silent_master_lapses_and_resumes_only_while_the_tool_is_free() {
        let silence = std::time::Duration::from_millis(50);
        let c = Control::new(MasterPolicy::Refuse, silence);
        let Claim::Granted(a) = c.claim(1) else {
            panic!("first claim refused")
        };
        let t0 = Instant::now();
        assert_eq!(c.lapse_silent(t0), None, "a master just granted is live");
        assert_eq!(c.heard(1), None, "renewed, not resumed");
        assert_eq!(c.lapse_silent(Instant::now() + silence), Some(1));
        assert_eq!(c.holder(), None, "a silent master still holds the tool");
        assert_eq!(c.by_key(a.shm_key), Some(1), "its key names it to resume");
        assert_eq!(c.heard(2), None, "another client cannot resume it");
        assert_eq!(c.heard(1), Some(a), "the same lease, the same key");
        assert_eq!(c.holder(), Some(1));
        // Lapsed again, and another master claims in between: gone.
        assert_eq!(c.lapse_silent(Instant::now() + silence), Some(1));
        let Claim::Granted(b) = c.claim(2) else {
            panic!("the free tool refused")
        };
        assert_eq!(c.heard(1), None);
        assert_eq!(c.holder(), Some(2));
        assert_eq!(c.by_key(a.shm_key), None);
        assert_eq!(c.by_key(b.shm_key), Some(2));
    }

    #[test]
    fn a_take_over_ends_the_old_key() {
        let c = Control::new(MasterPolicy::TakeOver, MASTER_SILENCE);
        let Claim::Granted(a) = c.claim(1) else {
            panic!("first claim refused")
        };
        let Claim::TookOver { lease: b, from } = c.claim(2) else {
            panic!("take-over refused")
        };
        assert_eq!(from, 1);
        assert_ne!(a.shm_key, b.shm_key);
        assert_eq!(c.by_key(a.shm_key), None);
        assert_eq!(c.by_key(b.shm_key), Some(2));
        // The old master leaving does not end the new one's lease.
        assert!(!c.release(1));
        assert_eq!(c.holder(), Some(2));
    }
}
