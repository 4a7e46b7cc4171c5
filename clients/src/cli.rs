//! What every client tool's command line shares: where the server is and
//! the token it may require, and how a tool ends: its exit status says
//! what happened ([`EXIT_STATUS`], in every tool's `--help`), the reason on
//! stderr prefixed by the tool's name.

use crate::proto::messages::Role;
use std::process::ExitCode;

/// `--server URL`, `--token T` (or `VESSELSIM_TOKEN`) and `--role R`.
#[derive(clap::Args, Debug, Clone)]
pub struct ServerArgs {
    /// tcp://127.0.0.1:7878, shm://INSTANCE, or shm://INSTANCE@HOST:PORT
    /// for a master over shared memory (the role is taken over TCP there).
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

/// The exit statuses of every client tool, for `--help`.
pub const EXIT_STATUS: &str = "Exit status: 0 done; 2 bad arguments, input or connection; \
3 the server refused commands; 4 the server went away; 5 the server reported FAULT.";

/// How a tool's run ended other than well.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Ending {
    /// Bad arguments or input, no connection (status 2).
    Failed(String),
    /// The server refused commands the tool sent (status 3).
    Refused(String),
    /// The server went away mid-run (status 4).
    Gone(String),
    /// The server reported FAULT (status 5).
    Fault(String),
}

impl Ending {
    pub fn status(&self) -> u8 {
        match self {
            Ending::Failed(_) => 2,
            Ending::Refused(_) => 3,
            Ending::Gone(_) => 4,
            Ending::Fault(_) => 5,
        }
    }
}

impl From<String> for Ending {
    fn from(s: String) -> Self {
        Ending::Failed(s)
    }
}

impl From<&str> for Ending {
    fn from(s: &str) -> Self {
        Ending::Failed(s.to_string())
    }
}

impl From<crate::connection::ClientError> for Ending {
    fn from(e: crate::connection::ClientError) -> Self {
        use crate::connection::ClientError;
        match e {
            ClientError::Lost(_) => Ending::Gone(e.to_string()),
            ClientError::Refused(_) => Ending::Refused(e.to_string()),
            other => Ending::Failed(other.to_string()),
        }
    }
}

/// How a replay ended for its exit status: the first FAULT the server
/// reported, then the first command it refused.
pub fn ending_of(faults: &[String], errors: &[String]) -> Result<(), Ending> {
    if let Some(f) = faults.first() {
        return Err(Ending::Fault(format!("the server reported FAULT: {f}")));
    }
    match errors.first() {
        Some(e) => Err(Ending::Refused(format!(
            "the server refused {} commands, the first: {e}",
            errors.len()
        ))),
        None => Ok(()),
    }
}

/// A tool's report as one JSON object on stdout.
pub fn print_json(report: &impl serde::Serialize) -> Result<(), Ending> {
    let text = serde_json::to_string_pretty(report).map_err(|e| e.to_string())?;
    println!("{text}");
    Ok(())
}

/// The tool's exit: success, or `TOOL: error: …` and the status of how
/// it ended.
pub fn finish(tool: &str, result: Result<(), Ending>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let (Ending::Failed(m) | Ending::Refused(m) | Ending::Gone(m) | Ending::Fault(m)) = &e;
            eprintln!("{tool}: error: {m}");
            ExitCode::from(e.status())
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
