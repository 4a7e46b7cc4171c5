//! Thread priorities and the thread's own CPU clock: the simulation thread keeps the process's priority,
//! and the daemon's helper threads (network, publisher, recorder, shared
//! memory sweep) lower their own by `helper_nice`. On a machine with few
//! cores, a burst of renderer traffic then delays frames to renderers —
//! which drop and count them — instead of delaying the physics step a
//! haptic loop depends on. Raising one's own nice value needs no
//! privilege; a real-time class for the loop would (and is left to the
//! deployment: `chrt`). `loop_cpu` gives the loop a CPU of its own and
//! keeps every other thread of the daemon off it.

/// Lowers the calling thread's priority by `nice` (0 leaves it). Linux
/// only: elsewhere, and on failure, nothing changes.
pub fn lower_this_thread(nice: i32) {
    if nice <= 0 {
        return;
    }
    #[cfg(target_os = "linux")]
    // SAFETY: plain syscalls on the calling thread's own id; no memory is
    // shared with the kernel.
    unsafe {
        let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
        let now = libc::getpriority(libc::PRIO_PROCESS, tid);
        let _ = libc::setpriority(libc::PRIO_PROCESS, tid, (now + nice).min(19));
    }
}

/// Pins the calling thread — and every thread it starts afterwards — to
/// `cpus` (Linux; elsewhere an error). For a deployment that keeps the
/// loop on cores of its own, away from clients and other work.
pub fn pin_this_thread(cpus: &[usize]) -> Result<(), String> {
    #[cfg(target_os = "linux")]
    {
        let online = std::thread::available_parallelism().map_or(1, |n| n.get());
        // SAFETY: the cpu_set_t is ours and zeroed; the CPU_SET index is
        // checked against the set's size first.
        unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            for &c in cpus {
                if c >= 8 * std::mem::size_of::<libc::cpu_set_t>() {
                    return Err(format!("CPU {c} is beyond the kernel's CPU set"));
                }
                libc::CPU_SET(c, &mut set);
            }
            if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
                return Err(format!(
                    "CPUs {cpus:?}: the kernel refused ({}); this machine has {online} CPUs (0 to {})",
                    std::io::Error::last_os_error(),
                    online.saturating_sub(1)
                ));
            }
        }
        Ok(())
    }
    #[cfg(not(target_os = "linux"))]
    {
        Err(format!("CPUs {cpus:?}: pinning is supported on Linux only"))
    }
}

/// The CPUs the calling thread may run on now (Linux; elsewhere none).
pub fn allowed_cpus() -> Vec<usize> {
    #[cfg(target_os = "linux")]
    // SAFETY: sched_getaffinity writes only into the cpu_set_t we own, of
    // the size we pass; CPU_ISSET reads it within that size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) == 0 {
            return (0..8 * std::mem::size_of::<libc::cpu_set_t>())
                .filter(|&c| libc::CPU_ISSET(c, &set))
                .collect();
        }
    }
    Vec::new()
}

/// The CPUs for every thread but the simulation loop's: `cpu_affinity`
/// (or every CPU allowed now) without `loop_cpu`, so the loop has its CPU
/// to itself. None when nothing is to be pinned; when the loop's CPU is
/// the only one, the helpers share it (there is nowhere else).
pub fn helper_cpus(cpu_affinity: Option<&[usize]>, loop_cpu: Option<usize>) -> Option<Vec<usize>> {
    let Some(l) = loop_cpu else {
        return cpu_affinity.map(<[usize]>::to_vec);
    };
    let base = cpu_affinity.map_or_else(allowed_cpus, <[usize]>::to_vec);
    let rest: Vec<usize> = base.iter().copied().filter(|&c| c != l).collect();
    Some(if rest.is_empty() { base } else { rest })
}

/// CPU time the calling thread has used (s), from the thread's own clock
/// (a vDSO call, no allocation); 0 where there is none.
pub fn thread_cpu_s() -> f64 {
    #[cfg(unix)]
    // SAFETY: clock_gettime writes only into the timespec we own.
    unsafe {
        let mut t = libc::timespec {
            tv_sec: 0,
            tv_nsec: 0,
        };
        if libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut t) == 0 {
            return t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9;
        }
    }
    0.0
}

#[cfg(all(test, target_os = "linux"))]
mod tests {
    #[test]
    fn a_helper_thread_lowers_only_itself() {
        // SAFETY: as above.
        let nice_of = || unsafe {
            libc::getpriority(
                libc::PRIO_PROCESS,
                libc::syscall(libc::SYS_gettid) as libc::id_t,
            )
        };
        let before = nice_of();
        let helper = std::thread::spawn(move || {
            super::lower_this_thread(5);
            nice_of()
        })
        .join()
        .unwrap();
        assert_eq!(helper, (before + 5).min(19));
        assert_eq!(nice_of(), before, "the calling thread is untouched");
    }

    #[test]
    fn pinning_applies_to_the_thread_and_a_missing_cpu_is_refused_by_number() {
        std::thread::spawn(|| {
            super::pin_this_thread(&[0]).unwrap();
            assert_eq!(super::allowed_cpus(), vec![0]);
            let e = super::pin_this_thread(&[1000]).unwrap_err();
            assert!(e.contains("1000"), "{e}");
        })
        .join()
        .unwrap();
    }

    #[test]
    fn helpers_keep_off_the_loop_cpu_unless_it_is_the_only_one() {
        use super::helper_cpus;
        assert_eq!(helper_cpus(None, None), None);
        assert_eq!(helper_cpus(Some(&[0, 1]), None), Some(vec![0, 1]));
        assert_eq!(helper_cpus(Some(&[0, 1, 3]), Some(1)), Some(vec![0, 3]));
        assert_eq!(helper_cpus(Some(&[2]), Some(2)), Some(vec![2]));
        // Without cpu_affinity: every CPU this thread may use, less the loop's.
        let allowed = super::allowed_cpus();
        assert!(!allowed.is_empty());
        let l = allowed[0];
        let rest = helper_cpus(None, Some(l)).unwrap();
        if allowed.len() > 1 {
            assert!(!rest.contains(&l) && rest.len() == allowed.len() - 1);
        } else {
            assert_eq!(rest, allowed);
        }
    }

    #[test]
    fn the_thread_clock_counts_work_not_sleep() {
        let t0 = super::thread_cpu_s();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let slept = super::thread_cpu_s() - t0;
        let t1 = super::thread_cpu_s();
        let mut x = 0u64;
        let start = std::time::Instant::now();
        while start.elapsed() < std::time::Duration::from_millis(50) {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1);
        }
        std::hint::black_box(x);
        let busy = super::thread_cpu_s() - t1;
        // Sleeping costs almost no CPU; 50 ms of spinning costs most of
        // 50 ms even on a shared machine (a quarter is a loose floor).
        assert!(slept < 0.01, "slept {slept} s of CPU");
        assert!(busy > 0.0125, "spun {busy} s of CPU");
    }
}
