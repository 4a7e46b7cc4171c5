//! The simulation thread: a fixed-rate loop against absolute deadlines.
//! Each tick it drains the command queue (arrival order), steps the
//! simulation unless paused, and hands a snapshot to the publisher. A
//! missed deadline is counted and skipped, never burst through.
//!
//! What it must never do: allocate, lock a mutex shared with the network,
//! or log. Commands arrive already checked (`crate::command`), from every
//! transport through one queue, in fixed-size form;
//! snapshots cycle between two bounded lock-free queues (free → ready →
//! free), so the thread only ever copies into buffers made at start-up.

use crate::config::RecoveryConfig;
use crate::convert::{displacements_into, joint_sample_into, shapes_into, wire_sample, xyz};
use crate::recorder::{RecordQueue, TickLog};
use crate::shared::{Shared, MAX_COMMANDS_PER_TICK};
use crate::shm::ShmPorts;
use crate::stats::StepTimes;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};
use vesselsim::sim::Simulation;
use vesselsim::tick::{Fault, RunState, SimCommand, TickLoop};
use vesselsim_proto::messages::{
    ContactSample, ErrorEstimateReading, EstimateState, InstrumentReading, JointSample,
    ServerState, StepStats,
};
use vesselsim_proto::shm::{ShmContact, ShmErrorEstimate, ShmFrameHeader, ShmJoints};

/// Sleeps until `deadline`: the OS sleep for all but the last `spin`, then
/// a spin on the clock (the OS oversleeps by ~100 µs here, which a 1 kHz
/// haptic loop would feel as jitter). The sleep wakes every 50 ms to see
/// `stop`, so a slow rate never holds up a shutdown.
fn wait_until(deadline: Instant, spin: Duration, stop: &AtomicBool) {
    const SLICE: Duration = Duration::from_millis(50);
    loop {
        let now = Instant::now();
        if deadline <= now + spin || stop.load(Ordering::Acquire) {
            break;
        }
        thread::sleep((deadline - now - spin).min(SLICE));
    }
    while Instant::now() < deadline && !stop.load(Ordering::Acquire) {
        std::hint::spin_loop();
    }
}

/// How the simulation thread runs.
pub struct LoopSettings {
    pub rate_hz: f64,
    pub recovery: RecoveryConfig,
    /// How long before each deadline the loop stops sleeping and spins.
    pub spin: Duration,
    /// The shared-memory instance whose output services it serves.
    pub shm_instance: Option<String>,
    /// The CPU it is pinned to.
    pub loop_cpu: Option<usize>,
}

/// Who the simulation thread wakes after each tick.
pub struct LoopOutputs {
    pub publisher: Thread,
    /// The session recorder's queue and thread.
    pub recorder: Option<(Arc<RecordQueue>, Thread)>,
    /// The error estimate's thread, for a reduced scene with checks on.
    pub estimator: Option<crate::estimator::EstimatorPort>,
}

/// Starts the simulation thread; `publisher` is woken after each tick.
/// `spin` is how long before each deadline the thread stops sleeping and
/// spins (0: sleep only). With `shm_instance` the thread also opens and
/// serves the shared-memory services of that instance; with `recorder`
/// it logs every tick's commands and outputs for the session recording.
pub fn spawn(
    mut sim: Simulation,
    shared: Arc<Shared>,
    settings: LoopSettings,
    outputs: LoopOutputs,
) -> std::io::Result<JoinHandle<Simulation>> {
    // The caller announces the server only once the loop is about to tick:
    // building the matrices, factors and kept contact columns takes tens
    // of milliseconds, and a client told "serving" before that would wait
    // for its first frame.
    let (ready_tx, ready_rx) = std::sync::mpsc::channel::<()>();
    let handle = thread::Builder::new()
        .name("vesseld-sim".into())
        .spawn(move || {
            // The daemon's other threads were kept off this CPU; the
            // pinning itself was checked before any thread started.
            if let Some(c) = settings.loop_cpu {
                if let Err(e) = crate::priority::pin_this_thread(&[c]) {
                    tracing::warn!("loop_cpu: {e}");
                }
            }
            let shm = open_shm(&shared, settings.shm_instance.as_deref(), &sim);
            let period = Duration::from_secs_f64(1.0 / settings.rate_hz);
            let spin = settings.spin;
            // Matrices, factorisations and the surface that places
            // surface-point forces are made here, not in a tick.
            let mut ticks = Ticks::new(&mut sim, settings, outputs, shm);
            let _ = ready_tx.send(());
            let mut next = Instant::now() + period;
            while !shared.stop.load(Ordering::Acquire) {
                ticks.tick(&mut sim, &shared);
                // Absolute deadlines: late by k periods → k ticks skipped.
                let now = Instant::now();
                if now >= next {
                    let late = (now - next).as_secs_f64() / period.as_secs_f64();
                    let missed = late.floor() as u32 + 1;
                    shared.overruns.fetch_add(missed as u64, Ordering::Relaxed);
                    next += period * missed;
                }
                wait_until(next, spin, &shared.stop);
                ticks.deadline = next;
                next += period;
            }
            ticks.outputs.publisher.unpark();
            if let Some((_, thread)) = &ticks.outputs.recorder {
                thread.unpark();
            }
            sim
        })?;
    // A loop that died while preparing drops the sender: the join below
    // (by the caller) reports how.
    let _ = ready_rx.recv();
    Ok(handle)
}

