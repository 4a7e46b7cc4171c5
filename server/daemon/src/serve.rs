//! `vesseld serve`: builds the scene, starts the simulation thread, the
//! publisher thread and the TCP side, and shuts them down in order on
//! SIGINT or SIGTERM: the loop finishes its step, clients are told `Bye`,
//! sockets close, and the process exits 0.

use crate::bridge::{self, BridgeFeed, BridgeSettings};
use crate::command::{CommandLimits, CommandPath};
use crate::config::DaemonConfig;
use crate::control::Control;
use crate::convert::SceneIndex;
use crate::display::{DisplayFeed, DisplaySurface};
use crate::http;
use crate::igtl::{self, IgtlContext};
use crate::publish::{self, LatestStats, Registry};
use crate::realtime;
use crate::recorder::{self, RecordQueue};
use crate::rounded::rounded;
use crate::shared::Shared;
use crate::tcp::{self, Context};
use anyhow::{Context as _, Result};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use vesselsim::collision::ToolShape;
use vesselsim::mesh::Mesh;
use vesselsim::sim::Simulation;
use vesselsim_proto::codec::encode;
use vesselsim_proto::messages::{
    InstrumentDescription, Output, SceneDescription, ToolDescription, VisualDescription,
};
use vesselsim_proto::session::{SessionHeader, SessionWriter};

/// Snapshots in flight between the loop and the publisher.
const SNAPSHOTS: usize = 8;

fn scene_description(sim: &Simulation) -> SceneDescription {
    let surface_triangles: Vec<[u32; 3]> = match &sim.mesh {
        Mesh::Tet(m) => m.boundary_faces(),
        Mesh::Tri(m) => m.tris.clone(),
    }
    .into_iter()
    .map(|f| f.map(|i| i as u32))
    .collect();
    SceneDescription {
        units: "m".into(),
        element_kind: sim.info.element_kind.name().into(),
        rest_positions_m: sim.mesh.nodes().iter().map(|p| [p.x, p.y, p.z]).collect(),
        surface_triangles,
        visual: sim.visual.as_ref().map(|v| VisualDescription {
            rest_positions_m: v.mesh.nodes.iter().map(|p| [p.x, p.y, p.z]).collect(),
            triangles: v.mesh.tris.iter().map(|t| t.map(|i| i as u32)).collect(),
        }),
        tool: sim.contact.as_ref().map(|c| {
            let (shape, length_m) = match c.tool.shape {
                ToolShape::Sphere => ("sphere", 0.0),
                ToolShape::Capsule { length } => ("capsule", length),
            };
            ToolDescription {
                shape: shape.into(),
                radius_m: c.tool.radius,
                length_m,
            }
        }),
        instruments: sim
            .instruments
            .as_deref()
            .map(|inv| {
                (0..inv.len())
                    .map(|k| {
                        let setup = &inv.setups[k];
                        let spec = inv.deployed(k).spec();
                        InstrumentDescription {
                            name: setup.name.clone(),
                            kind: setup.kind.into(),
                            length_m: spec.length,
                            outer_diameter_m: spec.section.outer_diameter,
                            travel_m: setup.limits.travel,
                            max_speed_m_s: setup.limits.max_speed,
                            max_turn_rate_rad_s: setup.limits.max_turn_rate,
                        }
                    })
                    .collect()
            })
            .unwrap_or_default(),
    }
}

