//! `quadsim resim FILE` on arbitrary bytes: an error or a report, never a panic, a hang or a
//! runaway allocation.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadsim::logtools::resim::resim;

fuzz_target!(|data: &[u8]| {
    let _ = resim(data);
});
