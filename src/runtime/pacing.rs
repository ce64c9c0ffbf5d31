//! The pacing rule of the real-time loop, as a pure function of times (tested without a clock).
//!
//! Tick `k` is due at `start + k · period` (absolute deadlines: no drift). When the loop wakes
//! late it runs every tick that is due, so sim time stays locked to the wall clock. Ticks that are
//! more than `max_catch_up` periods late are still stepped but not published (counted as
//! skipped): the loop catches up at once instead of flooding subscribers with stale states.

/// What to do with one due tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TickAction {
    /// Step and publish.
    Publish,
    /// Step only: too late to be worth publishing.
    Skip,
}

/// The schedule of a periodic loop on a monotonic nanosecond clock.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Schedule {
    pub start_ns: u64,
    pub period_ns: u64,
    pub max_catch_up: u64,
}

impl Schedule {
    /// When tick `k` is due.
    pub fn deadline(&self, k: u64) -> u64 {
        self.start_ns + k * self.period_ns
    }

    /// How late tick `k` runs if it starts at `now` (0 when early).
    pub fn lateness(&self, k: u64, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.deadline(k))
    }

    /// Whether tick `k`, starting at `now`, is published or only stepped.
    pub fn action(&self, k: u64, now_ns: u64) -> TickAction {
        if self.lateness(k, now_ns) > self.max_catch_up * self.period_ns {
            TickAction::Skip
        } else {
            TickAction::Publish
        }
    }

    /// The last tick due at `now` (ticks `..=` it should have run).
    pub fn due_tick(&self, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.start_ns) / self.period_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Schedule = Schedule {
        start_ns: 1_000,
        period_ns: 1_000_000,
        max_catch_up: 5,
    };

    #[test]
    fn deadlines_are_absolute() {
        assert_eq!(S.deadline(0), 1_000);
        assert_eq!(S.deadline(3_600_000), 1_000 + 3_600_000 * 1_000_000);
    }

    #[test]
    fn late_ticks_within_the_bound_are_published_beyond_it_skipped() {
        assert_eq!(S.lateness(10, S.deadline(10) - 5), 0);
        assert_eq!(S.action(10, S.deadline(10) + 40_000), TickAction::Publish);
        assert_eq!(
            S.action(10, S.deadline(10) + 5_000_000),
            TickAction::Publish
        );
        assert_eq!(S.action(10, S.deadline(10) + 5_000_001), TickAction::Skip);
    }

    #[test]
    fn due_tick_follows_the_clock() {
        assert_eq!(S.due_tick(0), 0);
        assert_eq!(S.due_tick(S.deadline(7)), 7);
        assert_eq!(S.due_tick(S.deadline(7) + 999_999), 7);
    }
}
