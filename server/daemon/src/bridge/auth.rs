//! How a Zenoh master proves a command is its own. On a Zenoh network every
//! peer admitted to subscribe to `command` sees every command, so nothing a
//! command carries in its payload can be what admits it. A claim is
//! answered (to the querier alone) with a secret of 256 random bits; each
//! command then carries, as the sample's attachment, HMAC-SHA256 of the
//! payload's exact bytes under that secret, in hex, and its `seq` must be
//! above the last one that master signed (a signed command uses its `seq`
//! even if it is then refused, so it cannot be replayed once the refusal's
//! cause has passed). A peer that snoops on
//! `command` can neither forge a command (it has no secret) nor replay one
//! (its `seq` is used), and a command cannot be edited on its way.

use hmac::{Hmac, Mac};
use sha2::Sha256;

type HmacSha256 = Hmac<Sha256>;

/// One master's secret, and the last sequence number it used.
#[derive(Clone)]
pub struct CommandKey {
    secret: [u8; 32],
    last_seq: Option<u64>,
}

impl std::fmt::Debug for CommandKey {
    /// The secret never reaches a log.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CommandKey")
            .field("last_seq", &self.last_seq)
            .finish_non_exhaustive()
    }
}

impl CommandKey {
    /// A new secret from the OS's generator, or why there is none (a claim
    /// is then refused: a master that cannot be told apart from a snooper
    /// must not hold the tool).
    pub fn fresh() -> Result<CommandKey, String> {
        let secret =
            crate::secret::random_bytes::<32>().map_err(|e| format!("the master's secret: {e}"))?;
        Ok(CommandKey {
            secret,
            last_seq: None,
        })
    }

    /// The secret as the claim's answer gives it.
    pub fn secret_hex(&self) -> String {
        hex::encode(self.secret)
    }

    /// Whether `mac` (hex, from the attachment) is this master's over
    /// `payload`, and `seq` is new; a command that passes uses its `seq`.
    pub fn admit(&mut self, seq: u64, payload: &[u8], mac: &[u8]) -> Result<(), String> {
        let tag = std::str::from_utf8(mac)
            .ok()
            .and_then(|m| hex::decode(m.trim()).ok())
            .filter(|t| t.len() == 32)
            .ok_or_else(|| {
                format!(
                    "the attachment is not a MAC: {} bytes; expected 64 hex digits (HMAC-SHA256 of the payload under the claim's secret)",
                    mac.len()
                )
            })?;
        let mut h = HmacSha256::new_from_slice(&self.secret).expect("HMAC takes any key length");
        h.update(payload);
        // Compared in constant time by the hmac crate.
        h.verify_slice(&tag).map_err(|_| {
            "the MAC is not this master's over this payload (forged, edited, or signed with another claim's secret)".to_string()
        })?;
        if let Some(last) = self.last_seq.filter(|&last| seq <= last) {
            return Err(format!(
                "seq {seq} is not above {last}, the last this master sent: a replayed or reordered command is not applied"
            ));
        }
        self.last_seq = Some(seq);
        Ok(())
    }
}

/// The MAC a client attaches to `payload`, signed with the secret in
/// hex as the claim's answer gives it (for the tests of what admits it).
#[cfg(test)]
pub fn sign(secret_hex: &str, payload: &[u8]) -> Vec<u8> {
    let secret = hex::decode(secret_hex).expect("a secret in hex");
    let mut h = HmacSha256::new_from_slice(&secret).expect("HMAC takes any key length");
    h.update(payload);
    hex::encode(h.finalize().into_bytes()).into_bytes()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hmac_is_rfc_4231s() {
        // RFC 4231, test case 2: the MAC a client's own HMAC-SHA256 (Python's
        // hmac, OpenSSL) computes for these bytes.
        let mut h = HmacSha256::new_from_slice(b"Jefe").unwrap();
        h.update(b"what do ya want for nothing?");
        assert_eq!(
            hex::encode(h.finalize().into_bytes()),
            "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"
        );
    }

    #[test]
    fn only_the_masters_mac_over_the_same_bytes_with_a_new_seq_is_admitted() {
        let mut key = CommandKey::fresh().unwrap();
        let other = CommandKey::fresh().unwrap();
        assert_ne!(key.secret, other.secret, "two claims share a secret");
        let body = br#"{"client":3,"seq":1,"command":{"type":"clear_forces"}}"#;
        let mac = sign(&key.secret_hex(), body);
        // Another claim's secret, an edited payload, no MAC at all.
        assert!(key
            .admit(1, body, &sign(&other.secret_hex(), body))
            .is_err());
        let edited = br#"{"client":3,"seq":1,"command":{"type":"clear_forces"} }"#;
        assert!(key.admit(1, edited, &mac).unwrap_err().contains("forged"));
        assert!(key.admit(1, body, b"").unwrap_err().contains("64 hex"));
        // A failed attempt uses no seq.
        assert_eq!(key.admit(1, body, &mac), Ok(()));
        // The same sample again: a replay.
        assert!(key.admit(1, body, &mac).unwrap_err().contains("replayed"));
        let next = br#"{"client":3,"seq":2,"command":{"type":"clear_forces"}}"#;
        assert_eq!(key.admit(2, next, &sign(&key.secret_hex(), next)), Ok(()));
        assert!(key.admit(0, body, &mac).is_err(), "an older seq");
        assert!(!format!("{key:?}").contains(&key.secret_hex()));
    }
}
