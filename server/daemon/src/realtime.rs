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
use crate::convert::{displacements_into, wire_sample, xyz};
use crate::recorder::RecordQueue;
use crate::shared::{Shared, MAX_COMMANDS_PER_TICK};
use crate::shm::ShmPorts;
use crate::stats::StepTimes;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::{self, JoinHandle, Thread};
use std::time::{Duration, Instant};
use vesselsim::sim::Simulation;
use vesselsim::tick::{RunState, SimCommand, TickLoop};
use vesselsim_proto::messages::ServerState;
use vesselsim_proto::shm::{ShmContact, ShmFrameHeader};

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
    let LoopSettings {
        rate_hz,
        recovery: recovery_cfg,
        spin,
        shm_instance,
        loop_cpu,
    } = settings;
    let LoopOutputs {
        publisher,
        recorder,
    } = outputs;
    thread::Builder::new()
        .name("vesseld-sim".into())
        .spawn(move || {
            // The daemon's other threads were kept off this CPU; the
            // pinning itself was checked before any thread started.
            if let Some(c) = loop_cpu {
                if let Err(e) = crate::priority::pin_this_thread(&[c]) {
                    tracing::warn!("loop_cpu: {e}");
                }
            }
            let shm = match shm_instance {
                None => None,
                Some(instance) => match ShmPorts::open(&instance, sim.mesh.nodes().len()) {
                    Ok(p) => {
                        let _ = shared.shm_status.set(Ok(()));
                        Some(p)
                    }
                    Err(e) => {
                        let _ = shared.shm_status.set(Err(e));
                        None
                    }
                },
            };
            // Matrices, factorisations and the surface that places
            // surface-point forces are made here, not in a tick.
            let mut tl = TickLoop::new(&mut sim, recovery_cfg, rate_hz);
            let period = Duration::from_secs_f64(1.0 / rate_hz);
            let mut times = StepTimes::new(rate_hz.ceil() as usize);
            let mut late = StepTimes::new(rate_hz.ceil() as usize);
            let mut cpu = StepTimes::new(rate_hz.ceil() as usize);
            let mut lost_records = 0u64;
            let mut last_stats = Instant::now();
            let mut next = Instant::now() + period;
            let mut deadline = Instant::now();
            // The wall clock at the end of the step that computed the
            // sample being published (kept while paused: never re-stamped).
            let mut sample_stamp_ns = 0u64;
            // The tick's displacements as streamed (f32), converted once
            // and copied to shared memory, the recording and the snapshot.
            let mut frame = vec![[0.0f32; 3]; sim.mesh.nodes().len()];
            while !shared.stop.load(Ordering::Acquire) {
                late.record(
                    Instant::now()
                        .saturating_duration_since(deadline)
                        .as_secs_f64()
                        * 1e6,
                    0,
                );
                let mut log = match &recorder {
                    Some((q, _)) => match q.free.pop() {
                        Some(mut log) => {
                            log.commands.clear();
                            log.lost_before = std::mem::take(&mut lost_records);
                            Some(log)
                        }
                        None => {
                            lost_records += 1;
                            q.lost.fetch_add(1, Ordering::Relaxed);
                            None
                        }
                    },
                    None => None,
                };
                let mut apply = |sim: &mut Simulation, cmd: SimCommand| {
                    tl.apply(sim, cmd);
                    if let Some(log) = log.as_mut() {
                        // Capacity MAX_COMMANDS_PER_TICK: never reallocates.
                        log.commands.push(cmd);
                    }
                };
                // Every transport's commands, checked and in arrival order
                // (one slot of the tick's log kept for a release).
                let mut drained = false;
                for _ in 1..MAX_COMMANDS_PER_TICK {
                    let Some(cmd) = shared.commands.pop() else {
                        drained = true;
                        break;
                    };
                    apply(&mut sim, cmd);
                }
                // A release the full queue could not take comes after
                // everything the departed master had queued.
                if drained && shared.release_tool.swap(false, Ordering::AcqRel) {
                    apply(&mut sim, SimCommand::ReleaseTool);
                }
                let (t0, c0) = (Instant::now(), crate::priority::thread_cpu_s());
                let out = tl.step(&mut sim);
                if out.committed {
                    times.record(t0.elapsed().as_secs_f64() * 1e6, out.cg_iterations);
                    cpu.record((crate::priority::thread_cpu_s() - c0) * 1e6, 0);
                }
                let tick = out.tick;
                shared.tick.store(tick, Ordering::Release);
                let state = match out.state {
                    RunState::Enabled => ServerState::Enabled,
                    RunState::Paused => ServerState::Paused,
                    RunState::Fault => ServerState::Fault,
                };
                let caught = out.fault;
                let published = tl.published_sample(&sim);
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
                    sample_stamp_ns = step_end_unix_ns;
                }
                // One wire sample a tick; shared memory gets the same one.
                let contact = wire_sample(&published, tool_at, sample_stamp_ns, state);
                displacements_into(&sim, &mut frame);
                if let Some(ports) = &shm {
                    ports.publish(
                        &frame,
                        ShmFrameHeader {
                            tick,
                            sim_time_s: sim.time,
                            step_end_unix_ns,
                            commands_applied: tl.commands_applied(),
                            state: state as u32,
                            node_count: sim.mesh.nodes().len() as u32,
                        },
                    );
                    ports.update_contact(ShmContact::from(&contact));
                }
                if let (Some(mut log), Some((q, thread))) = (log, &recorder) {
                    log.tick = tick;
                    log.sim_time_s = sim.time;
                    log.step_end_unix_ns = step_end_unix_ns;
                    log.state = state;
                    log.contact = contact.clone();
                    log.fault = caught;
                    log.displacements.copy_from_slice(&frame);
                    if let Err(log) = q.ready.push(log) {
                        let _ = q.free.push(log);
                        lost_records += 1;
                        q.lost.fetch_add(1, Ordering::Relaxed);
                    }
                    thread.unpark();
                }
                match shared.free.pop() {
                    Some(mut snap) => {
                        snap.tick = tick;
                        snap.sim_time_s = sim.time;
                        snap.state = state;
                        snap.pose = tl.pose();
                        snap.commands_applied = tl.commands_applied();
                        snap.step_end_unix_ns = step_end_unix_ns;
                        snap.displacements.copy_from_slice(&frame);
                        if let Some(v) = &sim.visual {
                            v.displacements(&sim.state.x, &mut snap.visual);
                        }
                        snap.fault = caught;
                        snap.contact = contact;
                        snap.stats = None;
                        if last_stats.elapsed() >= Duration::from_secs(1) {
                            last_stats = Instant::now();
                            let mut stats = times.summary(
                                tick,
                                shared.overruns.load(Ordering::Relaxed),
                                shared.clients.load(Ordering::Relaxed),
                                tl.commands_applied(),
                            );
                            let wake = late.summary(tick, 0, 0, 0);
                            stats.wake_late_us_p50 = wake.step_us_p50;
                            stats.wake_late_us_p99 = wake.step_us_p99;
                            let on_cpu = cpu.summary(tick, 0, 0, 0);
                            stats.step_cpu_us_p50 = on_cpu.step_us_p50;
                            stats.step_cpu_us_p99 = on_cpu.step_us_p99;
                            snap.stats = Some(stats);
                        }
                        if let Err(snap) = shared.ready.push(snap) {
                            let _ = shared.free.push(snap);
                            shared.snapshots_skipped.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                    None => {
                        shared.snapshots_skipped.fetch_add(1, Ordering::Relaxed);
                    }
                }
                publisher.unpark();
                // Absolute deadlines: late by k periods → k ticks skipped.
                let now = Instant::now();
                if now >= next {
                    let late = (now - next).as_secs_f64() / period.as_secs_f64();
                    let missed = late.floor() as u32 + 1;
                    shared.overruns.fetch_add(missed as u64, Ordering::Relaxed);
                    next += period * missed;
                }
                wait_until(next, spin, &shared.stop);
                deadline = next;
                next += period;
            }
            publisher.unpark();
            if let Some((_, thread)) = &recorder {
                thread.unpark();
            }
            sim
        })
}
