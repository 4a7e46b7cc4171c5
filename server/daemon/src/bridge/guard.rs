//! The bridge's own access control, when no Zenoh configuration is given.
//! Zenoh admits any peer that reaches a listener and lets it publish or
//! answer anywhere; unguarded, a local process could answer a master's
//! claim (and read its token) with a queryable of its own, or put forged
//! contact samples that a haptic loop would render. So `--zenoh` alone
//! sets up, at each start:
//!
//! - user/password authentication with two fresh 128-bit passwords, one
//!   for the server and one for its clients, in a dictionary file only
//!   this user can read;
//! - Zenoh's `access_control` on the server's peer, default deny: a client
//!   may subscribe and query under `vesselsim/**`, put on `command` and
//!   declare liveliness tokens under `master/**`, and nothing else — it
//!   cannot put any output, nor declare a queryable, nor be sent a query,
//!   so every output and every reply a client receives is the server's;
//! - a client configuration (mode 0600 in a 0700 directory) that local
//!   clients open as it is (`zenoh.Config.from_file`), named in the banner.
//!
//! Clients are in `client` mode, connected to the server's peer only, so
//! everything they send passes the server's rules. The files are removed
//! when the bridge stops.

use anyhow::{Context as _, Result};
use std::io::Write as _;
use std::os::unix::fs::{DirBuilderExt as _, MetadataExt as _, OpenOptionsExt as _};
use std::path::{Path, PathBuf};

/// The Zenoh user the generated client configuration authenticates as.
pub const CLIENT_USER: &str = "client";
/// The server's own user (it never connects out; Zenoh wants one).
const SERVER_USER: &str = "vesseld";

/// The files written for a guarded peer; they are removed when this is
/// dropped (the bridge keeps it as long as its session).
pub struct Guarded {
    /// What local clients open.
    pub client_config: PathBuf,
    users: PathBuf,
}

impl Drop for Guarded {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.client_config);
        let _ = std::fs::remove_file(&self.users);
    }
}

/// Where the generated files go by default: the user's runtime directory
/// (`$XDG_RUNTIME_DIR`, private to the user by the XDG spec) or a
/// directory of our own under the system's temporary directory.
pub fn default_dir() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("vesselsim"),
        // SAFETY: geteuid has no preconditions and cannot fail.
        _ => std::env::temp_dir().join(format!("vesselsim-{}", unsafe { libc::geteuid() })),
    }
}

/// The guarded peer's configuration, listening on `listen` for
/// `instance`, and its files, written under `dir`.
pub fn guarded_peer(listen: &str, instance: &str, dir: &Path) -> Result<(zenoh::Config, Guarded)> {
    private_dir(dir)?;
    let server_password = crate::secret::random_hex()?;
    let client_password = crate::secret::random_hex()?;
    let users = dir.join(format!("{instance}.zenoh-users"));
    write_private(
        &users,
        &format!("{SERVER_USER}:{server_password}\n{CLIENT_USER}:{client_password}\n"),
    )?;
    let client_config = dir.join(format!("{instance}.zenoh-client.json5"));
    let client = serde_json::json!({
        "mode": "client",
        "connect": { "endpoints": [listen] },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "auth": { "usrpwd": { "user": CLIENT_USER, "password": client_password } } },
    });
    write_private(
        &client_config,
        &format!(
            "// vesseld's Zenoh bridge for vesselsim/{instance}/**, written at its start \
             and removed when it stops: open it as it is (zenoh.Config.from_file).\n{client:#}\n"
        ),
    )?;
    let mut config = super::default_peer(listen)?;
    let set = |c: &mut zenoh::Config, key: &str, value: serde_json::Value| {
        c.insert_json5(key, &value.to_string())
            .map_err(|e| anyhow::anyhow!("the bridge's own Zenoh {key}: {e}"))
    };
    set(
        &mut config,
        "transport/auth/usrpwd",
        serde_json::json!({
            "user": SERVER_USER,
            "password": server_password,
            "dictionary_file": users.to_string_lossy(),
        }),
    )?;
    set(&mut config, "access_control", access_control(instance))?;
    Ok((
        config,
        Guarded {
            client_config,
            users,
        },
    ))
}