/// The one path every transport's commands take: the limits from the
/// config (the workspace: the scene's bounding box grown by 50 mm unless
/// given), the scene's nodes, the master's lease.
fn command_path(
    cfg: &DaemonConfig,
    sim: &Simulation,
    desc: &SceneDescription,
    visual_vertices: usize,
    shared: Arc<Shared>,
) -> CommandPath {
    let workspace = match cfg.workspace {
        Some(w) => (w.min, w.max),
        None => {
            let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
            for p in sim.mesh.nodes() {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k] - 0.05);
                    hi[k] = hi[k].max(p[k] + 0.05);
                }
            }
            (lo, hi)
        }
    };
    let limits = CommandLimits {
        workspace,
        quaternion_tolerance: 1e-3,
        max_force_n: cfg.max_force_n,
        nodes: desc.rest_positions_m.len() as u32,
        visual_vertices: visual_vertices as u32,
        instruments: sim
            .instruments
            .as_deref()
            .map(|inv| inv.setups.iter().map(|s| s.limits).collect())
            .unwrap_or_default(),
    };
    let scene = SceneIndex {
        rest_positions: desc.rest_positions_m.clone(),
        surface_nodes: sim
            .mesh
            .surface_nodes()
            .into_iter()
            .map(|i| i as u32)
            .collect(),
    };
    CommandPath::new(
        limits,
        scene,
        Control::new(
            cfg.master_policy,
            Duration::from_secs_f64(cfg.master_silence_s),
        ),
        shared,
    )
}

/// Where the served scene came from: a session recording embeds it.
pub struct SceneSource {
    pub origin: String,
    pub text: String,
    /// The folder relative mesh paths resolve against.
    pub dir: std::path::PathBuf,
}

/// Opens the session recording and starts its thread.
fn start_recorder(
    cfg: &DaemonConfig,
    source: &SceneSource,
    nodes: usize,
) -> Result<
    Option<(
        Arc<RecordQueue>,
        std::thread::JoinHandle<recorder::RecordSummary>,
    )>,
> {
    let Some(path) = &cfg.record else {
        return Ok(None);
    };
    let header = SessionHeader {
        server_version: env!("CARGO_PKG_VERSION").to_string(),
        scene_origin: source.origin.clone(),
        scene_toml: source.text.clone(),
        scene_dir: source.dir.display().to_string(),
        rate_hz: cfg.rate_hz,
        recovery_toml: toml::to_string(&cfg.recovery).context("recovery settings")?,
        started_unix_ns: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0),
    };
    let writer = SessionWriter::create(path, &header).context("session recording")?;
    let queue = RecordQueue::new(nodes, cfg.rate_hz);
    let handle = recorder::spawn(
        queue.clone(),
        writer,
        Duration::from_secs_f64(cfg.record_sync_ms * 1e-3),
        cfg.helper_nice,
    )?;
    tracing::info!(file = %path.display(), sync_ms = cfg.record_sync_ms, "recording the session");
    Ok(Some((queue, handle)))
}

