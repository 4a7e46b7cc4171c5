//! The publisher thread: takes the simulation thread's snapshots, encodes
//! what each client subscribed to, and offers it to that client's bounded
//! queue. A full queue drops the frame for that client only (counted and
//! reported in its next frame); the simulation never waits for anyone.
//! Statistics go to the log once a second from here, not from the loop.

use crate::rounded::rounded;
use crate::shared::{Shared, Snapshot};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc;
use vesselsim_proto::codec::encode;
use vesselsim_proto::messages::{
    DisplacementFrame, ErrorCode, ErrorReport, Output, ServerState, StateReport, StepStats,
    Subscribe,
};

/// One connected client, as the publisher sees it.
pub struct Client {
    /// The role of its handshake (slots are kept by role).
    pub role: vesselsim_proto::messages::Role,
    pub subscription: Option<Subscribe>,
    /// Node indices of the displacement stream, resolved at subscribe time.
    pub nodes: Vec<u32>,
    /// The stream is of the visual model's vertices, not the nodes.
    pub visual: bool,
    pub tx: mpsc::Sender<Arc<Vec<u8>>>,
    pub dropped: u64,
    pub last_state: Option<ServerState>,
}

pub type Registry = Arc<Mutex<HashMap<u64, Client>>>;

/// Latest statistics, for `get_stats`.
pub type LatestStats = Arc<Mutex<Option<StepStats>>>;

/// An encoded frame, or none when it could not be (too large).
type Encoded = Option<Arc<Vec<u8>>>;

/// A displacement frame encoded this tick, by what makes it differ: visual
/// vertices or nodes, frames lost before, the node list.
type StreamFrame = (bool, u64, Vec<u32>, Arc<Vec<u8>>);

/// `client`'s displacement frame of this tick: its nodes (or visual
/// vertices), and how many frames it lost before.
fn displacement_frame(snap: &Snapshot, client: &Client) -> Output {
    let from = if client.visual {
        &snap.visual
    } else {
        &snap.displacements
    };
    Output::Displacements(DisplacementFrame {
        tick: snap.tick,
        sim_time_s: snap.sim_time_s,
        dropped_before: client.dropped,
        step_end_unix_ns: snap.step_end_unix_ns,
        commands_applied: snap.commands_applied,
        nodes: client.nodes.clone(),
        displacements_m: client.nodes.iter().map(|&i| from[i as usize]).collect(),
    })
}

fn offer(client: &mut Client, frame: Arc<Vec<u8>>) {
    if client.tx.try_send(frame).is_err() {
        client.dropped += 1;
    }
}

/// A displacement frame that cannot be encoded (larger than
/// `max_frame_bytes`) ends that client's displacement stream, and the
/// client is told why, instead of failing silently every tick.
fn end_stream(client: &mut Client, max_frame: usize) {
    let nodes = client.nodes.len();
    if let Some(sub) = client.subscription.as_mut() {
        sub.displacements = None;
    }
    let told = Output::Error(ErrorReport {
        seq: None,
        code: ErrorCode::FrameTooLarge,
        message: format!(
            "a displacement frame of {nodes} nodes is larger than max_frame_bytes = {max_frame}; the displacement stream is ended (subscribe to fewer nodes or raise max_frame_bytes)"
        ),
    });
    tracing::warn!(
        nodes,
        max_frame,
        "a client's displacement frame cannot be encoded; its stream is ended"
    );
    if let Ok(bytes) = encode(&told, max_frame) {
        offer(client, Arc::new(bytes));
    }
}