/// The shared-memory output services, opened on this thread (their ports
/// stay on it); the outcome is told to `serve` through `shm_status`.
fn open_shm(shared: &Shared, instance: Option<&str>, sim: &Simulation) -> Option<ShmPorts> {
    let instance = instance?;
    match ShmPorts::open(instance, sim.mesh.nodes().len()) {
        Ok(p) => {
            let _ = shared.shm_status.set(Ok(()));
            Some(p)
        }
        Err(e) => {
            let _ = shared.shm_status.set(Err(e));
            None
        }
    }
}

/// What one tick produced, as every output takes it.
struct TickOutput {
    tick: u64,
    /// The step stood (a paused or refused one did not).
    committed: bool,
    state: ServerState,
    fault: Option<Fault>,
    step_end_unix_ns: u64,
    contact: ContactSample,
}

/// The simulation thread's state between ticks: the tick loop, the step
/// timings, and the buffers made at start-up that every tick reuses.
struct Ticks {
    tl: TickLoop,
    outputs: LoopOutputs,
    shm: Option<ShmPorts>,
    times: StepTimes,
    late: StepTimes,
    cpu: StepTimes,
    lost_records: u64,
    last_stats: Instant,
    /// The deadline the loop last waited for (how late it woke is timed
    /// against it).
    deadline: Instant,
    /// The wall clock at the end of the step that computed the sample
    /// being published (kept while paused: never re-stamped).
    sample_stamp_ns: u64,
    /// The tick's displacements as streamed (f32), converted once and
    /// copied to shared memory, the recording and the snapshot.
    frame: Vec<[f32; 3]>,
    /// The tick's instrument readings for shared memory (one per
    /// instrument, made at start-up).
    joints: JointSample,
    /// The latest error estimate, sent with the step statistics.
    estimate: ErrorEstimateReading,
}

impl Ticks {
    fn new(
        sim: &mut Simulation,
        settings: LoopSettings,
        outputs: LoopOutputs,
        shm: Option<ShmPorts>,
    ) -> Self {
        let estimate = ErrorEstimateReading {
            state: match outputs.estimator {
                Some(_) => EstimateState::Pending,
                None => EstimateState::None,
            },
            ..Default::default()
        };
        if let Some(ports) = &shm {
            // Told once at start: a reader knows at once whether checks
            // will come (its history of one keeps the newest).
            ports.update_estimate(ShmErrorEstimate::from(&estimate));
        }
        Ticks {
            estimate,
            tl: TickLoop::new(sim, settings.recovery, settings.rate_hz),
            outputs,
            shm,
            times: StepTimes::new(),
            late: StepTimes::new(),
            cpu: StepTimes::new(),
            lost_records: 0,
            last_stats: Instant::now(),
            deadline: Instant::now(),
            sample_stamp_ns: 0,
            frame: vec![[0.0f32; 3]; sim.mesh.nodes().len()],
            joints: JointSample {
                instruments: vec![
                    InstrumentReading::default();
                    sim.instruments.as_deref().map_or(0, |i| i.len())
                ],
                ..JointSample::default()
            },
        }
    }