pub fn serve(cfg: DaemonConfig, sim: Simulation, source: SceneSource) -> Result<()> {
    if cfg.shm {
        crate::iox_config::settle();
    }
    let n = sim.mesh.nodes().len();
    let recording = start_recorder(&cfg, &source, n)?;
    let visual_vertices = sim.visual.as_ref().map_or(0, |v| v.vertex_count());
    // Room for each instrument's longest centreline (every element of
    // its whole length inserted).
    let instrument_nodes: Vec<usize> = sim
        .instruments
        .as_deref()
        .map(|inv| {
            (0..inv.len())
                .map(|k| inv.deployed(k).most_nodes())
                .collect()
        })
        .unwrap_or_default();
    let shared = Shared::new(
        n,
        visual_vertices,
        &instrument_nodes,
        cfg.command_queue,
        SNAPSHOTS,
    );
    let registry: Registry = Arc::new(Mutex::new(Default::default()));
    let latest: LatestStats = Arc::new(Mutex::new(None));
    let desc = scene_description(&sim);
    let path = Arc::new(command_path(
        &cfg,
        &sim,
        &desc,
        visual_vertices,
        shared.clone(),
    ));
    let surface = Arc::new(DisplaySurface::of(&desc));
    let next_id = Arc::new(AtomicU64::new(1));
    let scene_message = http::scene_message(
        &surface,
        desc.tool.as_ref(),
        &desc.instruments,
        cfg.rate_hz,
        cfg.display_hz,
    );
    let ctx = tcp_context(&cfg, &shared, &path, &registry, &latest, desc, &next_id)?;
    let display = (cfg.igtl.is_some() || cfg.http.is_some())
        .then(|| DisplayFeed::new(surface.clone(), cfg.rate_hz, cfg.display_hz));

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    // Before any port is bound or the `listening` line printed: a
    // supervisor may send SIGINT the moment it reads that line, and a
    // signal that comes before its handler is lost (or kills the process
    // without a shutdown).
    let stop_signals = StopSignals::install(&runtime)?;
    let listeners = Listeners::bind(&runtime, &cfg, display.as_ref(), &path, &next_id)?;
    let (bridge_feed, bridge_thread, bridge_banner) = match cfg.zenoh {
        true => {
            let (f, t, b) = start_bridge(&cfg, &path, &sim, &next_id)?;
            (Some(f), Some(t), b)
        }
        false => (None, None, Vec::new()),
    };
    let publisher = spawn_publisher(&cfg, &shared, &registry, &latest, display, bridge_feed)?;
    let (estimate_port, estimator) = match crate::estimator::spawn(
        &sim,
        crate::estimator::ShadowSource {
            origin: source.origin.clone(),
            text: source.text.clone(),
            dir: source.dir.clone(),
        },
        cfg.rate_hz,
        cfg.estimate_hz,
        cfg.helper_nice,
    )? {
        Some((port, handle)) => {
            let link = port.link.clone();
            (Some(port), Some((link, handle)))
        }
        None => (None, None),
    };
    let sim_thread = spawn_loop(
        sim,
        &cfg,
        &shared,
        &publisher,
        recording.as_ref(),
        estimate_port,
    )?;
    let shm_threads = spawn_shm_threads(&cfg, &shared, path.clone(), &registry)?;
    // This thread runs the network from here on; the simulation thread,
    // spawned above, keeps the priority it inherited.
    crate::priority::lower_this_thread(cfg.helper_nice);
    announce(&cfg, &listeners, &shared, n, &bridge_banner);
    let (stop_tx, stop_rx) = tokio::sync::broadcast::channel(1);
    let viewers = start_viewers(
        &cfg,
        listeners.igtl,
        listeners.viewer,
        scene_message,
        &stop_tx,
        &path,
        &next_id,
    )?;
    runtime.spawn(watch_leases(path.clone(), stop_rx.resubscribe()));
    let server = runtime.spawn(tcp::serve(listeners.tcp, ctx, stop_rx));
    runtime.block_on(stop_signals.wait());
    tracing::info!("shutting down");
    shut_down(
        &runtime,
        Running {
            shared,
            sim_thread,
            publisher,
            bridge_thread,
            shm_threads,
            recording,
            viewers,
            stop_tx,
            server,
            estimator,
        },
    )
}

/// OpenIGTLink's socket, where it is, and its context.
type IgtlListener = (
    std::net::SocketAddr,
    tokio::net::TcpListener,
    Arc<IgtlContext>,
);
/// The browser viewer's socket, where it is, and the display feed.
type ViewerListener = (
    std::net::SocketAddr,
    tokio::net::TcpListener,
    Arc<crate::display::DisplaySender>,
);

/// The sockets `serve` listens on, bound before the banner names them.
struct Listeners {
    tcp: tokio::net::TcpListener,
    addr: std::net::SocketAddr,
    igtl: Option<IgtlListener>,
    viewer: Option<ViewerListener>,
}

impl Listeners {
    fn bind(
        runtime: &tokio::runtime::Runtime,
        cfg: &DaemonConfig,
        display: Option<&DisplayFeed>,
        path: &Arc<CommandPath>,
        next_id: &Arc<AtomicU64>,
    ) -> Result<Self> {
        let bind = |at: std::net::SocketAddr, what: &str| {
            runtime
                .block_on(tokio::net::TcpListener::bind(at))
                .with_context(|| format!("cannot listen{what} on {at}"))
        };
        let tcp = bind(cfg.listen, "")?;
        let addr = tcp.local_addr()?;
        let igtl = match (display, cfg.igtl) {
            (Some(feed), Some(at)) => {
                let l = bind(at, " for OpenIGTLink")?;
                let ictx = igtl_context(cfg, path, feed, next_id)?;
                Some((l.local_addr()?, l, ictx))
            }
            _ => None,
        };
        let viewer = match (display, cfg.http) {
            (Some(feed), Some(at)) => {
                let l = bind(at, " for the browser viewer")?;
                Some((l.local_addr()?, l, feed.sender()))
            }
            _ => None,
        };
        Ok(Listeners {
            tcp,
            addr,
            igtl,
            viewer,
        })
    }
}

