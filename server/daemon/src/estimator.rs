//! The error-estimate thread: a reduced scene's fine model
//! ([`vesselsim::estimate::FineShadow`]), built here (seconds, after the
//! server is up) and brought to equilibrium under the inputs the
//! simulation thread hands over at `estimate_hz`. Inputs and results
//! cross by lock-free queues of buffers made at start-up: the simulation
//! thread copies, never waits, and never allocates. Results go back to
//! the simulation thread, which puts them on shared memory and in the
//! step statistics every other transport sends, so all of them carry the
//! same check.

use crossbeam_queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::{JoinHandle, Thread};
use std::time::{Duration, Instant};
use vesselsim::estimate::{ErrorEstimate, EstimateInput, FineShadow};
use vesselsim::sim::Simulation;
use vesselsim_proto::messages::{ErrorEstimateReading, EstimateState};

/// What the simulation thread and the estimator share.
pub struct EstimatorLink {
    /// Input buffers: free to fill, and filled for the estimator.
    pub free: ArrayQueue<Box<EstimateInput>>,
    pub ready: ArrayQueue<Box<EstimateInput>>,
    /// Readings for the simulation thread (the newest kept).
    pub results: ArrayQueue<ErrorEstimateReading>,
    pub stop: AtomicBool,
}

/// The simulation thread's end: when to hand an input over, and to whom.
pub struct EstimatorPort {
    pub link: Arc<EstimatorLink>,
    pub thread: Thread,
    /// An input every this many ticks.
    pub every: u64,
}

impl EstimatorPort {
    /// After an accepted step at `tick`: hands its input over when one is
    /// due and a buffer is free (the estimator busy: the next one).
    pub fn offer(&self, sim: &Simulation, tick: u64) {
        if !tick.is_multiple_of(self.every) {
            return;
        }
        let Some(mut input) = self.link.free.pop() else {
            return;
        };
        input.fill(sim, tick);
        if let Err(input) = self.link.ready.push(input) {
            let _ = self.link.free.push(input);
        }
        self.thread.unpark();
    }
}

/// Stops the estimator: at once between checks; a check or the fine
/// model's build under way is waited for a second, then left to the
/// process' exit (it holds nothing another thread waits for).
pub fn stop(link: &EstimatorLink, thread: JoinHandle<()>) {
    link.stop.store(true, Ordering::Release);
    thread.thread().unpark();
    let until = Instant::now() + Duration::from_secs(1);
    while !thread.is_finished() && Instant::now() < until {
        std::thread::sleep(Duration::from_millis(10));
    }
    if thread.is_finished() {
        let _ = thread.join();
    } else {
        tracing::info!(
            "the error estimate's check was still running at shutdown; left to the exit"
        );
    }
}

/// Where the reduced scene comes from, to build its fine model.
pub struct ShadowSource {
    pub origin: String,
    pub text: String,
    pub dir: std::path::PathBuf,
}

/// Starts the estimator for `sim` when its scene is reduced and checks
/// are asked for (`estimate_hz > 0`); `None` otherwise.
pub fn spawn(
    sim: &Simulation,
    source: ShadowSource,
    rate_hz: f64,
    estimate_hz: f64,
    nice: i32,
) -> std::io::Result<Option<(EstimatorPort, JoinHandle<()>)>> {
    let reduced = matches!(
        sim.integrator,
        vesselsim::physics::integrate::Integrator::Modal(_)
    );
    if !reduced || estimate_hz <= 0.0 {
        return Ok(None);
    }
    let link = Arc::new(EstimatorLink {
        free: ArrayQueue::new(2),
        ready: ArrayQueue::new(1),
        results: ArrayQueue::new(4),
        stop: AtomicBool::new(false),
    });
    for _ in 0..2 {
        let _ = link.free.push(Box::new(EstimateInput::for_sim(sim)));
    }
    let coarse = sim.mesh.clone();
    let theirs = link.clone();
    let handle = std::thread::Builder::new()
        .name("vesseld-estimate".into())
        .spawn(move || {
            crate::priority::lower_this_thread(nice);
            run(&theirs, &source, &coarse);
        })?;
    let port = EstimatorPort {
        link,
        thread: handle.thread().clone(),
        every: (rate_hz / estimate_hz).round().max(1.0) as u64,
    };
    Ok(Some((port, handle)))
}

fn run(link: &EstimatorLink, source: &ShadowSource, coarse: &vesselsim::mesh::Mesh) {
    let Some(mut shadow) = build(link, source, coarse) else {
        return;
    };
    let mut failing = false;
    while !link.stop.load(Ordering::Acquire) {
        let Some(input) = link.ready.pop() else {
            std::thread::park_timeout(Duration::from_millis(50));
            continue;
        };
        let t0 = Instant::now();
        let checked = shadow.estimate(&input);
        let took = t0.elapsed().as_secs_f64();
        let reading = match checked {
            Ok(e) => {
                if failing {
                    tracing::info!(tick = e.tick, "the error estimate's checks pass again");
                }
                failing = false;
                ready(&e, took)
            }
            Err(why) => {
                if !failing {
                    tracing::warn!(
                        tick = input.tick,
                        "the error estimate's check failed: {why}"
                    );
                }
                failing = true;
                ErrorEstimateReading {
                    state: EstimateState::Failed,
                    tick: input.tick,
                    sim_time_s: input.sim_time,
                    took_s: took,
                    ..Default::default()
                }
            }
        };
        let _ = link.results.force_push(reading);
        let _ = link.free.push(input);
    }
}

/// The fine model, or none (told as a failed check, with the cause in the
/// log) when it cannot be built.
fn build(
    link: &EstimatorLink,
    source: &ShadowSource,
    coarse: &vesselsim::mesh::Mesh,
) -> Option<FineShadow> {
    let t0 = Instant::now();
    let built = vesselsim::scene::build::parse(&source.origin, &source.text).and_then(|cfg| {
        FineShadow::build(
            &source.origin,
            &cfg,
            &vesselsim_io::SceneDir::new(&source.dir),
            coarse,
        )
    });
    match built {
        Ok(Some(shadow)) => {
            tracing::info!(
                fine_nodes = shadow.fine_nodes(),
                seconds = %crate::rounded::rounded(t0.elapsed().as_secs_f64()),
                "the error estimate's fine model is built"
            );
            Some(shadow)
        }
        Ok(None) => None,
        Err(e) => {
            tracing::warn!("the error estimate's fine model cannot be built: {e}");
            let _ = link.results.force_push(ErrorEstimateReading {
                state: EstimateState::Failed,
                ..Default::default()
            });
            None
        }
    }
}

/// A check's figures on the wire.
fn ready(e: &ErrorEstimate, took: f64) -> ErrorEstimateReading {
    ErrorEstimateReading {
        state: EstimateState::Ready,
        tick: e.tick,
        sim_time_s: e.sim_time,
        displacement_m: e.displacement,
        displacement_relative: e.displacement_relative,
        force_n: e.force,
        force_relative: e.force_relative,
        fine_force_n: e.fine_force,
        took_s: took,
    }
}
