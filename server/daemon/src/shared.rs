//! What the daemon's threads share: the command queue every transport
//! feeds and the simulation thread drains, the snapshot pools between the
//! simulation thread and the publisher, and the counters the log reports.

use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::Arc;
use vesselsim::tick::{Fault, SimCommand};
use vesselsim_proto::messages::{
    Centreline, ContactSample, InstrumentReading, InstrumentShapes, JointSample, ServerState,
    StepStats,
};

/// Most commands applied in one tick (TCP and shared memory together);
/// the rest wait for the next tick. Bounds a tick's work and the session
/// recording's per-tick command log, which is preallocated.
pub const MAX_COMMANDS_PER_TICK: usize = 64;

/// One tick's output, in a buffer that is reused.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub tick: u64,
    pub sim_time_s: f64,
    pub state: ServerState,
    /// Displacements of every node (m).
    pub displacements: Vec<[f32; 3]>,
    /// Displacements of every visual-model vertex (m); empty without one.
    pub visual: Vec<[f32; 3]>,
    /// The step's contact sample (force on the tool, felt stiffness).
    pub contact: ContactSample,
    /// The instruments' joints and efforts (one reading per instrument).
    pub joints: JointSample,
    /// The instruments' centrelines (each with room for its longest).
    pub shapes: InstrumentShapes,
    /// The divergence caught in this tick and what recovery does about it.
    pub fault: Option<Fault>,
    /// Set once a second: the last second's step statistics.
    pub stats: Option<StepStats>,
    /// The last tool pose received (position, orientation).
    pub pose: Option<([f64; 3], [f64; 4])>,
    pub step_end_unix_ns: u64,
    pub commands_applied: u64,
}

/// What the simulation thread shares with the rest of the daemon.
pub struct Shared {
    pub commands: ArrayQueue<SimCommand>,
    pub ready: ArrayQueue<Box<Snapshot>>,
    pub free: ArrayQueue<Box<Snapshot>>,
    pub stop: AtomicBool,
    pub clients: std::sync::atomic::AtomicU32,
    /// Ticks whose snapshot could not be published (no free buffer).
    pub snapshots_skipped: AtomicU64,
    pub overruns: AtomicU64,
    pub tick: AtomicU64,
    /// Set by the simulation thread once it tried to open shared memory.
    pub shm_status: std::sync::OnceLock<Result<(), String>>,
    /// Set when the master is gone and the queue had no room for the
    /// release: the simulation thread releases the tool once it has
    /// drained the queue (so a full queue cannot lose it).
    pub release_tool: AtomicBool,
}

impl Shared {
    pub fn new(
        nodes: usize,
        visual_vertices: usize,
        instrument_nodes: &[usize],
        command_queue: usize,
        snapshots: usize,
    ) -> Arc<Self> {
        let instruments = instrument_nodes.len();
        let free = ArrayQueue::new(snapshots);
        for _ in 0..snapshots {
            let _ = free.push(Box::new(Snapshot {
                tick: 0,
                sim_time_s: 0.0,
                state: ServerState::Disabled,
                displacements: vec![[0.0; 3]; nodes],
                visual: vec![[0.0; 3]; visual_vertices],
                contact: ContactSample::default(),
                joints: JointSample {
                    instruments: vec![InstrumentReading::default(); instruments],
                    ..JointSample::default()
                },
                shapes: InstrumentShapes {
                    instruments: instrument_nodes
                        .iter()
                        .map(|&n| Centreline {
                            radius_m: 0.0,
                            points_m: Vec::with_capacity(n),
                        })
                        .collect(),
                    ..InstrumentShapes::default()
                },
                fault: None,
                stats: None,
                pose: None,
                step_end_unix_ns: 0,
                commands_applied: 0,
            }));
        }
        Arc::new(Shared {
            commands: ArrayQueue::new(command_queue),
            ready: ArrayQueue::new(snapshots),
            free,
            stop: AtomicBool::new(false),
            clients: Default::default(),
            snapshots_skipped: AtomicU64::new(0),
            overruns: AtomicU64::new(0),
            tick: AtomicU64::new(0),
            shm_status: std::sync::OnceLock::new(),
            release_tool: AtomicBool::new(false),
        })
    }
}
