//! The Zenoh bridge end to end: `vesseld serve --zenoh CONFIG` against
//! eclipse-zenoh, Zenoh's official Python client (tests/python/
//! zenoh_client.py), over loopback: it subscribes to the displacement
//! frames and contact samples, claims the tool, presses the wall, is told
//! why bad commands are refused, presents the token, sees a FAULT with
//! its reason and no force in it, and reads the model's error estimate.

use crate::common;

use common::{unique_instance, Server};
use std::path::{Path, PathBuf};
use std::process::Command;

/// A loopback port free now. (Zenoh reports no port it picked itself, so
/// one is found free here first.)
pub(crate) fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A Zenoh configuration listening on a free loopback port, with `more`
/// JSON5 members, and its endpoint.
pub(crate) fn zenoh_config(dir: &Path, more: &str) -> (PathBuf, String) {
    std::fs::create_dir_all(dir).unwrap();
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let file = dir.join("zenoh.json5");
    std::fs::write(
        &file,
        format!(
            "// the bridge on loopback only, found by no multicast scouting\n\
             {{ mode: \"peer\", listen: {{ endpoints: [\"{endpoint}\"] }},\n  \
             scouting: {{ multicast: {{ enabled: false }} }}, {more} }}\n"
        ),
    )
    .unwrap();
    (file, endpoint)
}

/// Runs tests/python/zenoh_client.py with `args` then `more`; it must pass.
fn run_client(args: &[&str], more: &[&str]) {
    common::python("zenoh_client.py", &[args, more].concat());
}

/// Starts vesseld with the bridge and `extra`, waits for its banner, and
/// runs the Python client with `client_args` after the endpoint and
/// instance.
fn python_client(extra: &[&str], client_args: &[&str]) {
    python_client_with(extra, "", client_args)
}