/// The simulation thread, at the scene's rate.
fn spawn_loop(
    sim: Simulation,
    cfg: &DaemonConfig,
    shared: &Arc<Shared>,
    publisher: &std::thread::JoinHandle<()>,
    recording: Option<&(
        Arc<RecordQueue>,
        std::thread::JoinHandle<recorder::RecordSummary>,
    )>,
    estimator: Option<crate::estimator::EstimatorPort>,
) -> Result<std::thread::JoinHandle<Simulation>> {
    realtime::spawn(
        sim,
        shared.clone(),
        realtime::LoopSettings {
            rate_hz: cfg.rate_hz,
            recovery: cfg.recovery.clone(),
            spin: Duration::from_secs_f64(cfg.spin_us * 1e-6),
            shm_instance: cfg.shm.then(|| cfg.instance.clone()),
            loop_cpu: cfg.loop_cpu,
        },
        realtime::LoopOutputs {
            publisher: publisher.thread().clone(),
            recorder: recording.map(|(q, h)| (q.clone(), h.thread().clone())),
            estimator,
        },
    )
    .context("cannot start the simulation thread")
}

/// The lines a supervisor (or a test) reads: the port first.
fn announce(
    cfg: &DaemonConfig,
    listeners: &Listeners,
    shared: &Arc<Shared>,
    nodes: usize,
    bridge_banner: &[String],
) {
    let addr = listeners.addr;
    println!(
        "vesseld: listening on {addr} at {} Hz",
        rounded(cfg.rate_hz)
    );
    tracing::info!(%addr, rate_hz = %rounded(cfg.rate_hz), nodes, "serving");
    if cfg.shm {
        announce_shm(cfg, shared);
    }
    for line in bridge_banner {
        println!("vesseld: {line}");
    }
    if let Some((at, _, ictx)) = &listeners.igtl {
        let lines: String = (0..ictx.surface.instruments.len())
            .map(|k| {
                format!(
                    ", POLYDATA {} (line)",
                    igtl::instrument_device(&ictx.surface, k)
                )
            })
            .collect();
        println!(
            "vesseld: OpenIGTLink on {at} (POLYDATA {}{lines}, TRANSFORM {} out, TRANSFORM {} in; mm)",
            igtl::SURFACE_DEVICE,
            igtl::TOOL_OUT_DEVICE,
            cfg.igtl_tool
        );
        tracing::info!(%at, "serving OpenIGTLink");
    }
}

/// OpenIGTLink and the browser viewer, each on a runtime of its own.
#[allow(clippy::too_many_arguments)]
fn start_viewers(
    cfg: &DaemonConfig,
    igtl: Option<IgtlListener>,
    viewer: Option<ViewerListener>,
    scene_message: String,
    stop_tx: &tokio::sync::broadcast::Sender<()>,
    path: &Arc<CommandPath>,
    next_id: &Arc<AtomicU64>,
) -> Result<Vec<std::thread::JoinHandle<()>>> {
    let mut threads = Vec::new();
    if let Some((_, l, ictx)) = igtl {
        let stop = stop_tx.subscribe();
        threads.push(on_own_runtime(
            "vesseld-igtl",
            cfg.helper_nice,
            l,
            move |l| igtl::serve(l, ictx, stop),
        )?);
    }
    if let Some((at, l, sender)) = viewer {
        let hctx = Arc::new(viewer_context(
            cfg,
            at,
            sender,
            scene_message,
            stop_tx,
            path,
            next_id,
        )?);
        threads.push(on_own_runtime(
            "vesseld-http",
            cfg.helper_nice,
            l,
            move |l| http::serve(l, hctx),
        )?);
    }
    Ok(threads)
}

