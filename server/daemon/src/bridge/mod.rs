//! The Zenoh bridge, for clients beyond this host: `vesseld serve --zenoh
//! [CONFIG]` joins a Zenoh network (a peer listening on `zenoh_listen`,
//! loopback by default, or as the given Zenoh config file says) and
//! publishes under `vesselsim/<instance>/…` the displacement frames at
//! `zenoh_frame_hz`, every tick's contact sample and, in scenes with
//! instruments, every tick's joint sample (measured_js, measured_jf), in
//! the shared-memory layouts (see [`vesselsim_proto::bridge`] for the key space). Commands
//! come back on `command` and go through the same [`CommandPath`] as every
//! transport's, with the same token and the one-master rule
//! ([`claim`]). The contact force also goes out as ROS 2's
//! `geometry_msgs/msg/WrenchStamped` (CDR) on `wrench`, which a ROS 2 node
//! reads as the topic `/vesselsim/<instance>/wrench` through zenoh's ROS 2
//! bridge.
//!
//! The bridge has its own thread and its own Zenoh runtime: the publisher
//! thread hands it payloads through a bounded queue and never waits, the
//! simulation thread never sees it.

mod auth;
mod claim;
mod feed;
mod guard;
mod inbound;

pub use feed::BridgeFeed;
pub use guard::default_dir;

use crate::command::CommandPath;
use anyhow::{Context as _, Result};
use claim::Leases;
use feed::Outbound;
use inbound::Inbound;
use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, RecvTimeoutError};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vesselsim_proto::bridge::{
    BridgeKeys, CONTACT_SCHEMA, DISPLACEMENTS_SCHEMA, JOINTS_SCHEMA, WRENCH_TYPE,
};
use zenoh::bytes::Encoding;
use zenoh::qos::{CongestionControl, Priority};
use zenoh::sample::SampleKind;
use zenoh::Wait;

/// Payloads waiting for the bridge thread: a quarter second at 1 kHz of
/// contact samples, wrenches and joint samples, with frames and state
/// between them.
const QUEUE: usize = 768;

/// What the bridge is started with.
pub struct BridgeSettings {
    pub instance: String,
    pub zenoh: Prepared,
    pub rate_hz: f64,
    pub frame_hz: f64,
    pub token: Option<String>,
    pub max_commands_per_s: f64,
    pub helper_nice: i32,
}

/// The bridge's Zenoh configuration, and what was written for it.
pub struct Prepared {
    pub config: zenoh::Config,
    /// Without a configuration file: the bridge's own access control and
    /// the client configuration written for local clients.
    pub guard: Option<guard::Guarded>,
}

/// The bridge's Zenoh configuration: the file given, as it is, or else a
/// peer that listens on `listen` only, does not scout by multicast (so
/// nothing beyond what `listen` names can find it) and guards
/// `vesselsim/<instance>/**` with authentication and access control of its
/// own ([`guard`]), its client configuration written under `dir`. Its
/// passwords cross the link in the clear, so `listen` must be a loopback
/// endpoint: beyond this host it is refused, naming what a peer could do.
pub fn zenoh_config(
    file: Option<&Path>,
    listen: &str,
    instance: &str,
    dir: &Path,
) -> Result<Prepared> {
    if let Some(f) = file {
        let config = zenoh::Config::from_file(f)
            .map_err(|e| anyhow::anyhow!("{}: not a Zenoh configuration: {e}", f.display()))?;
        return Ok(Prepared {
            config,
            guard: None,
        });
    }
    if !is_loopback(listen) {
        anyhow::bail!(
            "zenoh_listen = {listen:?} without zenoh_config: the bridge's own access control \
             (generated passwords, a client configuration in a local file) is for clients on this \
             host; on a plain link beyond it anyone on the path reads the password, the streams and \
             a master's claim; listen on loopback, or give zenoh_config a file with mutual TLS, \
             usrpwd and access_control rules (config/zenoh.json5, docs/security.md)"
        );
    }
    let (config, guard) = guard::guarded_peer(listen, instance, dir)?;
    Ok(Prepared {
        config,
        guard: Some(guard),
    })
}

