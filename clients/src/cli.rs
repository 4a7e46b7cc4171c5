//! What every client tool's command line shares: where the server is and
//! the token it may require, and how a tool ends (exit 0, or the error on
//! stderr prefixed by the tool's name and exit 2).

use std::process::ExitCode;

/// `--server URL` and `--token T` (or `VESSELSIM_TOKEN`).
#[derive(clap::Args, Debug, Clone)]
pub struct ServerArgs {
    /// tcp://127.0.0.1:7878 or shm://INSTANCE.
    #[arg(long, default_value = "tcp://127.0.0.1:7878")]
    pub server: String,
    /// The token a server started with --token-file requires.
    #[arg(long, env = "VESSELSIM_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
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
