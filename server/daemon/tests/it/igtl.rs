//! OpenIGTLink end to end: `vesseld serve --igtl` against pyigtl, an
//! OpenIGTLink implementation we did not write (tests/python/igtl_client.py
//! drives the tool, reads the surface and the tool back, and checks the
//! refusals).

use crate::common;

use common::{unique_instance, Server};

/// vesseld with OpenIGTLink on and `extra`, and its OpenIGTLink host and port.
fn igtl_server(extra: &[&str]) -> (Server, String, String) {
    let instance = unique_instance();
    let mut args = vec!["--instance", &instance, "--no-shm", "--igtl", "127.0.0.1:0"];
    args.extend_from_slice(extra);
    let mut server = Server::start_with(&args);
    let line = server.read_line();
    let addr = line
        .split_whitespace()
        .find(|w| w.starts_with("127.0.0.1:"))
        .unwrap_or_else(|| panic!("no OpenIGTLink address in {line:?}"));
    let (host, port) = addr.split_once(':').unwrap();
    (server, host.to_string(), port.to_string())
}

/// Runs the pyigtl client against a server started with `extra`.
fn pyigtl_client(extra: &[&str], token: Option<&str>) {
    let (server, host, port) = igtl_server(extra);
    let mut args = vec![host.as_str(), port.as_str()];
    args.extend(token);
    common::python("igtl_client.py", &args);
    assert!(server.terminate().success(), "vesseld did not stop cleanly");
}

#[test]
fn pyigtl_drives_the_tool_and_sees_the_wall_give_way() {
    pyigtl_client(&[], None);
}

#[test]
fn with_a_token_the_tracker_presents_it_before_the_tool_moves() {
    let dir = std::env::temp_dir().join(format!("vesselsim-igtl-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("token.txt");
    let token = "igtl-test-token-0123456789";
    std::fs::write(&file, format!("{token}\n")).unwrap();
    pyigtl_client(&["--token-file", file.to_str().unwrap()], Some(token));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 31: a pose outside the workspace claimed the tool on its way to
/// the refusal, a tracker that sent one pose held the tool for ever, and
/// `max_clients` was counted inside each connection's task (97 of 100
/// served with 64). tests/python/igtl_doors.py tries each with pyigtl.
#[test]
fn a_refused_pose_claims_nothing_a_silent_tracker_lets_go_and_max_clients_holds() {
    let dir = std::env::temp_dir().join(format!("vesselsim-igtl-doors-{}", unique_instance()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("vesseld.toml");
    let max_clients = 4;
    std::fs::write(&config, format!("max_clients = {max_clients}\n")).unwrap();
    let (server, host, port) = igtl_server(&["--config", config.to_str().unwrap()]);
    common::python("igtl_doors.py", &[&host, &port, &max_clients.to_string()]);
    assert!(server.terminate().success(), "vesseld did not stop cleanly");
    let _ = std::fs::remove_dir_all(&dir);
}
