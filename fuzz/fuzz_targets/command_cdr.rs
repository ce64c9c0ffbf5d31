//! `quadsim_msgs/msg/Command` as it arrives: CDR bytes (encapsulation header, then the body)
//! decoded into the message mirror and, when that works, checked the way the node checks it
//! (`Command::from_wire` with the default `command.limits`). Nothing may panic; a decoded
//! command re-encodes to bytes that decode to the same command.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadsim::command::{Command, CommandLimits};
use quadsim::ros::msgs::{self, from_cdr, to_cdr};

fuzz_target!(|data: &[u8]| {
    let Ok(m) = from_cdr::<msgs::Command>(data) else {
        return;
    };
    let limits = CommandLimits::default();
    if let Ok(c) = Command::from_wire(m.mode, m.u, &limits) {
        assert!(c.u.iter().all(|x| x.is_finite()), "accepted {c:?}");
        assert_eq!(c.mode.wire(), m.mode);
    }
    let mut once = Vec::new();
    to_cdr(&m, &mut once);
    let again: msgs::Command = from_cdr(&once).expect("a re-encoded command decodes");
    let mut twice = Vec::new();
    to_cdr(&again, &mut twice);
    assert_eq!(once, twice);
});
