//! Secrets drawn from the OS's generator: the browser's master token, the
//! Zenoh bridge's passwords, the shared-memory master key. One place, so
//! that every secret the server makes up is as strong as the others and
//! none comes from a weaker source.

/// `N` random bytes from the OS's generator, or why there are none.
pub fn random_bytes<const N: usize>() -> std::io::Result<[u8; N]> {
    let mut b = [0u8; N];
    getrandom::fill(&mut b).map_err(|e| std::io::Error::other(format!("no randomness: {e}")))?;
    Ok(b)
}

/// 128 random bits as 32 hex digits: a token or a password.
pub fn random_hex() -> std::io::Result<String> {
    Ok(hex::encode(random_bytes::<16>()?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn secrets_are_long_and_differ() {
        let (a, b) = (random_hex().unwrap(), random_hex().unwrap());
        assert_eq!(a.len(), 32);
        assert!(a.chars().all(|c| c.is_ascii_hexdigit()), "{a}");
        assert_ne!(a, b);
    }
}
