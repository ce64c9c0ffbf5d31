//! Scenario files (`quadsim sim --scenario FILE`): strict parsing and validation. Nothing may
//! panic, and what validates keeps the promises `Scenario` documents.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadsim::scenario::Scenario;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(s) = Scenario::from_yaml(text) else {
        return;
    };
    assert!(s.duration.nanos() > 0);
    for w in s.commands.windows(2) {
        assert!(w[0].t < w[1].t, "times must increase: {w:?}");
    }
    for c in &s.commands {
        assert!(c.t <= s.duration && c.command.u.iter().all(|x| x.is_finite()));
    }
    let q = s.initial.q;
    assert!((q.norm() - 1.0).abs() < 1e-9, "{q:?}");
});
