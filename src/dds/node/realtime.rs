//! The DDS thread's real-time setup ([`DdsRealtime`]): SCHED_FIFO for the thread itself and for
//! RustDDS's event loop, each as far as permitted, with a note on what took effect. Neither is
//! pinned to a CPU: on the loop's CPU, the loop, the DDS thread and RustDDS's event loop of a
//! fleet of 100 at 1 kHz wanted more than the 95 % of a CPU the kernel lets SCHED_FIFO threads
//! have (`sched_rt_runtime_us`), and once a second all three stood still for ~50 ms (loop
//! lateness p99 38 ms). Unpinned, the kernel runs a woken DDS thread where nothing of higher
//! priority runs: another CPU while the loop steps, the loop's while it sleeps.

use crate::os;

/// The DDS thread's real-time setup (see `runtime::driver::ThreadPlan`): SCHED_FIFO at
/// `priority`, below the loop's, and RustDDS's event loop at `event_loop_priority`, on any CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DdsRealtime {
    pub priority: u32,
    pub event_loop_priority: Option<u32>,
}

/// Applies `rt` to the calling thread and the participant's event loop; says what took effect.
pub(super) fn setup_realtime(rt: DdsRealtime) -> Vec<String> {
    let mut notes = Vec::new();
    let p = rt.priority;
    match os::set_fifo_priority(p) {
        Ok(()) => notes.push(format!("DDS thread SCHED_FIFO priority {p}")),
        Err(e) => notes.push(format!("DDS thread SCHED_FIFO not permitted ({e})")),
    }
    if let Some(ep) = rt.event_loop_priority {
        event_loops_realtime(ep, &mut notes);
    }
    notes
}

/// Puts RustDDS's event loop threads under SCHED_FIFO at `priority`, below the DDS thread: it
/// runs once the DDS thread has published a whole tick (one wake-up for the tick: vendor/rustdds
/// patch 8).
fn event_loops_realtime(priority: u32, notes: &mut Vec<String>) {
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
    }
}
