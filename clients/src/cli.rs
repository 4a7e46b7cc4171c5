//! What every client tool's command line shares: where the server is and
//! the token it may require, and how a tool ends (exit 0, or the error on
//! stderr prefixed by the tool's name and exit 2).

use crate::proto::messages::Role;
use std::process::ExitCode;

/// `--server URL`, `--token T` (or `VESSELSIM_TOKEN`) and `--role R`.
#[derive(clap::Args, Debug, Clone)]
pub struct ServerArgs {
    /// tcp://127.0.0.1:7878 or shm://INSTANCE.
    #[arg(long, default_value = "tcp://127.0.0.1:7878")]
    pub server: String,
    /// The token a server started with --token-file requires.
    #[arg(long, env = "VESSELSIM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// The role to connect as: master, haptic, renderer or observer
    /// (default: the tool's own). The server enforces it: only the one
    /// master may command; the others are read-only.
    #[arg(long, value_parser = parse_role)]
    pub role: Option<Role>,
}

impl ServerArgs {
    /// `--role`, or the tool's default.
    pub fn role_or(&self, default: Role) -> Role {
        self.role.unwrap_or(default)
    }
}

/// A role by name.
pub fn parse_role(s: &str) -> Result<Role, String> {
    match s {
        "master" => Ok(Role::Master),
        "haptic" => Ok(Role::Haptic),
        "renderer" => Ok(Role::Renderer),
        "observer" => Ok(Role::Observer),
        other => Err(format!(
            "{other:?}: expected master, haptic, renderer or observer"
        )),
    }
}

/// The tool's exit: success, or `TOOL: error: …` and status 2.
pub fn finish(tool: &str, result: Result<(), String>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{tool}: error: {e}");
            ExitCode::from(2)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_parse_by_name_and_unknown_ones_are_refused_by_name() {
        assert_eq!(parse_role("observer"), Ok(Role::Observer));
        assert_eq!(parse_role("master"), Ok(Role::Master));
        let e = parse_role("admin").unwrap_err();
        assert!(e.contains("\"admin\"") && e.contains("observer"), "{e}");
    }
}