/// What runs while serving, for the shutdown.
struct Running {
    shared: Arc<Shared>,
    sim_thread: std::thread::JoinHandle<Simulation>,
    publisher: std::thread::JoinHandle<()>,
    bridge_thread: Option<std::thread::JoinHandle<()>>,
    shm_threads: Vec<std::thread::JoinHandle<()>>,
    recording: Option<(
        Arc<RecordQueue>,
        std::thread::JoinHandle<recorder::RecordSummary>,
    )>,
    viewers: Vec<std::thread::JoinHandle<()>>,
    stop_tx: tokio::sync::broadcast::Sender<()>,
    server: tokio::task::JoinHandle<()>,
    estimator: Option<(
        Arc<crate::estimator::EstimatorLink>,
        std::thread::JoinHandle<()>,
    )>,
}

/// Stops in order: the loop finishes its step, the publisher drains, the
/// bridge puts what is left and ends its leases, the recording closes,
/// then every connection says Bye and the viewers' threads end.
fn shut_down(runtime: &tokio::runtime::Runtime, r: Running) -> Result<()> {
    r.shared.stop.store(true, Ordering::Release);
    let sim = r
        .sim_thread
        .join()
        .map_err(|_| anyhow::anyhow!("simulation thread panicked"))?;
    r.publisher
        .join()
        .map_err(|_| anyhow::anyhow!("publisher thread panicked"))?;
    // The publisher gone, the bridge's queue closes.
    if let Some(b) = r.bridge_thread {
        b.join()
            .map_err(|_| anyhow::anyhow!("Zenoh bridge thread panicked"))?;
    }
    for j in r.shm_threads {
        let _ = j.join();
    }
    if let Some((link, thread)) = r.estimator {
        crate::estimator::stop(&link, thread);
    }
    if let Some(recording) = r.recording {
        close_recording(recording)?;
    }
    let _ = r.stop_tx.send(());
    let server = r.server;
    runtime.block_on(async {
        let _ = tokio::time::timeout(Duration::from_secs(1), server).await;
        tokio::time::sleep(Duration::from_millis(300)).await;
    });
    for v in r.viewers {
        if v.join().is_err() {
            tracing::error!("a viewer thread panicked");
        }
    }
    tracing::info!(
        steps = sim.steps,
        overruns = r.shared.overruns.load(Ordering::Relaxed),
        "stopped"
    );
    Ok(())
}

/// The one lease rule, whatever the master's transport: 50 times a second,
/// a master not heard from for `master_silence_s` loses the tool
/// ([`CommandPath::lapse_silent`]). On the TCP runtime: a timer, no more.
async fn watch_leases(path: Arc<CommandPath>, mut stop: tokio::sync::broadcast::Receiver<()>) {
    let mut every = tokio::time::interval(Duration::from_millis(20));
    every.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        tokio::select! {
            _ = stop.recv() => break,
            _ = every.tick() => path.lapse_silent(std::time::Instant::now()),
        }
    }
}