/// The rules: what a client may send the server (ingress) and be sent
/// (egress); everything else is denied.
fn access_control(instance: &str) -> serde_json::Value {
    let own = |s: &str| format!("vesselsim/{instance}/{s}");
    let rule = |id: &str, flow: &str, messages: &[&str], keys: Vec<String>| {
        serde_json::json!({
            "id": id, "flows": [flow], "permission": "allow",
            "messages": messages, "key_exprs": keys,
        })
    };
    let rules = vec![
        rule(
            "read",
            "ingress",
            &[
                "declare_subscriber",
                "query",
                "declare_liveliness_subscriber",
                "liveliness_query",
            ],
            vec!["vesselsim/**".into()],
        ),
        rule("command", "ingress", &["put"], vec![own("command")]),
        rule(
            "master-liveliness",
            "ingress",
            &["liveliness_token"],
            vec![own("master/**")],
        ),
        // The server's samples, replies and declarations, and other
        // masters' liveliness, reach clients; queries never do (a client
        // has no queryable to be asked).
        rule(
            "outputs",
            "egress",
            &[
                "put",
                "reply",
                "liveliness_token",
                "declare_subscriber",
                "declare_queryable",
            ],
            vec!["vesselsim/**".into()],
        ),
    ];
    let ids: Vec<&str> = rules.iter().filter_map(|r| r["id"].as_str()).collect();
    serde_json::json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{ "id": "clients", "usernames": [CLIENT_USER] }],
        "policies": [{ "rules": ids, "subjects": ["clients"] }],
    })
}

/// `dir`, made if missing (0700), and refused if another user owns it or
/// others may enter it: a directory someone else prepared could hand our
/// clients a configuration of theirs.
fn private_dir(dir: &Path) -> Result<()> {
    std::fs::DirBuilder::new()
        .recursive(true)
        .mode(0o700)
        .create(dir)
        .with_context(|| format!("{}: cannot make the Zenoh client directory", dir.display()))?;
    let meta = std::fs::symlink_metadata(dir)
        .with_context(|| format!("{}: cannot read the Zenoh client directory", dir.display()))?;
    // SAFETY: geteuid has no preconditions and cannot fail.
    let me = unsafe { libc::geteuid() };
    if !meta.is_dir() || meta.uid() != me || meta.mode() & 0o077 != 0 {
        anyhow::bail!(
            "{}: the Zenoh client directory must be a directory of user {me} that only it may enter \
             (mode 0700); found owner {} and mode {:o} (zenoh_client_dir)",
            dir.display(),
            meta.uid(),
            meta.mode() & 0o7777
        );
    }
    Ok(())
}

/// Writes `text` to `path` readable by this user only, replacing a file
/// of ours from an earlier start (not following a link put there).
fn write_private(path: &Path, text: &str) -> Result<()> {
    let _ = std::fs::remove_file(path);
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .open(path)
        .with_context(|| format!("{}: cannot write", path.display()))?;
    f.write_all(text.as_bytes())
        .with_context(|| format!("{}: cannot write", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_files_are_private_and_the_rules_deny_by_default() {
        let dir = std::env::temp_dir().join(format!("vesselsim-guard-{}", std::process::id()));
        let (config, g) = guarded_peer("tcp/127.0.0.1:7447", "unit", &dir).unwrap();
        for f in [&g.client_config, &g.users] {
            let mode = std::fs::metadata(f).unwrap().mode() & 0o777;
            assert_eq!(mode, 0o600, "{}", f.display());
        }
        assert_eq!(std::fs::metadata(&dir).unwrap().mode() & 0o777, 0o700);
        // The client's file is a Zenoh configuration with the password the
        // server's dictionary lists.
        let client = zenoh::Config::from_file(&g.client_config).unwrap();
        let password = client.get_json("transport/auth/usrpwd/password").unwrap();
        let users = std::fs::read_to_string(&g.users).unwrap();
        assert!(
            users.contains(&format!("client:{}", password.trim_matches('"'))),
            "{users}"
        );
        assert_eq!(
            config
                .get_json("access_control/default_permission")
                .unwrap(),
            "\"deny\""
        );
        let (client_config, users) = (g.client_config.clone(), g.users.clone());
        drop(g);
        assert!(!client_config.exists() && !users.exists(), "left behind");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_directory_others_may_enter_is_refused() {
        let dir = std::env::temp_dir().join(format!("vesselsim-guard-open-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::set_permissions(&dir, std::os::unix::fs::PermissionsExt::from_mode(0o777))
            .unwrap();
        let err = guarded_peer("tcp/127.0.0.1:7447", "unit", &dir)
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("0700") && err.contains("777"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