/// As [`python_client`], the bridge's Zenoh configuration given `more`.
fn python_client_with(extra: &[&str], more: &str, client_args: &[&str]) {
    let instance = unique_instance();
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-{instance}"));
    let (config, endpoint) = zenoh_config(&dir, more);
    let mut args = vec!["--instance", &instance, "--no-shm"];
    args.extend_from_slice(extra);
    args.extend_from_slice(&["--zenoh", config.to_str().unwrap()]);
    let mut server = Server::start_with(&args);
    let lines = server.lines_until("Zenoh bridge on", 5);
    assert!(
        lines.last().unwrap().contains(&endpoint),
        "the banner names another endpoint than {endpoint}: {lines:?}"
    );
    run_client(&[&endpoint, &instance], client_args);
    assert!(server.terminate().success(), "vesseld did not stop cleanly");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--zenoh` without a configuration file, on a free loopback port and
/// with its client configuration written under `dir`: the server, and the
/// client configuration's path its banner names.
fn guarded_bridge(dir: &Path, instance: &str) -> (Server, PathBuf) {
    std::fs::create_dir_all(dir).unwrap();
    let port = free_port();
    let toml = dir.join("vesseld.toml");
    std::fs::write(
        &toml,
        format!(
            "zenoh = true\nzenoh_listen = \"tcp/127.0.0.1:{port}\"\nzenoh_client_dir = {:?}\n",
            dir.join("run").to_str().unwrap()
        ),
    )
    .unwrap();
    let mut server = Server::start_with(&[
        "--config",
        toml.to_str().unwrap(),
        "--instance",
        instance,
        "--no-shm",
    ]);
    let lines = server.lines_until("Zenoh clients on this host open", 5);
    assert!(
        !lines.iter().any(|l| l.contains("warning")),
        "a guarded bridge on loopback is warned about: {lines:?}"
    );
    let line = lines.last().unwrap();
    let file = line
        .split_once(" open ")
        .and_then(|(_, rest)| rest.split_once(" (authenticated"))
        .map(|(path, _)| PathBuf::from(path))
        .unwrap_or_else(|| panic!("no client configuration in {line:?}"));
    (server, file)
}

/// Issue 31: without a configuration file the bridge sets up its own
/// authentication and access control. The Python client, through the
/// configuration it wrote (readable by this user only), walks through
/// streams, claim and commands; then a second client with the same file
/// declares its own claim queryable and puts 50 N contact samples and a
/// FAULT state: the claim is answered by the server alone, no forged
/// sample arrives, and a session without the password is not admitted.
#[test]
fn a_bridge_without_a_configuration_admits_only_its_clients_and_lets_none_forge() {
    use std::os::unix::fs::MetadataExt as _;
    let instance = unique_instance();
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-guarded-{instance}"));
    let (server, client_config) = guarded_bridge(&dir, &instance);
    let mode = std::fs::metadata(&client_config).unwrap().mode() & 0o777;
    assert_eq!(mode, 0o600, "{}", client_config.display());
    run_client(
        &[client_config.to_str().unwrap(), &instance],
        &["--guarded"],
    );
    assert!(server.terminate().success(), "vesseld did not stop cleanly");
    assert!(
        !client_config.exists(),
        "the client configuration outlived the bridge"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn with_a_token_the_claim_must_carry_it() {
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-token-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("token.txt");
    let token = "zenoh-test-token-0123456789";
    std::fs::write(&file, format!("{token}\n")).unwrap();
    python_client(&["--token-file", file.to_str().unwrap()], &[token]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_fault_reaches_zenoh_with_its_reason_and_no_force() {
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-fault-{}", unique_instance()));
    let scene = common::unstable_scene(&dir);
    python_client(&["--scene", scene.to_str().unwrap()], &["--fault"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 34: the model's error estimate on its own key, with the step
/// statistics: a reduced scene's checks (ready, the pressure's shape, no
/// tool touching), and a full model's "none".
#[test]
fn the_error_estimate_reaches_zenoh() {
    python_client(
        &[
            "--scene",
            "../../config/scenes/tet_reduced_p2_468_tool.toml",
        ],
        &["--estimate", "ready"],
    );
    python_client(&[], &["--estimate", "none"]);
}

#[test]
fn an_authenticated_bridge_admits_only_sessions_with_the_password() {
    // Zenoh's own user/password authentication, from its configuration
    // file: what docs/security.md asks for before the bridge crosses hosts.
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-auth-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let users = dir.join("users.txt");
    std::fs::write(&users, "console:s3cret-console\nvesseld:s3cret-server\n").unwrap();
    let more = format!(
        "transport: {{ auth: {{ usrpwd: {{ user: \"vesseld\", password: \"s3cret-server\", dictionary_file: {:?} }} }} }}",
        users.to_str().unwrap()
    );
    python_client_with(&[], &more, &["--auth", "console:s3cret-console"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `vesseld serve` with `extra` must stop at start with status 2: its stderr.
fn refused_at_start(extra: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_vesseld"))
        .args(["serve", "--listen", "127.0.0.1:0", "--no-shm"])
        .args(extra)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert_eq!(out.status.code(), Some(2), "{err}");
    err
}

#[test]
fn a_zenoh_configuration_that_cannot_be_read_stops_serve_with_its_name() {
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-bad-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.json5");
    std::fs::write(&bad, "{ mode: \"peer\", listen: 7 ").unwrap();
    let err = refused_at_start(&["--zenoh", bad.to_str().unwrap()]);
    assert!(
        err.contains("bad.json5") && err.contains("not a Zenoh configuration"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 31: the bridge's own access control is for clients on this host
/// (its passwords would cross a plain link in the clear): without a
/// configuration file, an endpoint beyond loopback is refused, naming what
/// a peer could do and the fix.
#[test]
fn a_bridge_without_a_configuration_is_refused_beyond_loopback() {
    let dir = std::env::temp_dir().join(format!("vesselsim-zenoh-open-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let open = dir.join("open.toml");
    std::fs::write(&open, "zenoh = true\nzenoh_listen = \"tcp/0.0.0.0:0\"\n").unwrap();
    let err = refused_at_start(&["--config", open.to_str().unwrap()]);
    assert!(
        err.contains("tcp/0.0.0.0:0")
            && err.contains("without zenoh_config")
            && err.contains("access_control"),
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
