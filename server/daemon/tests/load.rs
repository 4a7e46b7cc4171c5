//! The load test of issue 8, on loopback and bounded in time: the default
//! scene served at 1 kHz to a master (TCP, a poke repeated), a haptic loop
//! (shared memory, draining every contact sample) and an observer of the
//! server's statistics — alone for 4 s, then with 32 renderers subscribed
//! to every node's displacement at every tick (TCP, full rate) for 10 s,
//! then alone again for 4 s once the renderers have gone. The unloaded baseline is
//! both quiet phases: on a shared VM the step time drifts within a run, and
//! a baseline taken only before the load would charge that drift to it.
//!
//! What it asserts does not depend on the machine's speed: the haptic loop
//! misses no contact sample, the master's commands are all applied, every
//! renderer keeps receiving frames, and the server's resident memory stays
//! within what its bounded per-client queues can hold. The step-time
//! medians (before, under and after the load; wall clock, and the step's CPU
//! time on its thread) and the overrun rates are measured and printed (JSON
//! on stderr) for `docs/reliability.md`: speed lives in reports, not in
//! assertions.
//!
//! With two CPUs or more, the server's simulation thread runs alone on the
//! first CPU this process may use (`--loop-cpu`); its other threads and the
//! test's clients run on the others.
//!
//! `VESSELSIM_LOAD_SECONDS` sets the loaded phase (default 10: 10 000
//! contact samples, each of which must arrive, and a leak of 100 bytes a
//! frame sent already passes the memory bound; docs/reliability.md's
//! figures are of `VESSELSIM_LOAD_SECONDS=60`).

#[path = "it/common/mod.rs"]
mod common;

use common::{cpus_allowed, unique_instance, Client, Server};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use vesselsim_clients::connection::Connection;
use vesselsim_clients::console::{replay, scripted, Pacing, ReplayOptions};
use vesselsim_proto::messages::*;

const RENDERERS: usize = 32;
/// Quiet phases before and after the load: long enough for two of the
/// server's once-a-second statistics past the first second of each.
const BASELINE: Duration = Duration::from_secs(4);
/// The quiet phase after the renderers have gone.
const AFTER: Duration = Duration::from_secs(4);

fn rss_kib(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
        .expect("VmRSS in /proc/PID/status")
}

/// Pins the calling thread and the threads it starts to `cpus`.
fn pin_this_thread_to(cpus: &[usize]) {
    // SAFETY: a zeroed cpu_set_t of our own, indices the kernel listed.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        assert_eq!(
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set),
            0,
            "cannot pin the test's client threads"
        );
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    assert!(!v.is_empty());
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

