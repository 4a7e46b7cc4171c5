//! The session recorder (`vesseld serve --record FILE`): a thread that
//! writes every tick's applied commands and outputs to a session file
//! (`vesselsim_proto::session`), flushing and syncing every
//! `record_sync_ms`.
//!
//! The simulation thread never touches the file: it fills a tick log from
//! a pool made at start-up (free → ready → free, like the snapshots) and
//! wakes this thread. If the disk stalls longer than the pool lasts, the
//! tick's log is counted as lost and the next record says how many went
//! before it — the recording stays honest, and the simulation never
//! waits for storage. A write error (disk full) stops the recording, is
//! logged, and leaves the server running.

use crate::convert::session_command;
use crate::shared::MAX_COMMANDS_PER_TICK;
use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use vesselsim::tick::Fault;
use vesselsim::tick::SimCommand;
use vesselsim_proto::messages::{ContactSample, ServerState};
use vesselsim_proto::session::{SessionRecord, SessionTick, SessionWriter};

/// Memory the pool of tick logs may take; at most one second of ticks.
const POOL_BYTES: usize = 64 << 20;

/// One tick's commands and outputs, in a buffer that is reused.
#[derive(Debug, Clone)]
pub struct TickLog {
    pub tick: u64,
    pub sim_time_s: f64,
    pub step_end_unix_ns: u64,
    pub state: ServerState,
    /// Capacity [`MAX_COMMANDS_PER_TICK`], made at start-up.
    pub commands: Vec<SimCommand>,
    pub contact: ContactSample,
    pub displacements: Vec<[f32; 3]>,
    pub fault: Option<Fault>,
    pub lost_before: u64,
}

/// The pool between the simulation thread and the recorder.
pub struct RecordQueue {
    pub free: ArrayQueue<Box<TickLog>>,
    pub ready: ArrayQueue<Box<TickLog>>,
    /// Ticks not recorded because the pool was empty.
    pub lost: AtomicU64,
    pub stop: AtomicBool,
}

impl RecordQueue {
    pub fn new(nodes: usize, rate_hz: f64) -> Arc<Self> {
        let per = std::mem::size_of::<TickLog>()
            + MAX_COMMANDS_PER_TICK * std::mem::size_of::<SimCommand>()
            + nodes * 12;
        let slots = (POOL_BYTES / per).clamp(16, rate_hz.ceil().max(16.0) as usize);
        let free = ArrayQueue::new(slots);
        for _ in 0..slots {
            let _ = free.push(Box::new(TickLog {
                tick: 0,
                sim_time_s: 0.0,
                step_end_unix_ns: 0,
                state: ServerState::Disabled,
                commands: Vec::with_capacity(MAX_COMMANDS_PER_TICK),
                contact: ContactSample::default(),
                displacements: vec![[0.0; 3]; nodes],
                fault: None,
                lost_before: 0,
            }));
        }
        Arc::new(RecordQueue {
            free,
            ready: ArrayQueue::new(slots),
            lost: AtomicU64::new(0),
            stop: AtomicBool::new(false),
        })
    }
}

fn record(log: &TickLog) -> SessionRecord {
    SessionRecord::Tick(SessionTick {
        tick: log.tick,
        sim_time_s: log.sim_time_s,
        step_end_unix_ns: log.step_end_unix_ns,
        state: log.state,
        commands: log.commands.iter().map(session_command).collect(),
        contact: log.contact.clone(),
        displacements: log.displacements.clone(),
        fault: log.fault.map(|f| f.to_string()),
        lost_before: log.lost_before,
    })
}

/// What the recorder wrote, for the shutdown log.
#[derive(Debug, Default)]
pub struct RecordSummary {
    pub ticks: u64,
    pub bytes: u64,
    pub syncs: u64,
}

/// Starts the recorder thread. It ends after `queue.stop` is set and the
/// ready logs are written, with an `End` record and a last sync.
pub fn spawn(
    queue: Arc<RecordQueue>,
    mut writer: SessionWriter,
    sync_every: Duration,
    nice: i32,
) -> std::io::Result<JoinHandle<RecordSummary>> {
    std::thread::Builder::new()
        .name("vesseld-record".into())
        .spawn(move || {
            crate::priority::lower_this_thread(nice);
            let mut summary = RecordSummary::default();
            let mut failed = false;
            let mut last_sync = Instant::now();
            loop {
                let stopping = queue.stop.load(Ordering::Acquire);
                while let Some(log) = queue.ready.pop() {
                    if !failed {
                        if let Err(e) = writer.append(&record(&log)) {
                            tracing::error!("session recording stopped: {e}");
                            failed = true;
                        } else {
                            summary.ticks += 1;
                        }
                    }
                    let _ = queue.free.push(log);
                }
                if !failed && (stopping || last_sync.elapsed() >= sync_every) {
                    if let Err(e) = writer.sync() {
                        tracing::error!("session recording stopped: {e}");
                        failed = true;
                    }
                    summary.syncs += 1;
                    last_sync = Instant::now();
                }
                if stopping {
                    break;
                }
                std::thread::park_timeout(sync_every.min(Duration::from_millis(20)));
            }
            if !failed {
                let lost = queue.lost.load(Ordering::Relaxed);
                let end = SessionRecord::End {
                    ticks: summary.ticks,
                    lost,
                };
                if writer.append(&end).and_then(|_| writer.sync()).is_err() {
                    tracing::error!("session recording: the end record could not be written");
                }
            }
            summary.bytes = writer.bytes;
            summary
        })
}