/// Zenoh sessions the bridge's own peer serves at once (Zenoh's default
/// is 1,000), as many as `max_clients`'s default; more are refused by
/// Zenoh before they are served.
const MAX_SESSIONS: usize = 64;
/// How long a link may take to finish Zenoh's handshake (authentication
/// included), and how many may be at it at once: a peer that connects and
/// says nothing is dropped after this, as the viewer drops a slow header.
const ACCEPT_TIMEOUT_MS: u64 = 5_000;
const ACCEPT_PENDING: usize = 16;
/// The largest message the bridge reassembles (Zenoh's default is 1 GiB):
/// it receives commands and claims of a few KiB at most.
const MAX_MESSAGE_BYTES: usize = 1 << 20;

/// A peer listening on `listen` only, without multicast scouting, with the
/// limits above.
fn default_peer(listen: &str) -> Result<zenoh::Config> {
    let mut c = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, key: &str, value: String| {
        c.insert_json5(key, &value)
            .map_err(|e| anyhow::anyhow!("zenoh_listen = {listen:?}: {e}"))
    };
    set(&mut c, "mode", "\"peer\"".into())?;
    set(
        &mut c,
        "listen/endpoints",
        serde_json::json!([listen]).to_string(),
    )?;
    set(&mut c, "scouting/multicast/enabled", "false".into())?;
    set(
        &mut c,
        "transport/unicast/max_sessions",
        MAX_SESSIONS.to_string(),
    )?;
    set(
        &mut c,
        "transport/unicast/accept_timeout",
        ACCEPT_TIMEOUT_MS.to_string(),
    )?;
    set(
        &mut c,
        "transport/unicast/accept_pending",
        ACCEPT_PENDING.to_string(),
    )?;
    set(
        &mut c,
        "transport/link/rx/max_message_size",
        MAX_MESSAGE_BYTES.to_string(),
    )?;
    Ok(c)
}

/// The endpoints a configuration listens on, and a warning for each that
/// other hosts reach in the clear: unauthenticated, anyone who reaches it
/// joins; authenticated by user and password, anyone on the path still
/// reads the stream and the secret a claim is answered with (only TLS
/// hides them).
pub fn listen_endpoints(c: &zenoh::Config) -> (Vec<String>, Vec<String>) {
    let list: Vec<String> = c
        .get_json("listen/endpoints")
        .ok()
        .and_then(|j| serde_json::from_str::<serde_json::Value>(&j).ok())
        .map(|v| match v {
            // Either a list, or one list per mode.
            serde_json::Value::Array(a) => a,
            serde_json::Value::Object(m) => m
                .get("peer")
                .or_else(|| m.get("router"))
                .and_then(|p| p.as_array().cloned())
                .unwrap_or_default(),
            _ => Vec::new(),
        })
        .unwrap_or_default()
        .into_iter()
        .filter_map(|e| e.as_str().map(str::to_string))
        .collect();
    let authenticated = c
        .get_json("transport/auth/usrpwd/user")
        .is_ok_and(|u| u != "null");
    let warnings = list
        .iter()
        .filter(|e| !e.starts_with("tls/") && !is_loopback(e))
        .map(|e| {
            if authenticated {
                format!("the Zenoh bridge listens on {e} in the clear: peers must give the password, but anyone on the path reads the stream and the secret a claim is answered with; use tls/ (see docs/security.md)")
            } else {
                format!("the Zenoh bridge listens on {e} in the clear and unauthenticated: anyone who reaches it reads the stream and may claim the tool with the token it sees go by (see docs/security.md)")
            }
        })
        .collect();
    (list, warnings)
}

/// What a configuration file without access control leaves open, said at
/// start: every admitted peer may put or answer under the bridge's keys.
pub fn unguarded(c: &zenoh::Config) -> Option<String> {
    let enabled = c
        .get_json("access_control/enabled")
        .is_ok_and(|e| e == "true");
    (!enabled).then(|| {
        "the Zenoh configuration enables no access_control: any peer it admits may declare its own \
         claim queryable (and read a master's token) and put samples under vesselsim/<instance>/**; \
         add rules that leave queryables and outputs to vesseld alone (docs/security.md), or run \
         --zenoh without a file on loopback, which does"
            .to_string()
    })
}

