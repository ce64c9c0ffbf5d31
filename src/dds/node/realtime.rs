//! The DDS thread's real-time setup ([`DdsRealtime`]): SCHED_FIFO and CPU affinity for the
//! thread itself and for RustDDS's event loop, each as far as permitted, with a note on what
//! took effect.

use crate::os;

/// The DDS thread's real-time setup (see `runtime::driver::ThreadPlan`): SCHED_FIFO at
/// `priority`, below the loop's, on the loop's CPU; RustDDS's event loop at
/// `event_loop_priority` on any CPU.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct DdsRealtime {
    pub priority: u32,
    pub cpu: Option<usize>,
    pub event_loop_priority: Option<u32>,
}

/// Applies `rt` to the calling thread and the participant's event loop; says what took effect.
pub(super) fn setup_realtime(rt: DdsRealtime) -> Vec<String> {
    let mut notes = Vec::new();
    let p = rt.priority;
    match os::set_fifo_priority(p) {
        Ok(()) => {
            notes.push(format!("DDS thread SCHED_FIFO priority {p}"));
            if let Some(cpu) = rt.cpu {
                match os::pin_to_cpu(cpu) {
                    Ok(()) => notes.push(format!("on CPU {cpu}")),
                    Err(e) => notes.push(format!("not pinned to CPU {cpu} ({e})")),
                }
            }
        }
        Err(e) => notes.push(format!("DDS thread SCHED_FIFO not permitted ({e})")),
    }
    if let Some(ep) = rt.event_loop_priority {
        event_loops_realtime(ep, rt.cpu, &mut notes);
    }
    notes
}

/// Puts RustDDS's event loop threads under SCHED_FIFO at `priority` (and on `cpu`).
fn event_loops_realtime(priority: u32, cpu: Option<usize>, notes: &mut Vec<String>) {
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
        // On the DDS thread's CPU, below it: it runs once the DDS thread has published the
        // whole tick and sleeps, and sends the tick's samples in one wake-up.
        if let Some(cpu) = cpu {
            match os::set_thread_affinity(tid, &[cpu]) {
                Ok(()) => notes.push(format!("RustDDS event loop on CPU {cpu}")),
                Err(e) => notes.push(format!("RustDDS event loop not pinned ({e})")),
            }
        }
    }
}
