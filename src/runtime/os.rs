//! The few OS calls the real-time loop needs (Linux): a monotonic clock, absolute-deadline
//! sleeps, timer slack, SCHED_FIFO and mlockall. Each privileged one reports why it failed, so
//! the caller can fall back and say so.

use std::io;

/// CLOCK_MONOTONIC [ns].
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid out-pointer; CLOCK_MONOTONIC always exists on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (TIMER_ABSTIME: no drift from wake-up
/// latency), resuming after signals.
pub fn sleep_until(deadline_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is valid; a null remainder is allowed with TIMER_ABSTIME.
        let r = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        if r != libc::EINTR {
            return;
        }
    }
}

/// Sets this thread's timer slack (the kernel's default of 50 µs delays every wake-up).
pub fn set_timer_slack_ns(ns: u64) -> io::Result<()> {
    // SAFETY: PR_SET_TIMERSLACK takes one unsigned long argument.
    let r = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, ns as libc::c_ulong, 0, 0, 0) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// Puts this thread under SCHED_FIFO at `priority` (1–99).
pub fn set_fifo_priority(priority: u32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority as libc::c_int,
    };
    // SAFETY: pthread_self() is this thread; `param` is valid for the call.
    let r = unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::from_raw_os_error(r))
    }
}

/// Locks every page in memory once it is touched (MCL_ONFAULT): nothing the process uses is
/// paged out, and reserved-but-unused memory (thread stacks, malloc arenas) is not made resident
/// (measured: plain MCL_CURRENT | MCL_FUTURE costs about 16 MB more RSS).
pub fn lock_memory() -> io::Result<()> {
    // SAFETY: plain syscall with flag arguments.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn absolute_sleep_never_wakes_early() {
        set_timer_slack_ns(1).unwrap();
        for _ in 0..20 {
            let deadline = monotonic_ns() + 200_000;
            sleep_until(deadline);
            assert!(monotonic_ns() >= deadline);
        }
    }

    #[test]
    fn a_deadline_in_the_past_returns_at_once() {
        let t0 = monotonic_ns();
        sleep_until(t0.saturating_sub(1_000_000));
        // Generous: only checks that it did not sleep a whole period or more.
        assert!(monotonic_ns() - t0 < 50_000_000);
    }
}