    /// One tick: the queued commands, the step, and every output.
    fn tick(&mut self, sim: &mut Simulation, shared: &Shared) {
        let woke_late = Instant::now().saturating_duration_since(self.deadline);
        self.late.record(woke_late.as_secs_f64() * 1e6, 0);
        let mut log = self.take_log();
        self.apply_commands(sim, shared, &mut log);
        let out = self.step(sim, shared);
        self.exchange_estimates(sim, &out);
        displacements_into(sim, &mut self.frame);
        self.publish_shm(sim, &out);
        if let Some(log) = log {
            self.record(sim, &out, log);
        }
        self.hand_snapshot(sim, shared, out);
        self.outputs.publisher.unpark();
    }

    /// A free record of the tick for the session recording, or a count of
    /// one lost when the recorder is behind.
    fn take_log(&mut self) -> Option<Box<TickLog>> {
        let (q, _) = self.outputs.recorder.as_ref()?;
        match q.free.pop() {
            Some(mut log) => {
                log.commands.clear();
                log.lost_before = std::mem::take(&mut self.lost_records);
                Some(log)
            }
            None => {
                self.lost_records += 1;
                q.lost.fetch_add(1, Ordering::Relaxed);
                None
            }
        }
    }

    /// Every transport's commands, checked and in arrival order (one slot
    /// of the tick's log kept for a release).
    fn apply_commands(
        &mut self,
        sim: &mut Simulation,
        shared: &Shared,
        log: &mut Option<Box<TickLog>>,
    ) {
        let mut apply = |sim: &mut Simulation, cmd: SimCommand| {
            self.tl.apply(sim, cmd);
            if let Some(log) = log.as_mut() {
                // Capacity MAX_COMMANDS_PER_TICK: never reallocates.
                log.commands.push(cmd);
            }
        };
        let mut drained = false;
        for _ in 1..MAX_COMMANDS_PER_TICK {
            let Some(cmd) = shared.commands.pop() else {
                drained = true;
                break;
            };
            apply(sim, cmd);
        }
        // A release the full queue could not take comes after everything
        // the departed master had queued.
        if drained && shared.release_tool.swap(false, Ordering::AcqRel) {
            apply(sim, SimCommand::ReleaseTool);
        }
    }

