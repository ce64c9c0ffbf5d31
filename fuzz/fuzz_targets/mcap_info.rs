//! `quadsim info FILE` on arbitrary bytes: read and print. Nothing may panic, hang or allocate
//! beyond what the input holds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadsim::logtools::info::LogInfo;

fuzz_target!(|data: &[u8]| {
    if let Ok(info) = LogInfo::read(data) {
        let _ = info.to_string();
    }
});
