//! Time in the core: [`SimTime`] (since the start of a run) and [`Stamp`] (on the node's clock).
//!
//! The core never reads a clock; time is always an argument. Sim time is derived from the tick
//! index (`tick * period`), so it never drifts. A [`Stamp`] is what header stamps and log times
//! carry: sim time plus the session's epoch (the wall-clock time of tick 0 in `realtime`, 0 in
//! the sim-time modes). The two are separate types so that a sim time is never taken for a
//! wall-clock stamp, nor the other way round. Wire types (`builtin_interfaces/Time`) are made
//! from their `sec_nanosec`.

use std::fmt;

/// Nanoseconds since the start of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct SimTime(u64);

impl SimTime {
    pub const ZERO: SimTime = SimTime(0);

    pub const fn from_nanos(ns: u64) -> Self {
        SimTime(ns)
    }

    /// The time of tick `tick` for a loop of period `period_ns`.
    pub const fn from_tick(tick: u64, period_ns: u64) -> Self {
        SimTime(tick * period_ns)
    }

    /// Seconds to nanoseconds, rounded to the nearest nanosecond. `None` for negative or
    /// non-finite input, or beyond ~584 years.
    pub fn from_secs_f64(s: f64) -> Option<Self> {
        let ns = (s * 1e9).round();
        (ns.is_finite() && ns >= 0.0 && ns < u64::MAX as f64).then_some(SimTime(ns as u64))
    }

    pub const fn nanos(self) -> u64 {
        self.0
    }

    pub fn as_secs_f64(self) -> f64 {
        self.0 as f64 * 1e-9
    }

    /// `(sec, nanosec)` as `builtin_interfaces/Time` wants them (sec saturates at i32::MAX).
    pub fn sec_nanosec(self) -> (i32, u32) {
        let sec = (self.0 / 1_000_000_000).min(i32::MAX as u64) as i32;
        (sec, (self.0 % 1_000_000_000) as u32)
    }

    /// The first tick at or after this time.
    pub fn ceil_tick(self, period_ns: u64) -> u64 {
        self.0.div_ceil(period_ns)
    }
}

impl fmt::Display for SimTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.6} s", self.as_secs_f64())
    }
}

/// A time on the node's clock [ns]: a header stamp or a log time. See the module docs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Stamp(u64);

impl Stamp {
    pub const ZERO: Stamp = Stamp(0);

    pub const fn from_nanos(ns: u64) -> Self {
        Stamp(ns)
    }

    /// The stamp of sim time `t` in a session whose tick 0 is at `epoch_ns` on the node's clock.
    pub const fn at(epoch_ns: u64, t: SimTime) -> Self {
        Stamp(epoch_ns + t.0)
    }

    pub const fn nanos(self) -> u64 {
        self.0
    }

    /// `(sec, nanosec)` as `builtin_interfaces/Time` wants them (sec saturates at i32::MAX).
    pub fn sec_nanosec(self) -> (i32, u32) {
        SimTime(self.0).sec_nanosec()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_times_do_not_drift() {
        // 1 kHz for one day: exact, unlike summing 0.001 in f64.
        let t = SimTime::from_tick(86_400_000, 1_000_000);
        assert_eq!(t.nanos(), 86_400 * 1_000_000_000);
        assert_eq!(t.sec_nanosec(), (86_400, 0));
    }

    #[test]
    fn seconds_round_to_nearest_nanosecond() {
        assert_eq!(SimTime::from_secs_f64(1.0).unwrap().nanos(), 1_000_000_000);
        // 0.1 * 1e9 is not exact in f64; rounding keeps it at 100 ms.
        assert_eq!(SimTime::from_secs_f64(0.1).unwrap().nanos(), 100_000_000);
        assert!(SimTime::from_secs_f64(-1e-3).is_none());
        assert!(SimTime::from_secs_f64(f64::NAN).is_none());
        assert!(SimTime::from_secs_f64(f64::INFINITY).is_none());
    }

    #[test]
    fn command_times_map_to_the_next_tick_boundary() {
        let p = 1_000_000;
        assert_eq!(SimTime::from_secs_f64(1.0).unwrap().ceil_tick(p), 1000);
        assert_eq!(SimTime::from_secs_f64(1.0005).unwrap().ceil_tick(p), 1001);
        assert_eq!(SimTime::ZERO.ceil_tick(p), 0);
    }

    #[test]
    fn splits_into_ros_time() {
        assert_eq!(
            SimTime::from_nanos(2_500_000_001).sec_nanosec(),
            (2, 500_000_001)
        );
    }
}