    /// The step, timed when it was kept, and the sample it leaves.
    fn step(&mut self, sim: &mut Simulation, shared: &Shared) -> TickOutput {
        let (t0, c0) = (Instant::now(), crate::priority::thread_cpu_s());
        let out = self.tl.step(sim);
        if out.committed {
            self.times
                .record(t0.elapsed().as_secs_f64() * 1e6, out.cg_iterations);
            self.cpu
                .record((crate::priority::thread_cpu_s() - c0) * 1e6, 0);
        }
        shared.tick.store(out.tick, Ordering::Release);
        let state = match out.state {
            RunState::Enabled => ServerState::Enabled,
            RunState::Paused => ServerState::Paused,
            RunState::Fault => ServerState::Fault,
        };
        let published = self.tl.published_sample(sim);
        let tool_at = sim
            .contact
            .as_ref()
            .map(|c| xyz(c.tool.pose.position))
            .unwrap_or([0.0; 3]);
        let step_end_unix_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64)
            .unwrap_or(0);
        if published.fresh {
            self.sample_stamp_ns = step_end_unix_ns;
        }
        TickOutput {
            tick: out.tick,
            committed: out.committed,
            state,
            fault: out.fault,
            step_end_unix_ns,
            // One wire sample a tick; every output gets the same one.
            contact: wire_sample(&published, tool_at, self.sample_stamp_ns, state),
        }
    }

    /// Hands the estimator this step when a check is due (a step that
    /// stood, with the server enabled), and takes its newest result, which
    /// shared memory gets at once and the statistics at their next second.
    fn exchange_estimates(&mut self, sim: &Simulation, out: &TickOutput) {
        let Some(port) = &self.outputs.estimator else {
            return;
        };
        if out.committed && out.state == ServerState::Enabled {
            port.offer(sim, out.tick);
        }
        let mut fresh = false;
        while let Some(r) = port.link.results.pop() {
            self.estimate = r;
            fresh = true;
        }
        if let (true, Some(ports)) = (fresh, &self.shm) {
            ports.update_estimate(ShmErrorEstimate::from(&self.estimate));
        }
    }

    fn publish_shm(&mut self, sim: &Simulation, out: &TickOutput) {
        let Some(ports) = &self.shm else {
            return;
        };
        ports.publish(
            &self.frame,
            ShmFrameHeader {
                tick: out.tick,
                sim_time_s: sim.time,
                step_end_unix_ns: out.step_end_unix_ns,
                commands_applied: self.tl.commands_applied(),
                state: out.state as u32,
                node_count: sim.mesh.nodes().len() as u32,
            },
        );
        ports.update_contact(ShmContact::from(&out.contact));
        if !self.joints.instruments.is_empty() {
            joint_sample_into(
                sim,
                out.tick,
                out.step_end_unix_ns,
                out.state,
                &mut self.joints,
            );
            ports.update_joints(ShmJoints::from(&self.joints));
        }
    }

    fn record(&mut self, sim: &Simulation, out: &TickOutput, mut log: Box<TickLog>) {
        let Some((q, thread)) = &self.outputs.recorder else {
            return;
        };
        log.tick = out.tick;
        log.sim_time_s = sim.time;
        log.step_end_unix_ns = out.step_end_unix_ns;
        log.state = out.state;
        log.contact = out.contact.clone();
        log.fault = out.fault;
        log.displacements.copy_from_slice(&self.frame);
        if let Err(log) = q.ready.push(log) {
            let _ = q.free.push(log);
            self.lost_records += 1;
            q.lost.fetch_add(1, Ordering::Relaxed);
        }
        thread.unpark();
    }

    /// The tick's snapshot for the publisher (skipped, and counted, when
    /// it has none free).
    fn hand_snapshot(&mut self, sim: &Simulation, shared: &Shared, out: TickOutput) {
        let Some(mut snap) = shared.free.pop() else {
            shared.snapshots_skipped.fetch_add(1, Ordering::Relaxed);
            return;
        };
        snap.tick = out.tick;
        snap.sim_time_s = sim.time;
        snap.state = out.state;
        snap.pose = self.tl.pose();
        snap.commands_applied = self.tl.commands_applied();
        snap.step_end_unix_ns = out.step_end_unix_ns;
        snap.displacements.copy_from_slice(&self.frame);
        if let Some(v) = &sim.visual {
            v.displacements(&sim.state.x, &mut snap.visual);
        }
        snap.fault = out.fault;
        snap.contact = out.contact;
        joint_sample_into(
            sim,
            out.tick,
            out.step_end_unix_ns,
            out.state,
            &mut snap.joints,
        );
        shapes_into(sim, out.tick, &mut snap.shapes);
        snap.stats = self.stats_due(shared, out.tick);
        if let Err(snap) = shared.ready.push(snap) {
            let _ = shared.free.push(snap);
            shared.snapshots_skipped.fetch_add(1, Ordering::Relaxed);
        }
    }

    /// Once a second: the step, wake-up and CPU time percentiles.
    fn stats_due(&mut self, shared: &Shared, tick: u64) -> Option<StepStats> {
        if self.last_stats.elapsed() < Duration::from_secs(1) {
            return None;
        }
        self.last_stats = Instant::now();
        let mut stats = self.times.summary(
            tick,
            shared.overruns.load(Ordering::Relaxed),
            shared.clients.load(Ordering::Relaxed),
            self.tl.commands_applied(),
        );
        let wake = self.late.summary(tick, 0, 0, 0);
        stats.wake_late_us_p50 = wake.step_us_p50;
        stats.wake_late_us_p99 = wake.step_us_p99;
        let on_cpu = self.cpu.summary(tick, 0, 0, 0);
        stats.step_cpu_us_p50 = on_cpu.step_us_p50;
        stats.step_cpu_us_p99 = on_cpu.step_us_p99;
        stats.error_estimate = self.estimate;
        if let Some(ports) = &self.shm {
            // Again each second: a reader that came after the last check
            // (or, for a full model, after the start) is told too.
            ports.update_estimate(ShmErrorEstimate::from(&self.estimate));
        }
        Some(stats)
    }
}