fn publish(snap: &Snapshot, registry: &Registry, latest: &LatestStats, max_frame: usize) {
    if let Some(stats) = &snap.stats {
        tracing::info!(
            tick = stats.tick,
            p50_us = %rounded(stats.step_us_p50),
            p99_us = %rounded(stats.step_us_p99),
            max_us = %rounded(stats.step_us_max),
            overruns = stats.overruns,
            wake_late_p99_us = %rounded(stats.wake_late_us_p99),
            cg = %rounded(stats.cg_iterations_mean),
            clients = stats.clients,
            "step statistics"
        );
        if let Ok(mut l) = latest.lock() {
            *l = Some(stats.clone());
        }
    }
    let Ok(mut clients) = registry.lock() else {
        return;
    };
    // Frames are encoded once per tick for every client that would get the
    // same bytes (same node set, same count of frames lost before), not
    // once per client: with many renderers on one stream that is most of
    // the publisher's work. A client whose queue is full loses the frame
    // without it being encoded. The contact sample, state and statistics
    // are the same for everyone and encoded at most once.
    let mut frames: Vec<StreamFrame> = Vec::new();
    let mut contact: Option<Encoded> = None;
    let mut joints: Option<Encoded> = None;
    let mut shapes: Option<Encoded> = None;
    let mut state: Option<Encoded> = None;
    let mut stats: Option<Encoded> = None;
    let once = |slot: &mut Option<Encoded>, make: &dyn Fn() -> Output| {
        slot.get_or_insert_with(|| encode(&make(), max_frame).ok().map(Arc::new))
            .clone()
    };
    for client in clients.values_mut() {
        let Some(sub) = client.subscription.as_ref() else {
            continue;
        };
        let due = sub
            .displacements
            .as_ref()
            .is_some_and(|d| snap.tick.is_multiple_of(d.decimation.max(1) as u64));
        let (want_contact, want_state, want_stats) = (sub.contact, sub.state, sub.stats);
        if due && !snap.shapes.instruments.is_empty() {
            if let Some(bytes) = once(&mut shapes, &|| Output::Instruments(snap.shapes.clone())) {
                offer(client, bytes);
            }
        }
        if due {
            if client.tx.capacity() == 0 {
                client.dropped += 1;
            } else {
                // A client that lost frames is told how many in its own
                // frame: it shares with those that lost as many.
                let cached = frames
                    .iter()
                    .find(|(v, d, n, _)| {
                        *v == client.visual && *d == client.dropped && *n == client.nodes
                    })
                    .map(|(_, _, _, f)| f.clone());
                let bytes = cached.or_else(|| {
                    let f = encode(&displacement_frame(snap, client), max_frame)
                        .ok()
                        .map(Arc::new)?;
                    frames.push((
                        client.visual,
                        client.dropped,
                        client.nodes.clone(),
                        f.clone(),
                    ));
                    Some(f)
                });
                match bytes {
                    Some(bytes) => {
                        let before = client.dropped;
                        offer(client, bytes);
                        if client.dropped == before {
                            client.dropped = 0;
                        }
                    }
                    None => end_stream(client, max_frame),
                }
            }
        }
        if want_contact {
            if let Some(bytes) = once(&mut contact, &|| Output::MeasuredCf(snap.contact.clone())) {
                offer(client, bytes);
            }
            if !snap.joints.instruments.is_empty() {
                if let Some(bytes) = once(&mut joints, &|| Output::MeasuredJs(snap.joints.clone()))
                {
                    offer(client, bytes);
                }
            }
        }
        // A fault is reported at every tick that has one (each is a new
        // divergence caught), other states on change.
        if want_state && (client.last_state != Some(snap.state) || snap.fault.is_some()) {
            client.last_state = Some(snap.state);
            let report = || {
                Output::State(StateReport {
                    state: snap.state,
                    tick: snap.tick,
                    sim_time_s: snap.sim_time_s,
                    reason: snap.fault.map(|f| f.to_string()).unwrap_or_default(),
                })
            };
            if let Some(bytes) = once(&mut state, &report) {
                offer(client, bytes);
            }
        }
        if want_stats {
            if let Some(s) = &snap.stats {
                if let Some(bytes) = once(&mut stats, &|| Output::Stats(s.clone())) {
                    offer(client, bytes);
                }
            }
        }
    }
}

