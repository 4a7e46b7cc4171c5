//! `vesseld serve` settings, from `config/vesseld.toml` (every setting
//! documented there with its default) and the command line, which wins.

use crate::command::number;
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// Scene file; the embedded default scene when absent.
    pub scene: Option<PathBuf>,
    /// TCP address; loopback by default.
    pub listen: SocketAddr,
    /// Shared-memory service prefix: services are `vesselsim/<instance>/…`.
    pub instance: String,
    /// Serve the shared-memory transport too.
    pub shm: bool,
    /// Simulation rate (Hz).
    pub rate_hz: f64,
    /// Microseconds before each deadline the loop stops sleeping and spins.
    pub spin_us: f64,
    /// Largest frame body accepted or sent (bytes).
    pub max_frame_bytes: usize,
    /// Commands waiting for the next step, across all clients.
    pub command_queue: usize,
    /// Frames waiting for each client's socket; beyond it frames are dropped.
    pub client_queue: usize,
    /// Seconds a new connection has to send its Hello.
    pub handshake_timeout_s: f64,
    /// Seconds after which a client with no subscription that sent
    /// nothing, or whose socket took nothing, is closed.
    pub idle_timeout_s: f64,
    /// The largest `servo_cf` force (N) a command may ask for.
    pub max_force_n: f64,
    /// Log filter (tracing's env-filter syntax).
    pub log: String,
    /// What the loop does when a step diverges.
    pub recovery: RecoveryConfig,
    /// A file holding the token clients must present (first line, trimmed);
    /// no token is required when absent.
    pub token_file: Option<PathBuf>,
    /// A second master: "refuse" it, or let it "take-over" (the first is
    /// told and becomes read-only).
    pub master_policy: MasterPolicy,
    /// Seconds a master may send nothing and keep the tool, whatever its
    /// transport (the client library's heartbeat is 100 ms, hence 0.5 s
    /// at least).
    pub master_silence_s: f64,
    /// Connected TCP clients at most; more are refused (Busy).
    pub max_clients: usize,
    /// Commands one client may send per second; the excess is dropped,
    /// counted and the client told (Busy).
    pub max_commands_per_s: f64,
    /// Where `servo_cp` may put the tool (m); the scene's bounding box
    /// grown by 50 mm when absent.
    pub workspace: Option<Workspace>,
    /// Session recording: every applied command and every tick's outputs
    /// appended to this file (`vessel-record replay` reads it back).
    pub record: Option<PathBuf>,
    /// Milliseconds between flush-and-sync of the recording; after a crash
    /// the file is whole up to the last sync.
    pub record_sync_ms: f64,
    /// How much lower than the simulation thread the helper threads run
    /// (nice steps, 0 to 19; 0: the same).
    pub helper_nice: i32,
    /// CPUs the daemon runs on (all its threads); every CPU when absent.
    pub cpu_affinity: Option<Vec<usize>>,
    /// A CPU for the simulation thread alone; the daemon's other threads
    /// run on the rest of `cpu_affinity` (or of every CPU).
    pub loop_cpu: Option<usize>,
    /// A second in which more than this share of ticks (%) was skipped is
    /// logged at WARN.
    pub overrun_warn_percent: f64,
    /// OpenIGTLink address (3D Slicer); off when absent.
    pub igtl: Option<SocketAddr>,
    /// The OpenIGTLink TRANSFORM device whose poses drive the tool.
    pub igtl_tool: String,
    /// The browser viewer's address; off when absent.
    pub http: Option<SocketAddr>,
    /// Origins (`http://HOST[:PORT]`) whose pages may open the viewer's
    /// WebSocket besides the viewer's own addresses.
    pub http_origins: Vec<String>,
    /// Frames a second sent to viewers (browser, OpenIGTLink).
    pub display_hz: f64,
    /// Checks of a reduced model against its fine model a second, at most
    /// (each takes a fine solve or two on a helper thread; it runs slower
    /// when they take longer). 0: none.
    pub estimate_hz: f64,
    /// Bridge to a Zenoh network (clients on other hosts); off by default.
    pub zenoh: bool,
    /// The bridge's Zenoh configuration file (JSON5), used as it is; when
    /// absent, a peer listening on `zenoh_listen` without multicast
    /// scouting.
    pub zenoh_config: Option<PathBuf>,
    /// Where the bridge listens without a Zenoh configuration file.
    pub zenoh_listen: String,
    /// Where a bridge without a configuration file writes its client
    /// configuration (0600, in a 0700 directory); by default
    /// `$XDG_RUNTIME_DIR/vesselsim`.
    pub zenoh_client_dir: Option<PathBuf>,
    /// Displacement frames a second the bridge publishes (contact samples
    /// go out every tick).
    pub zenoh_frame_hz: f64,
}

#[derive(Debug, Clone, Copy, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Workspace {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

pub use crate::control::MasterPolicy;

pub use vesselsim::tick::RecoveryConfig;

