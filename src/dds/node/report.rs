//! What the DDS thread did, for the exit summary and /diagnostics: [`DdsReport`]'s counts and
//! the [`Handoff`] timings of a tick's state on its way out.

use crate::stats::Histogram;

/// Counts of what the DDS thread did, for the exit summary and /diagnostics.
#[derive(Clone, Debug, Default)]
pub struct DdsReport {
    pub published: u64,
    /// `publish()` errors (a reliable reader's window was full).
    pub publish_errors: u64,
    pub commands_received: u64,
    /// Commands that arrived but failed to decode (`take()` errors); the session counts them
    /// as rejected (they reach it through [`crate::dds::link::DdsEnd::undecodable`]).
    pub command_errors: u64,
    pub requests: u64,
    /// Service requests that failed to decode (`receive_request()` errors).
    pub request_errors: u64,
    /// Service replies that could not be sent (`send_response()` errors).
    pub reply_errors: u64,
    /// Replies that waited for their client's reply reader to match (a client that called at
    /// once), and of those, the ones written unmatched after the bound.
    pub replies_held: u64,
    pub replies_unmatched: u64,
    pub handoff: Handoff,
}

/// Where a tick's state spends its time on the way out [ns], per published tick: from its
/// header stamp (the tick's wall-clock due time) until the loop queued it (the loop's wake-up
/// lateness and the step), from there until the DDS thread took it (its wake-up), and the
/// `publish()` calls of the tick (each stamps its sample's RTPS source timestamp as it starts).
#[derive(Clone, Debug, Default)]
pub struct Handoff {
    pub stamp_to_queued: Histogram,
    pub queued_to_taken: Histogram,
    pub publish: Histogram,
}

impl DdsReport {
    /// Counts one `publish()`: sent, or failed.
    pub(super) fn count(&mut self, ok: bool) {
        if ok {
            self.published += 1;
        } else {
            self.publish_errors += 1;
        }
    }
}
