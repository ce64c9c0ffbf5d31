//! The few OS calls the real-time loop needs (Linux): the monotonic and wall clocks, absolute-deadline
//! sleeps, timer slack, SCHED_FIFO and mlockall. Each privileged one reports why it failed, so
//! the caller can fall back and say so.

#![allow(unsafe_code)]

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

/// The wall clock [ns since the Unix epoch] (0 before 1970).
pub fn realtime_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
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

/// Puts thread `tid` of this process (a kernel thread id, as in `/proc/self/task`) under
/// SCHED_FIFO at `priority` (1–99).
pub fn set_thread_fifo_priority(tid: i32, priority: u32) -> io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority as libc::c_int,
    };
    // SAFETY: plain syscall; `param` is valid for the call.
    let r = unsafe { libc::sched_setscheduler(tid, libc::SCHED_FIFO, &param) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

/// The kernel thread ids of this process's threads whose name (`comm`, at most 15 bytes)
/// starts with `prefix`.
pub fn threads_named(prefix: &str) -> Vec<i32> {
    let Ok(dir) = std::fs::read_dir("/proc/self/task") else {
        return Vec::new();
    };
    let mut tids: Vec<i32> = dir
        .filter_map(|e| {
            let e = e.ok()?;
            let tid = e.file_name().to_str()?.parse().ok()?;
            let comm = std::fs::read_to_string(e.path().join("comm")).ok()?;
            comm.trim_end().starts_with(prefix).then_some(tid)
        })
        .collect();
    tids.sort_unstable();
    tids
}

/// The CPUs the calling thread may run on (its affinity mask), ascending; empty if unreadable.
pub fn allowed_cpus() -> Vec<usize> {
    // SAFETY: `set` is a valid, zeroed cpu_set_t of the size passed; CPU_ISSET reads within it.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return Vec::new();
        }
        (0..libc::CPU_SETSIZE as usize)
            .filter(|&c| libc::CPU_ISSET(c, &set))
            .collect()
    }
}

/// Restricts the calling thread to CPU `cpu`.
pub fn pin_to_cpu(cpu: usize) -> io::Result<()> {
    set_thread_affinity(0, &[cpu])
}

/// Restricts thread `tid` of this process (0: the calling thread) to `cpus` (each below
/// `CPU_SETSIZE`).
pub fn set_thread_affinity(tid: i32, cpus: &[usize]) -> io::Result<()> {
    // SAFETY: `set` is a valid, zeroed cpu_set_t; CPU_SET stays within it for c < CPU_SETSIZE.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        for &c in cpus {
            libc::CPU_SET(c, &mut set);
        }
        if libc::sched_setaffinity(tid, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0 {
            Ok(())
        } else {
            Err(io::Error::last_os_error())
        }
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
    fn a_thread_pinned_to_an_allowed_cpu_runs_only_there() {
        let cpus = allowed_cpus();
        assert!(!cpus.is_empty());
        let cpu = *cpus.last().unwrap();
        let got = std::thread::spawn(move || {
            pin_to_cpu(cpu).unwrap();
            // SAFETY: no arguments.
            (allowed_cpus(), unsafe { libc::sched_getcpu() })
        })
        .join()
        .unwrap();
        assert_eq!(got, (vec![cpu], cpu as i32));
    }

    #[test]
    fn threads_are_found_by_name() {
        let (started, up) = std::sync::mpsc::channel();
        let (stop, stopped) = std::sync::mpsc::channel::<()>();
        // The name is set before the closure runs.
        let t = std::thread::Builder::new()
            .name("quadsim-os-test".into())
            .spawn(move || {
                started.send(()).unwrap();
                let _ = stopped.recv();
            })
            .unwrap();
        up.recv().unwrap();
        assert_eq!(threads_named("quadsim-os-tes").len(), 1);
        assert!(threads_named("no such thread").is_empty());
        drop(stop);
        t.join().unwrap();
    }

    #[test]
    fn a_deadline_in_the_past_returns_at_once() {
        let t0 = monotonic_ns();
        sleep_until(t0.saturating_sub(1_000_000));
        // Generous: only checks that it did not sleep a whole period or more.
        assert!(monotonic_ns() - t0 < 50_000_000);
    }
}