impl Default for DaemonConfig {
    fn default() -> Self {
        DaemonConfig {
            scene: None,
            listen: "127.0.0.1:7878".parse().expect("valid literal"),
            instance: "vesseld".to_string(),
            shm: true,
            rate_hz: 1000.0,
            spin_us: 0.0,
            max_frame_bytes: vesselsim_proto::codec::DEFAULT_MAX_FRAME,
            command_queue: 4096,
            client_queue: 64,
            handshake_timeout_s: 2.0,
            idle_timeout_s: 30.0,
            max_force_n: 100.0,
            log: "info".to_string(),
            recovery: RecoveryConfig::default(),
            token_file: None,
            master_policy: MasterPolicy::Refuse,
            master_silence_s: crate::control::MASTER_SILENCE.as_secs_f64(),
            max_clients: 64,
            max_commands_per_s: 5000.0,
            workspace: None,
            record: None,
            record_sync_ms: 100.0,
            helper_nice: 5,
            cpu_affinity: None,
            loop_cpu: None,
            overrun_warn_percent: 1.0,
            igtl: None,
            http: None,
            http_origins: Vec::new(),
            igtl_tool: "Tool".to_string(),
            display_hz: 30.0,
            estimate_hz: 20.0,
            zenoh: false,
            zenoh_config: None,
            zenoh_listen: "tcp/127.0.0.1:7447".to_string(),
            zenoh_client_dir: None,
            zenoh_frame_hz: 60.0,
        }
    }
}

impl DaemonConfig {
    /// Where the Zenoh bridge's client configuration goes.
    pub fn zenoh_client_dir(&self) -> PathBuf {
        self.zenoh_client_dir
            .clone()
            .unwrap_or_else(crate::bridge::default_dir)
    }

    /// The token clients must present, read from `token_file`: its first
    /// line, trimmed; an empty or unreadable file is an error (never "no
    /// token", which would silently open the server).
    pub fn token(&self) -> anyhow::Result<Option<String>> {
        let Some(path) = &self.token_file else {
            return Ok(None);
        };
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("token_file {}: cannot read: {e}", path.display()))?;
        let token = text.lines().next().unwrap_or("").trim().to_string();
        anyhow::ensure!(
            token.len() >= 16,
            "token_file {}: the token is {} characters; expected at least 16",
            path.display(),
            token.len()
        );
        Ok(Some(token))
    }

    /// Reads a config file; every error names the file and the field.
    pub fn load(path: &std::path::Path) -> anyhow::Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("{}: cannot read: {e}", path.display()))?;
        let mut cfg: DaemonConfig = toml::from_str(&text)
            .map_err(|e| anyhow::anyhow!("{}: {}", path.display(), e.to_string().trim_end()))?;
        if let Some(t) = &cfg.token_file {
            if t.is_relative() {
                cfg.token_file = Some(path.parent().unwrap_or(std::path::Path::new(".")).join(t));
            }
        }
        if let Some(scene) = &cfg.scene {
            if scene.is_relative() {
                cfg.scene = Some(
                    path.parent()
                        .unwrap_or(std::path::Path::new("."))
                        .join(scene),
                );
            }
        }
        cfg.check()
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        Ok(cfg)
    }

    pub fn check(&self) -> Result<(), String> {
        self.check_bounds()?;
        if !(self.spin_us >= 0.0 && self.spin_us <= 1e6 / self.rate_hz) {
            return Err(format!(
                "spin_us = {}: expected 0 to one period ({} µs)",
                self.spin_us,
                1e6 / self.rate_hz
            ));
        }
        if self.instance.is_empty()
            || !self
                .instance
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
        {
            return Err(format!(
                "instance = {:?}: expected letters, digits, '-' or '_'",
                self.instance
            ));
        }
        if !(self.estimate_hz >= 0.0 && self.estimate_hz <= self.rate_hz) {
            return Err(format!(
                "estimate_hz = {}: expected 0 (no checks) to rate_hz = {} Hz",
                number(self.estimate_hz),
                number(self.rate_hz)
            ));
        }
        if !(self.display_hz > 0.0 && self.display_hz <= self.rate_hz) {
            return Err(format!(
                "display_hz = {}: expected more than 0 and at most rate_hz = {} Hz",
                number(self.display_hz),
                number(self.rate_hz)
            ));
        }
        if let (Some(f), false) = (&self.zenoh_config, self.zenoh) {
            return Err(format!(
                "zenoh_config = {:?} is given but the bridge is off: set zenoh = true (or pass --zenoh) to use it",
                f.display().to_string()
            ));
        }
        if !(self.zenoh_frame_hz > 0.0 && self.zenoh_frame_hz <= self.rate_hz) {
            return Err(format!(
                "zenoh_frame_hz = {}: expected more than 0 and at most rate_hz = {} Hz",
                number(self.zenoh_frame_hz),
                number(self.rate_hz)
            ));
        }
        for origin in &self.http_origins {
            crate::http::access::check_origin(origin)?;
        }
        if self.igtl_tool.is_empty() || self.igtl_tool.len() > 20 || !self.igtl_tool.is_ascii() {
            return Err(format!(
                "igtl_tool = {:?}: expected an ASCII device name of 1 to 20 characters (OpenIGTLink's field)",
                self.igtl_tool
            ));
        }
        if !(self.overrun_warn_percent > 0.0 && self.overrun_warn_percent <= 100.0) {
            return Err(format!(
                "overrun_warn_percent = {}: expected a share in (0, 100] %",
                self.overrun_warn_percent
            ));
        }
        if let Some(w) = &self.workspace {
            if !(0..3).all(|k| w.min[k].is_finite() && w.max[k].is_finite() && w.min[k] < w.max[k])
            {
                return Err(format!(
                    "workspace = {{ min = {:?}, max = {:?} }}: expected finite corners with min < max on every axis (m)",
                    w.min, w.max
                ));
            }
        }
        if !(self.record_sync_ms >= 1.0 && self.record_sync_ms <= 60_000.0) {
            return Err(format!(
                "record_sync_ms = {}: expected 1 to 60000 ms",
                self.record_sync_ms
            ));
        }
        if let Some(cpus) = &self.cpu_affinity {
            if cpus.is_empty() || cpus.iter().any(|&c| c >= 1024) {
                return Err(format!(
                    "cpu_affinity = {cpus:?}: expected a non-empty list of CPU numbers (0 to 1023)"
                ));
            }
        }
        if let Some(c) = self.loop_cpu {
            if c >= 1024 {
                return Err(format!("loop_cpu = {c}: expected a CPU number (0 to 1023)"));
            }
            if let Some(cpus) = self.cpu_affinity.as_ref().filter(|v| !v.contains(&c)) {
                return Err(format!(
                    "loop_cpu = {c}: not in cpu_affinity = {cpus:?}; the loop's CPU must be one of the daemon's"
                ));
            }
        }
        if !(0..=19).contains(&self.helper_nice) {
            return Err(format!(
                "helper_nice = {}: expected 0 to 19 (nice steps below the simulation thread)",
                self.helper_nice
            ));
        }
        let r = &self.recovery;
        if !(r.max_speed_m_s > 0.0 && r.max_speed_m_s.is_finite()) {
            return Err(format!(
                "recovery.max_speed_m_s = {}: expected a speed > 0 in m/s",
                r.max_speed_m_s
            ));
        }
        if !(r.hold_s >= 0.0 && r.hold_s.is_finite()) {
            return Err(format!(
                "recovery.hold_s = {}: expected seconds >= 0",
                r.hold_s
            ));
        }
        if r.max_halvings > 6 {
            return Err(format!(
                "recovery.max_halvings = {}: expected 0 to 6 (64 sub-steps a tick)",
                r.max_halvings
            ));
        }
        if !(r.damping_factor >= 1.0 && r.damping_factor.is_finite()) {
            return Err(format!(
                "recovery.damping_factor = {}: expected a factor >= 1",
                r.damping_factor
            ));
        }
        Ok(())
    }
}