/// What every viewer shares, and the viewer's announcement: its address,
/// and the master page's full URL when the token was drawn here (printed
/// once, never logged: whoever reads it may take the tool).
fn viewer_context(
    cfg: &DaemonConfig,
    at: std::net::SocketAddr,
    display: Arc<crate::display::DisplaySender>,
    scene: String,
    shutdown: &tokio::sync::broadcast::Sender<()>,
    path: &Arc<CommandPath>,
    next_id: &Arc<AtomicU64>,
) -> Result<http::HttpContext> {
    let configured = cfg.token()?;
    let master_token = match &configured {
        Some(t) => t.clone(),
        None => crate::secret::random_hex().context("cannot draw the viewer's master token")?,
    };
    // Off loopback, the stream (the anatomy) is not for every host on
    // the network: observers need the token too.
    let observer_token = match (&configured, at.ip().is_loopback()) {
        (Some(t), _) => Some(t.clone()),
        (None, true) => None,
        (None, false) => Some(master_token.clone()),
    };
    println!("vesseld: browser viewer on http://{at}/");
    if configured.is_none() {
        let host = match at.ip().is_unspecified() {
            true => std::net::SocketAddr::new([127, 0, 0, 1].into(), at.port()),
            false => at,
        };
        println!("vesseld: the viewer's master page (this token is drawn anew at each start): http://{host}/?role=master&token={master_token}");
    }
    tracing::info!(%at, "serving the browser viewer");
    Ok(http::HttpContext {
        display,
        scene,
        origins: http::access::AllowedOrigins::for_listener(at, &cfg.http_origins),
        observer_token,
        master_token,
        stall: Duration::from_secs_f64(cfg.idle_timeout_s),
        shutdown: shutdown.clone(),
        path: path.clone(),
        next_id: next_id.clone(),
        max_commands_per_s: cfg.max_commands_per_s,
        max_viewers: cfg.max_clients,
    })
}

/// Serves `listener` with `serve` on a runtime and a thread of their own,
/// at the helpers' priority: viewers and trackers cannot take the time of
/// the runtime that carries the TCP haptic stream (150 reading viewers
/// took TCP's haptic samples from 1,295 to 782 per 2 s when they shared
/// it). The thread ends with `serve`, at shutdown.
fn on_own_runtime<F, Fut>(
    name: &str,
    nice: i32,
    listener: tokio::net::TcpListener,
    serve: F,
) -> Result<std::thread::JoinHandle<()>>
where
    F: FnOnce(tokio::net::TcpListener) -> Fut + Send + 'static,
    Fut: std::future::Future<Output = ()>,
{
    let listener = listener.into_std()?;
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let thread = std::thread::Builder::new()
        .name(name.to_string())
        .spawn(move || {
            crate::priority::lower_this_thread(nice);
            runtime.block_on(async move {
                match tokio::net::TcpListener::from_std(listener) {
                    Ok(l) => serve(l).await,
                    Err(e) => tracing::error!("a listener could not join its runtime: {e}"),
                }
                // Its connections say goodbye (a viewer's Close) before the
                // runtime and their tasks go.
                tokio::time::sleep(Duration::from_millis(300)).await;
            });
        })
        .with_context(|| format!("cannot start the {name} thread"))?;
    Ok(thread)
}

/// What every TCP connection shares: the config's bounds, the command
/// path, and the frames sent as they are (the scene, `Bye`).
fn tcp_context(
    cfg: &DaemonConfig,
    shared: &Arc<Shared>,
    path: &Arc<CommandPath>,
    registry: &Registry,
    latest: &LatestStats,
    desc: SceneDescription,
    next_id: &Arc<AtomicU64>,
) -> Result<Arc<Context>> {
    let nodes = desc.rest_positions_m.len();
    Ok(Arc::new(Context {
        shared: shared.clone(),
        path: path.clone(),
        registry: registry.clone(),
        latest_stats: latest.clone(),
        instance: cfg.instance.clone(),
        rate_hz: cfg.rate_hz,
        max_frame: cfg.max_frame_bytes,
        // A subscription listing every node (at most 5 bytes an index),
        // and room for the rest of the command.
        max_command_frame: (1024 + 5 * nodes).min(cfg.max_frame_bytes),
        client_queue: cfg.client_queue,
        handshake_timeout: Duration::from_secs_f64(cfg.handshake_timeout_s),
        idle_timeout: Duration::from_secs_f64(cfg.idle_timeout_s),
        token: cfg.token()?,
        max_clients: cfg.max_clients,
        max_commands_per_s: cfg.max_commands_per_s,
        scene_frame: Arc::new(
            encode(&Output::Scene(desc), cfg.max_frame_bytes)
                .context("scene too large for one frame")?,
        ),
        bye_frame: Arc::new(encode(&Output::Bye, cfg.max_frame_bytes)?),
        next_id: next_id.clone(),
    }))
}

