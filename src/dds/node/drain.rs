//! What keeps one reader or one warning from holding the DDS thread: [`drain`] takes at most
//! [`MAX_TAKES`] samples (or errors) from a reader per pass, and [`RateLimit`] lets a warning
//! through at most once a second.

use std::time::{Duration, Instant};

/// The most samples (or errors) taken from one reader per wake-up: a reader that keeps
/// failing cannot hold the thread, and what it still holds is taken on the next pass.
pub(super) const MAX_TAKES: usize = 256;

/// Takes from `take` until it has nothing (`Ok(None)`) or `MAX_TAKES` times, passing each
/// sample, or error, to `each` (an error does not stop the draining). Says whether it stopped
/// at the bound (the reader may hold more).
pub(super) fn drain<T, E>(
    mut take: impl FnMut() -> Result<Option<T>, E>,
    mut each: impl FnMut(Result<T, E>),
) -> bool {
    for _ in 0..MAX_TAKES {
        match take() {
            Ok(Some(x)) => each(Ok(x)),
            Ok(None) => return false,
            Err(e) => each(Err(e)),
        }
    }
    true
}

/// Lets a warning through at most once a second.
#[derive(Default)]
pub(super) struct RateLimit {
    last: Option<Instant>,
}

impl RateLimit {
    pub fn ready(&mut self) -> bool {
        let now = Instant::now();
        let ready = self
            .last
            .is_none_or(|t| now.duration_since(t) >= Duration::from_secs(1));
        if ready {
            self.last = Some(now);
        }
        ready
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn drain_counts_errors_and_keeps_going() {
        let mut script = vec![Ok(Some(1)), Err("bad"), Ok(Some(2)), Err("bad"), Ok(None)];
        script.reverse();
        let (mut got, mut errors) = (Vec::new(), 0);
        let more = drain(
            || script.pop().unwrap_or(Ok(None)),
            |x| match x {
                Ok(x) => got.push(x),
                Err(_) => errors += 1,
            },
        );
        assert!(!more);
        assert_eq!(got, [1, 2]);
        assert_eq!(errors, 2);
        assert!(script.is_empty());
    }

    #[test]
    fn drain_is_bounded_under_persistent_errors() {
        let mut calls = 0;
        let more = drain(
            || {
                calls += 1;
                Err::<Option<()>, _>("bad")
            },
            |_| {},
        );
        assert!(more);
        assert_eq!(calls, MAX_TAKES);
    }

    #[test]
    fn rate_limit_lets_one_warning_a_second_through() {
        let mut w = RateLimit::default();
        assert!(w.ready());
        assert!(!w.ready());
        w.last = w.last.and_then(|t| t.checked_sub(Duration::from_secs(2)));
        assert!(w.ready());
    }
}