/// A setting's range: what the daemon can run with. Every number of the
/// config is checked against one, by name, before anything starts.
fn within(name: &str, value: f64, lo: f64, hi: f64, what: &str) -> Result<(), String> {
    // `!(..)` so that NaN is out of every range.
    if !(value >= lo && value <= hi) {
        return Err(format!(
            "{name} = {}: expected {} to {} {what}",
            number(value),
            number(lo),
            number(hi)
        ));
    }
    Ok(())
}

/// [`within`] for counts.
fn count_within(name: &str, value: usize, lo: usize, hi: usize, what: &str) -> Result<(), String> {
    if !(lo..=hi).contains(&value) {
        return Err(format!("{name} = {value}: expected {lo} to {hi} {what}"));
    }
    Ok(())
}

impl DaemonConfig {
    /// The numbers whose extremes abort, hang or exhaust memory: each kept
    /// to a range that can run.
    fn check_bounds(&self) -> Result<(), String> {
        within("rate_hz", self.rate_hz, 1.0, 100_000.0, "Hz")?;
        within(
            "handshake_timeout_s",
            self.handshake_timeout_s,
            0.01,
            60.0,
            "s",
        )?;
        within("idle_timeout_s", self.idle_timeout_s, 1.0, 3600.0, "s")?;
        within("master_silence_s", self.master_silence_s, 0.5, 3600.0, "s")?;
        count_within(
            "max_frame_bytes",
            self.max_frame_bytes,
            1024,
            256 << 20,
            "bytes",
        )?;
        count_within("command_queue", self.command_queue, 1, 65_536, "commands")?;
        count_within("client_queue", self.client_queue, 1, 4096, "frames")?;
        count_within(
            "max_clients",
            self.max_clients,
            1 + crate::tcp::RESERVED_SLOTS,
            10_000,
            "clients (two slots are kept for a master and a haptic loop)",
        )?;
        within(
            "max_commands_per_s",
            self.max_commands_per_s,
            1.0,
            1e6,
            "commands/s",
        )?;
        within("max_force_n", self.max_force_n, 1e-3, 1e4, "N")?;
        Ok(())
    }
}
