//! `loop_cpu`: the simulation thread gets a CPU to itself and every other
//! thread of the daemon keeps off it — read back from the kernel
//! (`/proc/PID/task/*/status`) of a real `vesseld serve`.

use crate::common;

use common::{cpus_allowed, unique_instance, Server};
use std::process::Command;

/// (thread name, CPUs it may run on) for every thread of `pid`.
fn threads(pid: u32) -> Vec<(String, Vec<usize>)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let dir = task.unwrap().path();
        let name = std::fs::read_to_string(dir.join("comm")).unwrap_or_default();
        let cpus = cpus_allowed(&dir.join("status").to_string_lossy());
        if !cpus.is_empty() {
            out.push((name.trim().to_string(), cpus));
        }
    }
    out
}

#[test]
fn the_loop_gets_its_cpu_and_every_other_thread_keeps_off_it() {
    // The CPUs this process may use (a container's cpuset need not start
    // at 0), read the way the server's will be.
    let allowed = cpus_allowed("/proc/self/status");
    if allowed.len() < 2 {
        eprintln!("one CPU: nothing to keep apart");
        return;
    }
    let l = *allowed.last().unwrap();
    let server = Server::start_with(&[
        "--instance",
        &unique_instance(),
        "--loop-cpu",
        &l.to_string(),
    ]);
    // The banner is printed once every thread has started.
    let all = threads(server.child.id());
    let sim: Vec<_> = all.iter().filter(|(n, _)| n == "vesseld-sim").collect();
    assert_eq!(sim.len(), 1, "{all:?}");
    assert_eq!(sim[0].1, vec![l], "the loop on its CPU alone: {all:?}");
    let others: Vec<_> = all.iter().filter(|(n, _)| n != "vesseld-sim").collect();
    assert!(others.len() >= 2, "{all:?}");
    for (name, on) in others {
        assert!(
            !on.contains(&l) && !on.is_empty(),
            "{name} may run on the loop's CPU: {on:?}"
        );
    }
}

#[test]
fn a_loop_cpu_outside_cpu_affinity_is_refused_by_name() {
    let out = Command::new(env!("CARGO_BIN_EXE_vesseld"))
        .args(["serve", "--listen", "127.0.0.1:0", "--no-shm"])
        .args(["--cpus", "0", "--loop-cpu", "5"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(
        e.contains("loop_cpu = 5") && e.contains("cpu_affinity = [0]"),
        "{e}"
    );
}