fn is_loopback(endpoint: &str) -> bool {
    let addr = endpoint.split_once('/').map_or(endpoint, |(_, a)| a);
    let addr = addr.split('#').next().unwrap_or(addr);
    let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
    let host = host.trim_start_matches('[').trim_end_matches(']');
    host == "localhost"
        || host
            .parse::<std::net::IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

/// Starts the bridge's thread, which opens the session and declares the
/// bridge's keys; returns once they are declared (or with why not), with
/// the publisher thread's end and the thread.
pub fn start(
    settings: BridgeSettings,
    path: Arc<CommandPath>,
    scene: serde_json::Value,
    next_id: Arc<AtomicU64>,
) -> Result<(BridgeFeed, std::thread::JoinHandle<()>)> {
    let keys = BridgeKeys::new(&settings.instance);
    let (tx, rx) = sync_channel(QUEUE);
    let leases = Arc::new(Leases::new(
        path.clone(),
        keys.clone(),
        settings.token.clone(),
        next_id,
    ));
    let inbound = Arc::new(Inbound::new(
        path,
        leases.clone(),
        keys.clone(),
        settings.max_commands_per_s,
        tx.clone(),
    ));
    let feed = BridgeFeed::new(tx, settings.rate_hz, settings.frame_hz);
    let lost = feed.lost.clone();
    let (nice, Prepared { config, guard }) = (settings.helper_nice, settings.zenoh);
    let (up_tx, up_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    let thread = std::thread::Builder::new()
        .name("vesseld-zenoh".into())
        .spawn(move || {
            // Zenoh starts its runtime's threads on first use, from this
            // thread: they inherit its lower priority, so none of them
            // competes with the simulation thread.
            crate::priority::lower_this_thread(nice);
            let session = match zenoh::open(config).wait() {
                Ok(s) => s,
                Err(e) => {
                    let _ = up_tx.send(Err(format!(
                        "the Zenoh bridge cannot open its session: {e}"
                    )));
                    return;
                }
            };
            let state = Arc::new(Mutex::new(String::from(
                r#"{"state":"disabled","tick":0,"sim_time_s":0.0,"reason":""}"#,
            )));
            match declare(&session, &keys, &leases, &inbound, &state, scene) {
                Ok(declared) => {
                    let _ = up_tx.send(Ok(()));
                    run(&rx, &declared, &leases, &state, &lost);
                    leases.release_all();
                }
                Err(e) => {
                    let _ = up_tx.send(Err(format!(
                        "the Zenoh bridge cannot declare its keys: {e}"
                    )));
                }
            }
            if let Err(e) = session.close().wait() {
                tracing::warn!("the Zenoh session did not close cleanly: {e}");
            }
            // Its client configuration goes with the session it opened.
            drop(guard);
        })
        .context("the Zenoh bridge's thread")?;
    match up_rx.recv() {
        Ok(Ok(())) => Ok((feed, thread)),
        Ok(Err(why)) => {
            let _ = thread.join();
            Err(anyhow::anyhow!(why))
        }
        Err(_) => Err(anyhow::anyhow!(
            "the Zenoh bridge's thread ended while starting"
        )),
    }
}

/// Everything the bridge declared; undeclared when dropped.
struct Declared {
    displacements: zenoh::pubsub::Publisher<'static>,
    contact: zenoh::pubsub::Publisher<'static>,
    joints: zenoh::pubsub::Publisher<'static>,
    wrench: zenoh::pubsub::Publisher<'static>,
    state: zenoh::pubsub::Publisher<'static>,
    error_estimate: zenoh::pubsub::Publisher<'static>,
    refusals: zenoh::pubsub::Publisher<'static>,
    _queryables: Vec<zenoh::query::Queryable<()>>,
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    _alive: zenoh::liveliness::LivelinessToken,
}

type ZResult<T> = zenoh::Result<T>;

fn declare(
    session: &zenoh::Session,
    keys: &BridgeKeys,
    leases: &Arc<Leases>,
    inbound: &Arc<Inbound>,
    state: &Arc<Mutex<String>>,
    scene: serde_json::Value,
) -> ZResult<Declared> {
    let binary = |key: &str, schema: &str, priority| {
        session
            .declare_publisher(key.to_string())
            .encoding(Encoding::APPLICATION_OCTET_STREAM.with_schema(schema))
            // A subscriber that cannot keep up loses samples; the bridge
            // never waits for it.
            .congestion_control(CongestionControl::Drop)
            .priority(priority)
            .express(true)
            .wait()
    };
    let json = |key: &str| {
        session
            .declare_publisher(key.to_string())
            .encoding(Encoding::APPLICATION_JSON)
            .congestion_control(CongestionControl::Drop)
            .wait()
    };
    let scene = scene.to_string();
    let latest = state.clone();
    let claims = leases.clone();
    let claim_key = keys.claim.clone();
    let (scene_key, state_key) = (keys.scene.clone(), keys.state.clone());
    let queryables = vec![
        session
            .declare_queryable(keys.scene.clone())
            .callback(move |q| reply_json(&q, &scene_key, Ok(scene.clone())))
            .wait()?,
        session
            .declare_queryable(keys.state.clone())
            .callback(move |q| {
                let s = latest.lock().map(|s| s.clone()).unwrap_or_default();
                reply_json(&q, &state_key, Ok(s))
            })
            .wait()?,
        session
            .declare_queryable(keys.claim.clone())
            .callback(move |q| {
                // A claim names its key: a query on a wildcard that only
                // covers it (a tool listing `vesselsim/**`) is not one, and
                // must not take the tool.
                if q.key_expr().as_str() != claim_key {
                    return;
                }
                let payload = q
                    .payload()
                    .map(|p| p.to_bytes().to_vec())
                    .unwrap_or_default();
                let answer = claims.claim(&payload).map(|v| v.to_string()).map_err(|r| {
                    serde_json::json!({"code": format!("{:?}", r.code), "message": r.message})
                        .to_string()
                });
                reply_json(&q, &claim_key, answer)
            })
            .wait()?,
    ];
    let commands = inbound.clone();
    let masters = leases.clone();
    let subscribers = vec![
        session
            .declare_subscriber(keys.command.clone())
            .callback(move |s| {
                let mac = s.attachment().map(|a| a.to_bytes());
                commands.on_sample(&s.payload().to_bytes(), mac.as_deref())
            })
            .wait()?,
        session
            .liveliness()
            .declare_subscriber(keys.masters.clone())
            .history(true)
            .callback(move |s| match s.kind() {
                SampleKind::Put => masters.alive(s.key_expr().as_str()),
                SampleKind::Delete => masters.gone(s.key_expr().as_str()),
            })
            .wait()?,
    ];
    Ok(Declared {
        displacements: binary(
            &keys.displacements,
            DISPLACEMENTS_SCHEMA,
            Priority::DataHigh,
        )?,
        contact: binary(&keys.contact, CONTACT_SCHEMA, Priority::RealTime)?,
        joints: binary(&keys.joints, JOINTS_SCHEMA, Priority::RealTime)?,
        wrench: session
            .declare_publisher(keys.wrench.clone())
            .encoding(Encoding::APPLICATION_CDR.with_schema(WRENCH_TYPE))
            .congestion_control(CongestionControl::Drop)
            .priority(Priority::RealTime)
            .express(true)
            .wait()?,
        state: json(&keys.state)?,
        error_estimate: json(&keys.error_estimate)?,
        refusals: json(&keys.refusals)?,
        _queryables: queryables,
        _subscribers: subscribers,
        _alive: session
            .liveliness()
            .declare_token(keys.server.clone())
            .wait()?,
    })
}

/// Answers a query with JSON, or with an error reply carrying JSON.
/// Replies to `q` under the queryable's own `key` (the query's may be a
/// wildcard that also covers others).
fn reply_json(q: &zenoh::query::Query, key: &str, answer: Result<String, String>) {
    let sent = match answer {
        Ok(body) => q
            .reply(key.to_string(), body)
            .encoding(Encoding::APPLICATION_JSON)
            .wait(),
        Err(body) => q
            .reply_err(body)
            .encoding(Encoding::APPLICATION_JSON)
            .wait(),
    };
    if let Err(e) = sent {
        tracing::info!(key = %q.key_expr(), "a Zenoh query's reply was not sent: {e}");
    }
}

/// Puts what the publisher thread hands over until it stops, and ends the
/// leases of masters that never showed their liveliness.
fn run(
    rx: &Receiver<Outbound>,
    d: &Declared,
    leases: &Leases,
    state: &Mutex<String>,
    lost: &AtomicU64,
) {
    let mut told_lost = 0;
    let mut last_check = Instant::now();
    loop {
        let item = match rx.recv_timeout(Duration::from_millis(100)) {
            Ok(item) => Some(item),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        let sent = match item {
            Some(Outbound::Displacements(b)) => d.displacements.put(b).wait(),
            Some(Outbound::Contact(b)) => d.contact.put(b).wait(),
            Some(Outbound::Joints(b)) => d.joints.put(b).wait(),
            Some(Outbound::Wrench(b)) => d.wrench.put(b).wait(),
            Some(Outbound::State(s)) => {
                if let Ok(mut latest) = state.lock() {
                    latest.clone_from(&s);
                }
                d.state.put(s).wait()
            }
            Some(Outbound::Refusal(s)) => d.refusals.put(s).wait(),
            Some(Outbound::Estimate(s)) => d.error_estimate.put(s).wait(),
            Some(Outbound::Stop) => break,
            None => Ok(()),
        };
        if let Err(e) = sent {
            tracing::warn!("the Zenoh bridge could not publish: {e}");
        }
        if last_check.elapsed() >= Duration::from_millis(100) {
            last_check = Instant::now();
            leases.expire(last_check);
            let now_lost = lost.load(Ordering::Relaxed);
            if now_lost > told_lost {
                tracing::warn!(
                    lost = now_lost - told_lost,
                    "the Zenoh bridge fell behind: payloads dropped before the network"
                );
                told_lost = now_lost;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("vesselsim-bridge-{name}-{}", std::process::id()))
    }

    #[test]
    fn the_default_listens_on_loopback_guarded_and_is_not_warned_about() {
        let p = zenoh_config(None, "tcp/127.0.0.1:7447", "unit", &scratch("default")).unwrap();
        assert!(p.guard.is_some());
        assert_eq!(unguarded(&p.config), None);
        let c = p.config;
        let (at, warnings) = listen_endpoints(&c);
        assert_eq!(at, vec!["tcp/127.0.0.1:7447".to_string()]);
        assert!(warnings.is_empty(), "{warnings:?}");
        assert_eq!(
            c.get_json("scouting/multicast/enabled").unwrap(),
            "false",
            "the default must not announce itself on the LAN"
        );
        for (key, want) in [
            ("transport/unicast/max_sessions", "64"),
            ("transport/unicast/accept_timeout", "5000"),
            ("transport/link/rx/max_message_size", "1048576"),
        ] {
            assert_eq!(c.get_json(key).unwrap(), want, "{key}");
        }
    }

    #[test]
    fn an_open_endpoint_is_warned_about_and_tls_or_loopback_is_not() {
        for (endpoint, warned) in [
            ("tcp/0.0.0.0:7447", true),
            ("tcp/192.168.1.20:7447", true),
            ("tcp/[::1]:7447", false),
            ("tcp/localhost:7447", false),
            ("tls/0.0.0.0:7447", false),
        ] {
            let c = default_peer(endpoint).unwrap();
            let (_, warnings) = listen_endpoints(&c);
            assert_eq!(!warnings.is_empty(), warned, "{endpoint}: {warnings:?}");
            // Without a file of its own, only loopback is served at all.
            let loopback = endpoint.contains("[::1]") || endpoint.contains("localhost");
            let dir = scratch("open");
            assert_eq!(
                zenoh_config(None, endpoint, "unit", &dir).is_ok(),
                loopback,
                "{endpoint}"
            );
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn a_password_on_a_plain_link_is_still_warned_about() {
        let mut c = default_peer("tcp/0.0.0.0:7447").unwrap();
        assert!(unguarded(&c).is_some(), "a peer without access_control");
        c.insert_json5(
            "transport/auth/usrpwd",
            r#"{ user: "console", password: "x", dictionary_file: "/dev/null" }"#,
        )
        .unwrap();
        let (_, warnings) = listen_endpoints(&c);
        assert_eq!(warnings.len(), 1, "{warnings:?}");
        assert!(
            warnings[0].contains("reads the stream and the secret"),
            "{warnings:?}"
        );
    }

    #[test]
    fn the_shipped_cross_host_configuration_is_read_by_zenoh_and_not_warned_about() {
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/zenoh.json5");
        let c = zenoh_config(Some(&file), "unused", "unit", &scratch("unused"))
            .unwrap()
            .config;
        assert_eq!(
            unguarded(&c),
            None,
            "its access_control rules were not read"
        );
        let (at, warnings) = listen_endpoints(&c);
        assert_eq!(at, vec!["tls/0.0.0.0:7447".to_string()]);
        assert!(warnings.is_empty(), "{warnings:?}");
    }
}