/// What every OpenIGTLink connection shares: the same command path, token
/// and bounds as TCP, and the display feed.
fn igtl_context(
    cfg: &DaemonConfig,
    path: &Arc<CommandPath>,
    feed: &DisplayFeed,
    next_id: &Arc<AtomicU64>,
) -> Result<Arc<IgtlContext>> {
    Ok(Arc::new(IgtlContext {
        path: path.clone(),
        display: feed.sender(),
        surface: feed.surface().clone(),
        tool_device: cfg.igtl_tool.clone(),
        token: cfg.token()?,
        max_commands_per_s: cfg.max_commands_per_s,
        max_clients: cfg.max_clients,
        stall: Duration::from_secs_f64(cfg.idle_timeout_s),
        next_id: next_id.clone(),
        clients: Default::default(),
    }))
}

/// Opens the Zenoh bridge (its session, keys and thread) and says where
/// it listens. Before the loop starts: a configuration Zenoh refuses stops
/// `serve` with its reason.
fn start_bridge(
    cfg: &DaemonConfig,
    path: &Arc<CommandPath>,
    sim: &Simulation,
    next_id: &Arc<AtomicU64>,
) -> Result<(BridgeFeed, std::thread::JoinHandle<()>, Vec<String>)> {
    let prepared = bridge::zenoh_config(
        cfg.zenoh_config.as_deref(),
        &cfg.zenoh_listen,
        &cfg.instance,
        &cfg.zenoh_client_dir(),
    )?;
    let (endpoints, mut warnings) = bridge::listen_endpoints(&prepared.config);
    warnings.extend(bridge::unguarded(&prepared.config));
    let client_config = prepared.guard.as_ref().map(|g| g.client_config.clone());
    let mut scene = serde_json::to_value(scene_description(sim))?;
    scene["instance"] = cfg.instance.clone().into();
    scene["rate_hz"] = cfg.rate_hz.into();
    scene["frame_hz"] = cfg.zenoh_frame_hz.into();
    let started = bridge::start(
        BridgeSettings {
            instance: cfg.instance.clone(),
            zenoh: prepared,
            rate_hz: cfg.rate_hz,
            frame_hz: cfg.zenoh_frame_hz,
            token: cfg.token()?,
            max_commands_per_s: cfg.max_commands_per_s,
            helper_nice: cfg.helper_nice,
        },
        path.clone(),
        scene,
        next_id.clone(),
    )?;
    for w in &warnings {
        tracing::warn!("{w}");
    }
    let at = if endpoints.is_empty() {
        "the endpoints its configuration gives".to_string()
    } else {
        endpoints.join(", ")
    };
    tracing::info!(%at, "serving the Zenoh bridge");
    let mut banner: Vec<String> = warnings.iter().map(|w| format!("warning: {w}")).collect();
    banner.push(format!(
        "Zenoh bridge on {at} (vesselsim/{}/**)",
        cfg.instance
    ));
    if let Some(f) = client_config {
        banner.push(format!(
            "Zenoh clients on this host open {} (authenticated; only vesseld may publish or answer)",
            f.display()
        ));
    }
    Ok((started.0, started.1, banner))
}

/// The publisher thread: snapshots → every subscriber's frames.
fn spawn_publisher(
    cfg: &DaemonConfig,
    shared: &Arc<Shared>,
    registry: &Registry,
    latest: &LatestStats,
    display: Option<DisplayFeed>,
    bridge: Option<BridgeFeed>,
) -> Result<std::thread::JoinHandle<()>> {
    let (shared, registry, latest, max) = (
        shared.clone(),
        registry.clone(),
        latest.clone(),
        cfg.max_frame_bytes,
    );
    let nice = cfg.helper_nice;
    let watch = publish::Watch::new(cfg.overrun_warn_percent / 100.0);
    Ok(std::thread::Builder::new()
        .name("vesseld-publish".into())
        .spawn(move || {
            crate::priority::lower_this_thread(nice);
            publish::run(shared, registry, latest, max, watch, display, bridge)
        })?)
}