/// The log's account of faults, recoveries and sustained overruns, kept
/// by the publisher (the simulation thread never logs).
pub struct Watch {
    /// Overruns over a second above this share of its ticks are warned of.
    pub overrun_warn_fraction: f64,
    fault: bool,
    last_stats: Option<(u64, u64)>,
    /// Instruments (bit k) whose tip force is above the perforation force.
    perforating: u64,
}

impl Watch {
    pub fn new(overrun_warn_fraction: f64) -> Self {
        Watch {
            overrun_warn_fraction,
            fault: false,
            last_stats: None,
            perforating: 0,
        }
    }

    /// Logs at WARN every divergence caught (with its reason and what
    /// recovery does), the return to stepping, and a second whose
    /// overruns exceed the configured share of its ticks.
    fn observe(&mut self, snap: &Snapshot) {
        if let Some(f) = &snap.fault {
            tracing::warn!(tick = snap.tick, sim_time_s = %rounded(snap.sim_time_s), "FAULT: {f}");
        }
        let fault = snap.state == ServerState::Fault;
        if self.fault && !fault {
            tracing::warn!(tick = snap.tick, state = ?snap.state, "recovered from FAULT");
        }
        self.fault = fault;
        self.perforation(snap);
        if let Some(stats) = &snap.stats {
            if let Some((tick, overruns)) = self.last_stats {
                let ticks =
                    stats.tick.saturating_sub(tick) + stats.overruns.saturating_sub(overruns);
                let missed = stats.overruns.saturating_sub(overruns);
                if ticks > 0 && missed as f64 > self.overrun_warn_fraction * ticks as f64 {
                    tracing::warn!(
                        tick = stats.tick,
                        missed,
                        of = ticks,
                        "sustained overruns: {:.1} % of the last second's ticks were skipped (the scene does not keep the rate on this machine; see vesseld check)",
                        100.0 * missed as f64 / ticks as f64
                    );
                }
            }
            self.last_stats = Some((stats.tick, stats.overruns));
        }
    }
}

impl Watch {
    /// Logs at WARN each instrument whose tip force rises above the
    /// scene's `perforation_force_n`, and when it falls back (once each
    /// way, not every tick it stays there).
    fn perforation(&mut self, snap: &Snapshot) {
        for (k, r) in snap.joints.instruments.iter().enumerate().take(64) {
            let bit = 1u64 << k;
            let was = self.perforating & bit != 0;
            let f = r.tip_force_n.iter().map(|c| c * c).sum::<f64>().sqrt();
            if r.perforation && !was {
                tracing::warn!(
                    tick = snap.tick,
                    instrument = k,
                    "perforation risk: the tip force {} N is above the scene's perforation_force_n (the wall does not tear in this model)",
                    rounded(f)
                );
                self.perforating |= bit;
            } else if !r.perforation && was {
                tracing::warn!(
                    tick = snap.tick,
                    instrument = k,
                    "the tip force is back under perforation_force_n"
                );
                self.perforating &= !bit;
            }
        }
    }
}

/// Runs until `shared.stop` is set and the ready queue is empty.
pub fn run(
    shared: Arc<Shared>,
    registry: Registry,
    latest: LatestStats,
    max_frame: usize,
    mut watch: Watch,
    mut display: Option<crate::display::DisplayFeed>,
    mut bridge: Option<crate::bridge::BridgeFeed>,
) {
    loop {
        while let Some(snap) = shared.ready.pop() {
            watch.observe(&snap);
            publish(&snap, &registry, &latest, max_frame);
            if let Some(d) = display.as_mut() {
                d.offer(&snap);
            }
            if let Some(b) = bridge.as_mut() {
                b.offer(&snap);
            }
            let _ = shared.free.push(snap);
        }
        if shared.stop.load(Ordering::Acquire) && shared.ready.is_empty() {
            break;
        }
        std::thread::park_timeout(std::time::Duration::from_millis(50));
    }
}
