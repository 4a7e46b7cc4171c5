//! The publisher thread: takes the simulation thread's snapshots, encodes
//! what each client subscribed to, and offers it to that client's bounded
//! queue. A full queue drops the frame for that client only (counted and
//! reported in its next frame); the simulation never waits for anyone.
//! Statistics go to the log once a second from here, not from the loop.

use crate::realtime::{Shared, Snapshot};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex};
use tokio::sync::mpsc;
use vesselsim_proto::codec::encode;
use vesselsim_proto::messages::{
    DisplacementFrame, Output, ServerState, StateReport, StepStats, Subscribe,
};

/// One connected client, as the publisher sees it.
pub struct Client {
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

fn offer(client: &mut Client, frame: Arc<Vec<u8>>) {
    if client.tx.try_send(frame).is_err() {
        client.dropped += 1;
    }
}

fn publish(snap: &Snapshot, registry: &Registry, latest: &LatestStats, max_frame: usize) {
    if let Some(stats) = &snap.stats {
        tracing::info!(
            tick = stats.tick,
            p50_us = stats.step_us_p50,
            p99_us = stats.step_us_p99,
            max_us = stats.step_us_max,
            overruns = stats.overruns,
            wake_late_p99_us = stats.wake_late_us_p99,
            cg = stats.cg_iterations_mean,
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
    for client in clients.values_mut() {
        let Some(sub) = client.subscription.clone() else {
            continue;
        };
        if let Some(stream) = &sub.displacements {
            if snap.tick % stream.decimation.max(1) as u64 == 0 {
                let frame = Output::Displacements(DisplacementFrame {
                    tick: snap.tick,
                    sim_time_s: snap.sim_time_s,
                    dropped_before: client.dropped,
                    step_end_unix_ns: snap.step_end_unix_ns,
                    commands_applied: snap.commands_applied,
                    nodes: client.nodes.clone(),
                    displacements_m: {
                        let from = if client.visual {
                            &snap.visual
                        } else {
                            &snap.displacements
                        };
                        client.nodes.iter().map(|&i| from[i as usize]).collect()
                    },
                });
                if let Ok(bytes) = encode(&frame, max_frame) {
                    let before = client.dropped;
                    offer(client, Arc::new(bytes));
                    if client.dropped == before {
                        client.dropped = 0;
                    }
                }
            }
        }
        if sub.contact {
            let sample = Output::MeasuredCf(snap.contact.clone());
            if let Ok(bytes) = encode(&sample, max_frame) {
                offer(client, Arc::new(bytes));
            }
        }
        // A fault is reported at every tick that has one (each is a new
        // divergence caught), other states on change.
        if sub.state && (client.last_state != Some(snap.state) || snap.fault.is_some()) {
            client.last_state = Some(snap.state);
            let report = Output::State(StateReport {
                state: snap.state,
                tick: snap.tick,
                sim_time_s: snap.sim_time_s,
                reason: snap.fault.map(|f| f.to_string()).unwrap_or_default(),
            });
            if let Ok(bytes) = encode(&report, max_frame) {
                offer(client, Arc::new(bytes));
            }
        }
        if sub.stats {
            if let Some(stats) = &snap.stats {
                if let Ok(bytes) = encode(&Output::Stats(stats.clone()), max_frame) {
                    offer(client, Arc::new(bytes));
                }
            }
        }
    }
}

/// Runs until `shared.stop` is set and the ready queue is empty.
pub fn run(shared: Arc<Shared>, registry: Registry, latest: LatestStats, max_frame: usize) {
    loop {
        while let Some(snap) = shared.ready.pop() {
            publish(&snap, &registry, &latest, max_frame);
            let _ = shared.free.push(snap);
        }
        if shared.stop.load(Ordering::Acquire) && shared.ready.is_empty() {
            break;
        }
        std::thread::park_timeout(std::time::Duration::from_millis(50));
    }
}
