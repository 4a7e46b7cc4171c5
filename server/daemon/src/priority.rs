//! Thread priorities: the simulation thread keeps the process's priority,
//! and the daemon's helper threads (network, publisher, recorder, shared
//! memory sweep) lower their own by `helper_nice`. On a machine with few
//! cores, a burst of renderer traffic then delays frames to renderers —
//! which drop and count them — instead of delaying the physics step a
//! haptic loop depends on. Raising one's own nice value needs no
//! privilege; a real-time class for the loop would (and is left to the
//! deployment: `chrt`).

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
}
