//! Which readers the DDS thread takes from on a pass. Each reader (and the waker) has its own
//! mio token: [`WAKE`], `~/reset`, `~/step`, one per parameter service, one per Simulation
//! Interfaces service, one per service of the `~/simulate_steps` action, then two per vehicle (its `cmd`, its `/<name>/reset`). [`Readiness`]
//! keeps one flag per token ([`TokenSet`]), so no two readers share one however many vehicles
//! there are: a pass takes from the readers poll said are readable, those left with samples,
//! and every reader on a sweep.

use mio::Token;
use std::time::Duration;

pub(super) const WAKE: Token = Token(0);
pub(super) const RESET: Token = Token(1);
pub(super) const STEP: Token = Token(2);
/// The parameter services' tokens follow, one each, then the Simulation Interfaces', then two
/// per vehicle.
const PARAMS: usize = 3;

/// The token of parameter service `i`.
pub(super) fn param_token(i: usize) -> Token {
    Token(PARAMS + i)
}

/// The token of Simulation Interfaces service `i`, after `params` parameter services.
pub(super) fn sim_token(params: usize, i: usize) -> Token {
    Token(PARAMS + params + i)
}

/// The services of the `~/simulate_steps` action.
pub(super) const ACTION_SERVICES: usize = 3;

/// The token of the action's service `i`, after `params` parameter and `sim` Simulation
/// Interfaces services.
pub(super) fn action_token(params: usize, sim: usize, i: usize) -> Token {
    Token(PARAMS + params + sim + i)
}

/// The tokens of vehicle `v`'s `cmd` subscription and reset service, after `params` parameter
/// and `sim` Simulation Interfaces services and the action's.
pub(super) fn vehicle_tokens(params: usize, sim: usize, v: usize) -> (Token, Token) {
    let base = PARAMS + params + sim + ACTION_SERVICES + 2 * v;
    (Token(base), Token(base + 1))
}

/// Every this many wake-ups the DDS thread takes from every reader, readable or not (a
/// notification missed would otherwise leave a request waiting; at 1 kHz, 32 ms at most).
pub(super) const SWEEP_EVERY: u64 = 32;

/// A set of tokens, one bit each (it grows to the largest token inserted), or every token.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TokenSet {
    every: bool,
    words: Vec<u64>,
}

impl TokenSet {
    /// The set of every token.
    pub fn every() -> Self {
        TokenSet {
            every: true,
            words: Vec::new(),
        }
    }

    pub fn insert(&mut self, t: Token) {
        let (word, bit) = (t.0 / 64, t.0 % 64);
        if self.words.len() <= word {
            self.words.resize(word + 1, 0);
        }
        self.words[word] |= 1 << bit;
    }

    pub fn contains(&self, t: Token) -> bool {
        self.every
            || self
                .words
                .get(t.0 / 64)
                .is_some_and(|w| w & (1 << (t.0 % 64)) != 0)
    }

    pub fn is_empty(&self) -> bool {
        !self.every && self.words.iter().all(|w| *w == 0)
    }

    /// Empties the set (keeping its room).
    pub fn clear(&mut self) {
        self.every = false;
        self.words.fill(0);
    }

    pub fn set_every(&mut self) {
        self.every = true;
    }
}

/// The readers due on this pass, and those to take from again on the next.
#[derive(Debug)]
pub(super) struct Readiness {
    due: TokenSet,
    again: TokenSet,
    wakes: u64,
}

impl Readiness {
    /// Every reader is due on the first pass.
    pub fn new() -> Self {
        Readiness {
            due: TokenSet::every(),
            again: TokenSet::default(),
            wakes: 0,
        }
    }

    /// Whether the reader of `t` is due on this pass.
    pub fn due(&self, t: Token) -> bool {
        self.due.contains(t)
    }

    /// Notes that the reader of `t` stopped at the bound of a pass (`bounded`): it may hold
    /// more, and is due again at once.
    pub fn more(&mut self, t: Token, bounded: bool) {
        if bounded {
            self.again.insert(t);
        }
    }

