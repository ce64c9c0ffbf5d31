//! How a participant and its writers are set up: a participant's options (its domain and,
//! with an enclave, DDS Security) and a writer's QoS profile ([`WriterFlow`]: what a reliable
//! writer does when a reader has not acknowledged what it holds).

use ros2_client::qos::{
    Durability as DdsDurability, History, Reliability as DdsReliability, WhenFull,
};
use ros2_client::{ContextOptions, QosProfile};
use std::time::Duration;

use crate::ros::qos::{Durability, Qos, Reliability};

/// A participant's options: its domain and, with an enclave, DDS Security from its files.
pub(crate) fn context_options(
    domain_id: u16,
    enclave: Option<&crate::dds::security::Enclave>,
) -> ContextOptions {
    let opts = ContextOptions::new().domain_id(domain_id);
    #[cfg(feature = "security")]
    if let Some(e) = enclave {
        // sros2 writes the private key unencrypted.
        return opts.enable_security(&e.dir, String::new());
    }
    #[cfg(not(feature = "security"))]
    let _ = enclave;
    opts
}

/// What a reliable writer does when a reader has not acknowledged what it holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WriterFlow {
    /// Never waits: keep-last keeps the newest `depth` samples, acknowledged or not, and a
    /// reader that fell behind (an outage) is repaired from those (real time: the newest state
    /// matters, and the repair after any outage is bounded by the depth).
    KeepLast,
    /// Keeps every unacknowledged sample (up to RustDDS's 8192) and waits up to 100 ms for
    /// acknowledgements when that window is full: every sample reaches a matched reader
    /// (lockstep and fast: time waits for the subscribers instead of losing states).
    Lossless,
}

/// The QoS profile of a writer (or reader) of `q` that behaves as `flow` says.
pub(crate) fn profile(q: &Qos, flow: WriterFlow) -> QosProfile {
    QosProfile::publisher_default()
        .reliability(match q.reliability {
            Reliability::Reliable => DdsReliability::Reliable {
                when_full: match flow {
                    // max_blocking_time 0: the vendored RustDDS replaces the oldest sample
                    // (vendor/rustdds/QUADSIM_PATCH.md); a full send backlog fails at once
                    // and the DDS thread counts it.
                    WriterFlow::KeepLast => WhenFull::Fail,
                    WriterFlow::Lossless => WhenFull::Wait(Duration::from_millis(100)),
                },
            },
            Reliability::BestEffort => DdsReliability::BestEffort,
        })
        .durability(match q.durability {
            Durability::Volatile => DdsDurability::Volatile,
            Durability::TransientLocal => DdsDurability::TransientLocal,
        })
        .history(History::KeepLast {
            depth: q.depth as usize,
        })
}
