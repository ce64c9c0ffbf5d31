//! Inputs that the fuzz targets (`fuzz/`, run by `fuzz/run`) found to crash, hang or exhaust
//! memory, fed to the same code as their target so that plain `cargo test` keeps them fixed.
//! Each input lives in tests/data/fuzz/<target>/<name> and has a test named after what it broke;
//! `every_committed_input_runs_clean` also runs every file there through its target's code.

use std::path::{Path, PathBuf};

use quadsim::logtools::info::LogInfo;
use quadsim::logtools::resim::{resim, ResimError};
use quadsim::record::Recording;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/fuzz")
}

fn input(target: &str, name: &str) -> Vec<u8> {
    let path = dir().join(target).join(name);
    std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// What the fuzz target `target` does with an input (fuzz/fuzz_targets/<target>.rs).
fn run_target(target: &str, data: &[u8]) {
    match target {
        "mcap_info" => {
            if let Ok(info) = LogInfo::read(data) {
                let _ = info.to_string();
            }
        }
        "mcap_resim" => {
            let _ = resim(data);
        }
        "mcap_stream" => {
            if let Ok(mut rec) = Recording::open(std::io::Cursor::new(data)) {
                let _ = rec.channels();
                let _ = rec.metadata();
                let _ = rec.attachments();
                if let Ok(messages) = rec.messages() {
                    messages.for_each(drop);
                }
            }
        }
        other => panic!("tests/data/fuzz/{other}: add that target's harness to run_target"),
    }
}

#[test]
fn every_committed_input_runs_clean() {
    let mut n = 0;
    for target in std::fs::read_dir(dir()).unwrap() {
        let target = target.unwrap();
        let name = target.file_name().into_string().unwrap();
        for f in std::fs::read_dir(target.path()).unwrap() {
            let f = f.unwrap().path();
            let data = std::fs::read(&f).unwrap();
            if name.starts_with("mcap_") {
                // An MCAP input goes through every MCAP reader.
                run_target("mcap_info", &data);
                run_target("mcap_resim", &data);
                run_target("mcap_stream", &data);
            } else {
                run_target(&name, &data);
            }
            n += 1;
        }
    }
    assert!(n > 0);
}

#[test]
fn info_rejects_record_with_length_u64_max() {
    // Magic, then a header record whose length field is 2⁶⁴ − 1: mcap's reader computed
    // 9 + length, which wrapped (a slice-index panic in release, an overflow panic in debug).
    let data = input("mcap_info", "record_length_u64_max");
    let e = LogInfo::read(&data).unwrap_err().to_string();
    assert!(
        e.contains("not an MCAP recording") && e.contains("length exceeds limit"),
        "{e}"
    );
    let e = resim(&data).unwrap_err().to_string();
    assert!(e.contains("length exceeds limit"), "{e}");
}

#[test]
fn info_reports_zstd_chunk_record_of_2_pow_40_bytes_as_damage() {
    // A zstd chunk whose first record claims 2⁴⁰ bytes: the reader reserved (and zero-filled)
    // that much before decompressing, and aborted: "memory allocation of 1099511627785 bytes
    // failed". Now the record is too long for the limit, and info says where reading stopped.
    let data = input("mcap_resim", "zstd_chunk_record_length_2_pow_40");
    let info = LogInfo::read(&data).unwrap();
    let why = info.damaged.expect("damaged");
    assert!(
        why.contains("opcode 03") && why.contains("1099511627776"),
        "{why}"
    );
}

#[test]
fn resim_rejects_zstd_chunk_record_of_2_pow_40_bytes() {
    let data = input("mcap_resim", "zstd_chunk_record_length_2_pow_40");
    match resim(&data) {
        Err(ResimError::NotQuadsim(why)) => {
            assert!(
                why.contains("before the damage") && why.contains("opcode 03"),
                "{why}"
            )
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn info_rejects_plain_chunk_record_past_compressed_size() {
    // 66 bytes: magic, then an uncompressed chunk claiming 7195 bytes whose record runs past the
    // chunk's compressed_size: mcap's flattener streamed the chunk, took the record from the
    // bytes after it and underflowed its count of bytes left ("attempt to subtract with
    // overflow"). Now a chunk is read whole or not at all, and this one is longer than the file.
    // (record::reader's unit tests hold the variant that fits in its file.)
    let data = input("mcap_info", "plain_chunk_record_past_compressed_size");
    let e = LogInfo::read(&data).unwrap_err().to_string();
    assert_eq!(
        e,
        "not an MCAP recording: record with opcode 06 length exceeds limit: `7195`"
    );
    let e = resim(&data).unwrap_err().to_string();
    assert!(e.contains("opcode 06 length exceeds limit"), "{e}");
}

#[test]
fn info_rejects_attachment_without_room_for_its_crc() {
    // 49 bytes: magic, then an attachment record of 32 bytes whose header fills them all:
    // mcap's parse_record sliced body[32..28] for the data before the CRC and panicked ("slice
    // index starts at 32 but ends at 28").
    let data = input("mcap_info", "attachment_without_room_for_crc");
    let e = LogInfo::read(&data).unwrap_err().to_string();
    assert!(
        e.starts_with("not an MCAP recording: record with opcode 09: the length field at")
            && e.ends_with("past the end of the record (32 bytes)"),
        "{e}"
    );
    assert!(resim(&data).is_err());
}

#[test]
fn info_rejects_header_string_length_of_2_7_gb() {
    // 42 bytes: magic, then a header record whose library string says 0xa2a20072 bytes. mcap's
    // parsing (binrw) reserved that much before reading it: 2.7 GB, which ASan's malloc limit
    // caught (`fuzz/run --sanitizer address`; without ASan the untouched reservation went
    // unnoticed). Now the length is checked against the record first.
    let data = input("mcap_resim", "header_string_length_2_7_gb");
    let e = LogInfo::read(&data).unwrap_err().to_string();
    assert!(
        e.contains("says 2728525938 bytes, past the end of the record (25 bytes)"),
        "{e}"
    );
    let e = resim(&data).unwrap_err().to_string();
    assert!(e.contains("says 2728525938 bytes"), "{e}");
}

#[test]
fn stream_reads_a_chunk_record_in_the_summary_section_without_underflow() {
    // mcap_stream: a summary section holding an uncompressed chunk whose record runs past its
    // compressed_size; read by mcap's own chunk handling, its count of bytes left underflowed
    // (a panic where overflow checks are on). The summary reader now takes chunks whole.
    let data = input("mcap_stream", "chunk_record_in_summary_section");
    run_target("mcap_stream", &data);
}
