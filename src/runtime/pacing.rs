//! The pacing rule of the real-time loop, as a pure function of times (tested without a clock).
//!
//! Tick `k` is due at `start + k · period` (absolute deadlines: no drift). When the loop wakes
//! late it runs every tick that is due, so sim time stays locked to the wall clock. Ticks that are
//! more than `max_catch_up` periods late are still stepped but not published (counted as
//! skipped): the loop catches up at once instead of flooding subscribers with stale states.
//!
//! `quadsim replay` paces by the same rule ([`Playback`]): a recorded message is due at an
//! absolute deadline computed from its log time, so a late wake-up never shifts what follows.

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

/// The schedule of a recording played back at `rate`× on a monotonic nanosecond clock: the
/// message logged at `t` is due at `start + (t − origin) / rate` (a message logged before
/// `origin` is due at `start`). At rate 1 a message every `period` is due when tick `k` of a
/// [`Schedule`] with the same start and period is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Playback {
    pub start_ns: u64,
    /// The log time due at `start_ns` (the first message's).
    pub origin_ns: u64,
    /// Playback speed (1 = as recorded; > 0).
    pub rate: f64,
}

impl Playback {
    /// When the message logged at `log_ns` is due.
    pub fn deadline(&self, log_ns: u64) -> u64 {
        let span = log_ns.saturating_sub(self.origin_ns);
        let scaled = if self.rate == 1.0 {
            span
        } else {
            (span as f64 / self.rate) as u64
        };
        self.start_ns.saturating_add(scaled)
    }

    /// How late the message logged at `log_ns` goes out if sent at `now` (0 when early).
    pub fn lateness(&self, log_ns: u64, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.deadline(log_ns))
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

    #[test]
    fn playback_at_rate_one_keeps_the_tick_deadlines() {
        let p = Playback {
            start_ns: S.start_ns,
            origin_ns: 5_000_000_000,
            rate: 1.0,
        };
        for k in [0, 1, 999, 3_600_000] {
            assert_eq!(p.deadline(p.origin_ns + k * S.period_ns), S.deadline(k));
        }
        assert_eq!(p.lateness(p.origin_ns + 10, p.start_ns + 4), 0);
        assert_eq!(p.lateness(p.origin_ns + 10, p.start_ns + 25), 15);
    }

    #[test]
    fn playback_scales_by_its_rate_and_never_runs_before_its_start() {
        let p = Playback {
            start_ns: 100,
            origin_ns: 1_000,
            rate: 2.0,
        };
        assert_eq!(p.deadline(1_000), 100);
        assert_eq!(p.deadline(3_000), 1_100);
        assert_eq!(p.deadline(0), 100, "logged before the origin");
        let slow = Playback { rate: 0.5, ..p };
        assert_eq!(slow.deadline(3_000), 4_100);
    }
}