    /// Waits for the next pass: until a reader is readable or the waker fires (the timeout is
    /// only a safety net), not at all when a reader was left with samples. Then due: those
    /// readers, the ones left with samples, and every reader when nothing fired or on a sweep.
    pub fn wait(&mut self, poll: &mut mio::Poll, events: &mut mio::Events) {
        let timeout = if self.again.is_empty() {
            Duration::from_millis(10)
        } else {
            Duration::ZERO
        };
        let _ = poll.poll(events, Some(timeout));
        self.wakes += 1;
        self.next(
            events.iter().map(mio::event::Event::token),
            events.is_empty(),
        );
    }

    /// The next pass's due set: the readers left with samples and those of `fired`, or every
    /// reader when `idle` (the wait timed out) or on a sweep.
    fn next(&mut self, fired: impl Iterator<Item = Token>, idle: bool) {
        std::mem::swap(&mut self.due, &mut self.again);
        self.again.clear();
        for t in fired {
            self.due.insert(t);
        }
        if idle || self.wakes.is_multiple_of(SWEEP_EVERY) {
            self.due.set_every();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_token_has_its_own_flag_past_64() {
        // 300 tokens: a fleet of ~140 vehicles. The old u64 mask gave every token past 63
        // the same bit.
        const N: usize = 300;
        for t in 0..N {
            let mut s = TokenSet::default();
            s.insert(Token(t));
            let hits: Vec<usize> = (0..N).filter(|u| s.contains(Token(*u))).collect();
            assert_eq!(hits, [t], "token {t}");
        }
        let mut s = TokenSet::default();
        let some = [0, 63, 64, 65, 127, 128, 200, 299];
        for t in some {
            s.insert(Token(t));
        }
        let hits: Vec<usize> = (0..N).filter(|u| s.contains(Token(*u))).collect();
        assert_eq!(hits, some);
        s.clear();
        assert!(s.is_empty() && !s.contains(Token(64)));
        s.set_every();
        assert!(!s.is_empty() && s.contains(Token(N * 10)));
    }

    #[test]
    fn vehicle_tokens_are_distinct_from_each_other_and_the_services() {
        let (params, sim) = (6, 11);
        let mut seen = std::collections::HashSet::new();
        let services = [WAKE, RESET, STEP]
            .into_iter()
            .chain((0..params).map(param_token))
            .chain((0..sim).map(|i| sim_token(params, i)))
            .chain((0..ACTION_SERVICES).map(|i| action_token(params, sim, i)));
        let vehicles = (0..100).flat_map(|v| {
            let (c, r) = vehicle_tokens(params, sim, v);
            [c, r]
        });
        for t in services.chain(vehicles) {
            assert!(seen.insert(t), "{t:?} twice");
        }
    }

    #[test]
    fn a_pass_takes_what_fired_what_was_left_and_everything_on_a_sweep() {
        let mut r = Readiness::new();
        assert!(r.due(Token(1000)), "the first pass takes from every reader");
        r.more(Token(70), true);
        r.more(Token(71), false);
        r.wakes = 1;
        r.next([Token(130)].into_iter(), false);
        let due: Vec<usize> = (0..200).filter(|t| r.due(Token(*t))).collect();
        assert_eq!(due, [70, 130]);
        // Nothing left over: only what fired.
        r.wakes = 2;
        r.next([Token(5)].into_iter(), false);
        let due: Vec<usize> = (0..200).filter(|t| r.due(Token(*t))).collect();
        assert_eq!(due, [5]);
        // A timeout, or a sweep: everything.
        r.wakes = 3;
        r.next(std::iter::empty(), true);
        assert!(r.due(Token(199)));
        r.wakes = SWEEP_EVERY;
        r.next([Token(5)].into_iter(), false);
        assert!(r.due(Token(199)));
    }
}
