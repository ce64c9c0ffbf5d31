//! The streaming reader (`quadsim::record::Recording`, what `quadsim replay` reads through) on
//! arbitrary bytes: open (header, footer, summary by seeking), channels, metadata, attachments
//! and every message in log-time order. Nothing may panic, hang or allocate beyond what the
//! input holds.
#![no_main]

use libfuzzer_sys::fuzz_target;
use quadsim::record::Recording;
use std::io::Cursor;

fuzz_target!(|data: &[u8]| {
    if let Ok(mut rec) = Recording::open(Cursor::new(data)) {
        let _ = rec.channels();
        let _ = rec.metadata();
        let _ = rec.attachments();
        if let Ok(messages) = rec.messages() {
            for m in messages {
                let _ = m.map(|m| m.data.len());
            }
        }
    }
});