/// The shared-memory helpers: the janitor (dead nodes' resources) and the
/// command port. The command port failing leaves TCP served, and says so.
fn spawn_shm_threads(
    cfg: &DaemonConfig,
    shared: &Arc<Shared>,
    path: Arc<CommandPath>,
    registry: &Registry,
) -> Result<Vec<std::thread::JoinHandle<()>>> {
    if !cfg.shm {
        return Ok(Vec::new());
    }
    let mut threads = vec![crate::shm::spawn_janitor(shared.clone(), cfg.helper_nice)?];
    match crate::shm::spawn_command_port(
        &cfg.instance,
        path,
        registry.clone(),
        shared.clone(),
        cfg.max_frame_bytes,
        cfg.max_commands_per_s,
        cfg.helper_nice,
    ) {
        Ok(h) => threads.push(h),
        Err(e) => {
            println!("vesseld: shared-memory commands unavailable: {e}");
            tracing::error!("shared-memory commands unavailable: {e}");
        }
    }
    Ok(threads)
}

/// Waits (10 s at most) for the simulation thread to open the shared-memory
/// services and says on stdout and in the log whether it did: a supervisor
/// reading the banner learns it without parsing the log.
fn announce_shm(cfg: &DaemonConfig, shared: &Shared) {
    let t0 = std::time::Instant::now();
    while shared.shm_status.get().is_none() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(1));
    }
    match shared.shm_status.get() {
        Some(Ok(())) => {
            let names = vesselsim_proto::shm::ServiceNames::new(&cfg.instance);
            println!(
                "vesseld: shared memory {} | {} | {}",
                names.displacements,
                names.contact,
                names.commands_pattern()
            );
        }
        Some(Err(e)) => {
            println!("vesseld: shared memory unavailable, serving TCP only: {e}");
            tracing::error!("shared memory unavailable, serving TCP only: {e}")
        }
        None => {
            println!("vesseld: shared memory did not come up within 10 s; serving TCP only");
            tracing::error!("shared memory did not come up within 10 s; serving TCP only")
        }
    }
}

/// Stops the recorder once the loop has stopped, and logs what it wrote.
fn close_recording(
    (queue, handle): (
        Arc<RecordQueue>,
        std::thread::JoinHandle<recorder::RecordSummary>,
    ),
) -> Result<()> {
    queue.stop.store(true, Ordering::Release);
    handle.thread().unpark();
    let summary = handle
        .join()
        .map_err(|_| anyhow::anyhow!("recorder thread panicked"))?;
    tracing::info!(
        ticks = summary.ticks,
        bytes = summary.bytes,
        lost = queue.lost.load(Ordering::Relaxed),
        "session recording closed"
    );
    Ok(())
}

/// SIGINT (Ctrl-C) and SIGTERM, the two ways a person or a supervisor
/// stops the server, registered when installed rather than when first
/// awaited (tokio's `ctrl_c()` registers only on its first poll).
struct StopSignals {
    #[cfg(unix)]
    interrupt: tokio::signal::unix::Signal,
    #[cfg(unix)]
    terminate: tokio::signal::unix::Signal,
}

impl StopSignals {
    fn install(runtime: &tokio::runtime::Runtime) -> Result<Self> {
        let _context = runtime.enter();
        #[cfg(unix)]
        {
            use tokio::signal::unix::{signal, SignalKind};
            Ok(StopSignals {
                interrupt: signal(SignalKind::interrupt())
                    .context("cannot install the SIGINT handler")?,
                terminate: signal(SignalKind::terminate())
                    .context("cannot install the SIGTERM handler")?,
            })
        }
        #[cfg(not(unix))]
        Ok(StopSignals {})
    }

    async fn wait(self) {
        #[cfg(unix)]
        {
            let StopSignals {
                mut interrupt,
                mut terminate,
            } = self;
            tokio::select! {
                _ = interrupt.recv() => {},
                _ = terminate.recv() => {},
            }
        }
        #[cfg(not(unix))]
        {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
