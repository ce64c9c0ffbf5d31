//! The DDS thread's real-time setup ([`DdsRealtime`]): SCHED_FIFO and CPU affinity for the
//! thread itself and for RustDDS's event loop, each as far as permitted, with a note on what
//! took effect.
//!
//! Both run on the CPUs other than the loop's. On the loop's CPU, the loop, the DDS thread and
//! RustDDS's event loop of a fleet of 100 at 1 kHz wanted more than the 95 % of a CPU the kernel
//! lets SCHED_FIFO threads have (`sched_rt_runtime_us`), and once a second all three stood still
//! for ~50 ms (loop lateness p99 38 ms). On any CPU, the two took both CPUs of this 2-core
//! machine at N = 100 and starved the recorder below them (3.2 M messages dropped in 6 s). On
//! the others, the loop keeps its CPU, with the recorder in its sleep, and publishing a fleet
//! can never take more than what the other CPUs have.

use crate::os;

/// The DDS thread's real-time setup (see `runtime::driver::ThreadPlan`): SCHED_FIFO at
/// `priority`, below the loop's, and RustDDS's event loop at `event_loop_priority`, both on
/// `cpus` (none: any).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DdsRealtime {
    pub priority: u32,
    pub event_loop_priority: Option<u32>,
    pub cpus: Vec<usize>,
}

/// Applies `rt` to the calling thread and the participant's event loop; says what took effect.
pub(super) fn setup_realtime(rt: DdsRealtime) -> Vec<String> {
    let mut notes = Vec::new();
    let p = rt.priority;
    match os::set_fifo_priority(p) {
        Ok(()) => {
            notes.push(format!("DDS thread SCHED_FIFO priority {p}"));
            pin(0, "DDS thread", &rt.cpus, &mut notes);
        }
        Err(e) => notes.push(format!("DDS thread SCHED_FIFO not permitted ({e})")),
    }
    if let Some(ep) = rt.event_loop_priority {
        event_loops_realtime(ep, &rt.cpus, &mut notes);
    }
    notes
}

/// Restricts thread `tid` (0: the calling one) to `cpus`, if any, noting it as `what`.
fn pin(tid: i32, what: &str, cpus: &[usize], notes: &mut Vec<String>) {
    if cpus.is_empty() {
        return;
    }
    let list = cpus
        .iter()
        .map(usize::to_string)
        .collect::<Vec<_>>()
        .join(",");
    match os::set_thread_affinity(tid, cpus) {
        Ok(()) => notes.push(format!("{what} on CPU {list}")),
        Err(e) => notes.push(format!("{what} not pinned to CPU {list} ({e})")),
    }
}

/// Puts RustDDS's event loop threads under SCHED_FIFO at `priority`, below the DDS thread: it
/// runs once the DDS thread has published a whole tick (one wake-up for the tick: vendor/rustdds
/// patch 8).
fn event_loops_realtime(priority: u32, cpus: &[usize], notes: &mut Vec<String>) {
    let ep = priority;
    // RustDDS names it "RustDDS Participant <n> event loop" (`comm` keeps 15 bytes).
    let event_loops = os::threads_named("RustDDS Partici");
    if event_loops.is_empty() {
        notes.push("RustDDS event loop not found (normal scheduling)".into());
    }
    for tid in event_loops {
        match os::set_thread_fifo_priority(tid, ep) {
            Ok(()) => notes.push(format!("RustDDS event loop SCHED_FIFO priority {ep}")),
            Err(e) => notes.push(format!("RustDDS event loop SCHED_FIFO not permitted ({e})")),
        }
        pin(tid, "RustDDS event loop", cpus, notes);
    }
}
