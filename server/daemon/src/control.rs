//! Who holds the tool: at most one master, a TCP client that passed the
//! handshake (token, role, `master_policy`), and the key its shared-memory
//! commands must carry. Shared memory has no handshake of its own, so a
//! shared-memory command is the master's only with the master's key; a new
//! master gets a new key, and the old one stops working at once.

use crate::command::Refusal;
use crate::config::MasterPolicy;
use std::sync::Mutex;
use vesselsim_proto::messages::ErrorCode;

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
    /// How long a master without a connection of its own (a Zenoh lease,
    /// an OpenIGTLink tracker's stream) may fall silent and keep the tool
    /// (`master_silence_s`).
    pub silence: std::time::Duration,
    lease: Mutex<Option<Lease>>,
}

impl Control {
    pub fn new(policy: MasterPolicy, silence: std::time::Duration) -> Self {
        Control {
            policy,
            silence,
            lease: Mutex::new(None),
        }
    }

    /// Client `id` asks for the tool.
    pub fn claim(&self, id: u64) -> Claim {
        let mut lease = self.lease.lock().unwrap_or_else(|p| p.into_inner());
        let new = Lease {
            client: id,
            shm_key: fresh_key(),
        };
        match (*lease, self.policy) {
            (Some(held), MasterPolicy::Refuse) => Claim::Refused {
                holder: held.client,
            },
            (Some(held), MasterPolicy::TakeOver) => {
                *lease = Some(new);
                Claim::TookOver {
                    lease: new,
                    from: held.client,
                }
            }
            (None, _) => {
                *lease = Some(new);
                Claim::Granted(new)
            }
        }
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
        let mut lease = self.lease.lock().unwrap_or_else(|p| p.into_inner());
        if lease.is_some_and(|l| l.client == id) {
            *lease = None;
            return true;
        }
        false
    }

    /// The client holding the tool.
    pub fn holder(&self) -> Option<u64> {
        self.lease
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .map(|l| l.client)
    }

    /// The master whose key `key` is, if any.
    pub fn by_key(&self, key: u64) -> Option<u64> {
        let lease = self.lease.lock().unwrap_or_else(|p| p.into_inner());
        lease
            .filter(|l| key != 0 && l.shm_key == key)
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