#[test]
fn thirty_two_renderers_a_master_and_a_haptic_loop_lose_nothing() {
    let loaded_for = Duration::from_secs(
        std::env::var("VESSELSIM_LOAD_SECONDS")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(10),
    );
    let instance = unique_instance();
    // With two CPUs or more the server's simulation thread gets the first
    // to itself (`--loop-cpu`) and everything else — the server's publisher,
    // network and recorder threads, and every client thread — the others:
    // the deployment docs/reliability.md recommends.
    // The CPUs the kernel lets this process use (a container's cpuset
    // need not start at 0): the first for the loop, the rest for the rest.
    let cpus = cpus_allowed("/proc/self/status");
    let pinned = cpus.len() >= 2;
    let server = if pinned {
        pin_this_thread_to(&cpus[1..]);
        let all = cpus
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",");
        let loop_cpu = cpus[0].to_string();
        Server::start_with(&[
            "--instance",
            &instance,
            "--cpus",
            &all,
            "--loop-cpu",
            &loop_cpu,
        ])
    } else {
        Server::start_with(&["--instance", &instance])
    };
    let pid = server.child.id();
    let stop = Arc::new(AtomicBool::new(false));
    let t0 = Instant::now();

    // Statistics once a second, with the time they came.
    let stats: Arc<Mutex<Vec<(f64, StepStats)>>> = Default::default();
    let observer = {
        let (stats, stop, addr) = (stats.clone(), stop.clone(), server.addr.clone());
        std::thread::spawn(move || {
            let (mut c, _) = Client::hello(&addr, Role::Observer);
            c.send(&Command::Subscribe(Subscribe {
                displacements: None,
                contact: false,
                state: false,
                stats: true,
            }));
            while !stop.load(Ordering::Relaxed) {
                if let Some(Output::Stats(s)) = c.recv() {
                    stats.lock().unwrap().push((t0.elapsed().as_secs_f64(), s));
                }
            }
        })
    };

    // The master pokes the wall over and over for the whole run.
    let total = BASELINE + loaded_for + AFTER + Duration::from_secs(2);
    let master = {
        let addr = server.addr.clone();
        std::thread::spawn(move || {
            let mut conn = Connection::connect(&format!("tcp://{addr}"), Role::Master, "load")
                .expect("master connects");
            replay(
                &mut conn,
                &scripted("poke").unwrap(),
                &ReplayOptions {
                    pacing: Pacing::RealTime,
                    repeat: true,
                    duration_s: Some(total.as_secs_f64()),
                    dt: 1e-3,
                },
                |_| {},
            )
            .expect("the master runs")
        })
    };

    // The haptic loop drains the queued contact samples at ~1 kHz and
    // checks that ticks follow one another with no gap.
    let haptic = {
        let (stop, instance) = (stop.clone(), instance.clone());
        std::thread::spawn(move || {
            let mut conn = Connection::connect(&format!("shm://{instance}"), Role::Haptic, "load")
                .expect("haptic connects");
            let mut buf = Vec::new();
            let (mut last, mut samples, mut gaps, mut in_contact) = (None::<u64>, 0u64, 0u64, 0u64);
            while !stop.load(Ordering::Relaxed) {
                buf.clear();
                conn.contact_samples(&mut buf).unwrap();
                for s in &buf {
                    if let Some(l) = last {
                        if s.tick != l + 1 {
                            gaps += 1;
                        }
                    }
                    last = Some(s.tick);
                    samples += 1;
                    in_contact += s.in_contact as u64;
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            (samples, gaps, in_contact)
        })
    };

    std::thread::sleep(BASELINE);
    let rss_start = rss_kib(pid);

    // 32 renderers, every node at every tick; each counts its frames per
    // five-second window.
    let loaded_at = t0.elapsed().as_secs_f64();
    let windows = (loaded_for.as_secs() / 5).max(1) as usize;
    let renderers_stop = Arc::new(AtomicBool::new(false));
    let renderers: Vec<_> = (0..RENDERERS)
        .map(|_| {
            let (stop, addr) = (renderers_stop.clone(), server.addr.clone());
            let counts: Arc<Vec<AtomicU64>> =
                Arc::new((0..windows + 1).map(|_| AtomicU64::new(0)).collect());
            let c2 = counts.clone();
            let h = std::thread::spawn(move || {
                let (mut c, _) = Client::hello(&addr, Role::Renderer);
                c.send(&Command::Subscribe(common::every_frame()));
                let started = Instant::now();
                let mut nodes = 0;
                while !stop.load(Ordering::Relaxed) {
                    match c.recv() {
                        Some(Output::Displacements(f)) => {
                            nodes = f.displacements_m.len();
                            let w = ((started.elapsed().as_secs() / 5) as usize).min(windows);
                            c2[w].fetch_add(1, Ordering::Relaxed);
                        }
                        Some(_) => {}
                        None => panic!("a renderer was disconnected"),
                    }
                }
                nodes
            });
            (h, counts)
        })
        .collect();
    let mut rss = vec![];
    let loaded_start = Instant::now();
    while loaded_start.elapsed() < loaded_for {
        std::thread::sleep(Duration::from_secs(5).min(loaded_for));
        rss.push(rss_kib(pid));
    }
    let loaded_end = t0.elapsed().as_secs_f64();
    renderers_stop.store(true, Ordering::Relaxed);
    let mut frames_per_renderer = vec![];
    for (h, counts) in renderers {
        let nodes = h.join().expect("a renderer thread");
        assert_eq!(nodes, 468, "renderers get every node");
        let c: Vec<u64> = counts.iter().map(|a| a.load(Ordering::Relaxed)).collect();
        // Every complete five-second window had frames: no renderer starved.
        assert!(
            c[..windows].iter().all(|&n| n > 0),
            "a renderer went without frames for five seconds: {c:?}"
        );
        frames_per_renderer.push(c.iter().sum::<u64>() as f64);
    }
    // Renderers gone (their sockets closed with their threads): quiet again.
    let after_from = t0.elapsed().as_secs_f64();
    std::thread::sleep(AFTER);
    let after_to = t0.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let console = master.join().expect("the master thread");
    let (samples, gaps, in_contact) = haptic.join().expect("the haptic thread");
    observer.join().unwrap();

    // No contact sample missed on shared memory, and the wall was touched.
    assert!(samples > 1000, "{samples} contact samples");
    assert_eq!(gaps, 0, "the haptic loop missed contact samples");
    assert!(in_contact > 0, "the poke never touched the wall");
    // Every pose was sent without an error from the server.
    assert!(console.errors.is_empty(), "{:?}", console.errors);
    // Resident memory bounded under load: what the server may legitimately
    // hold on top of its start is each renderer's frame queue filled
    // (client_queue = 64 frames of 468 nodes × 16 bytes), plus 5 % and
    // 2 MiB of allocator slack. A queue that fills slowly makes RSS rise
    // in steps up to that; a leak of even 100 bytes per frame sent (~3 MiB
    // every second here) passes it within the 10 s of load.
    let queues_kib = RENDERERS as f64 * 64.0 * (468.0 * 16.0 + 64.0) / 1024.0;
    let bound = rss_start as f64 * 1.05 + 2048.0 + queues_kib;
    let rss_max = *rss.iter().max().unwrap();
    assert!(
        (rss_max as f64) < bound,
        "RSS beyond what the queues can hold: {rss_start} KiB → {rss:?} (bound {bound:.0} KiB)"
    );

    let stats = stats.lock().unwrap();
    let p50 = |from: f64, to: f64, pick: fn(&StepStats) -> f64| {
        median(
            stats
                .iter()
                .filter(|(t, _)| *t > from + 1.0 && *t <= to)
                .map(|(_, s)| pick(s))
                .collect(),
        )
    };
    let before = |pick| p50(1.0, loaded_at, pick);
    let loaded = |pick| p50(loaded_at + 2.0, loaded_end, pick);
    let after = |pick| p50(after_from, after_to, pick);
    let wall = |s: &StepStats| s.step_us_p50;
    let cpu = |s: &StepStats| s.step_cpu_us_p50;
    let wall_p99 = |s: &StepStats| s.step_us_p99;
    let (wall_before, wall_loaded, wall_after) = (before(wall), loaded(wall), after(wall));
    let (cpu_before, cpu_loaded, cpu_after) = (before(cpu), loaded(cpu), after(cpu));
    assert!(
        cpu_before > 0.0 && cpu_loaded > 0.0 && cpu_after > 0.0,
        "no step CPU time reported"
    );
    // Overruns are cumulative in the statistics: per second, phase by phase.
    let overruns_at = |t: f64| {
        stats
            .iter()
            .filter(|(at, _)| *at <= t)
            .map(|(_, s)| s.overruns)
            .max()
            .unwrap_or(0) as f64
    };
    let rate = |from: f64, to: f64| (overruns_at(to) - overruns_at(from)) / (to - from);
    let report = serde_json::json!({
        "loaded_seconds": loaded_for.as_secs(),
        "loop_alone_on_its_cpu": pinned,
        "renderers": RENDERERS,
        "step_us_p50": [wall_before, wall_loaded, wall_after],
        "step_us_p99": [before(wall_p99), loaded(wall_p99), after(wall_p99)],
        "step_cpu_us_p50": [cpu_before, cpu_loaded, cpu_after],
        "loaded_over_unloaded": 2.0 * wall_loaded / (wall_before + wall_after),
        "cpu_loaded_over_unloaded": 2.0 * cpu_loaded / (cpu_before + cpu_after),
        "overruns_per_s": [rate(1.0, loaded_at), rate(loaded_at, loaded_end), rate(after_from, after_to)],
        "frames_per_renderer_per_s_median": median(frames_per_renderer) / loaded_for.as_secs_f64(),
        "contact_samples": samples,
        "contact_gaps": gaps,
        "poses_sent": console.poses_sent,
        "rss_kib_at_load_start": rss_start,
        "rss_kib_every_5_s": rss,
        "rss_kib_bound": bound,
    });
    eprintln!("load report: {report}");
}
