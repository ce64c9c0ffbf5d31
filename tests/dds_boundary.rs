//! ros2-client and RustDDS are named only under `src/dds/`: every other source file of the crate
//! reaches DDS through the `dds` module (the node's thread, `dds::publisher` for replay), so a
//! change of DDS stack touches one directory. Comments may name them; code (strings included)
//! may not.

#![allow(clippy::unwrap_used)] // a test helper may unwrap

use std::path::Path;

#[path = "common/rust_files.rs"]
mod rust_files;
use rust_files::rust_files;

/// The names that only `src/dds/` may use.
const DDS_CRATES: [&str; 3] = ["ros2_client", "rustdds", "ros2-client"];

/// `text` without its comments (`//` to the end of a line, `/* ... */`), as far as a line scan
/// tells them apart: a `//` inside a string literal cuts the rest of its line too, which can
/// only hide a name, never invent one.
fn code_of(text: &str) -> String {
    let mut out = String::new();
    let mut rest = text;
    while let Some(i) = rest.find("/*") {
        out.push_str(&rest[..i]);
        rest = rest[i + 2..]
            .split_once("*/")
            .map_or("", |(_, after)| after);
    }
    out.push_str(rest);
    out.lines()
        .map(|l| l.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// The files outside `src/dds/` whose code names a DDS crate, each with the first line that does.
fn offenders(src: &Path) -> Vec<String> {
    let dds = src.join("dds");
    let mut found = Vec::new();
    for f in rust_files(src) {
        if f.starts_with(&dds) {
            continue;
        }
        let code = code_of(&std::fs::read_to_string(&f).unwrap());
        let hit = code
            .lines()
            .enumerate()
            .find(|(_, l)| DDS_CRATES.iter().any(|c| l.contains(c)));
        if let Some((n, line)) = hit {
            found.push(format!("{}:{}: {}", f.display(), n + 1, line.trim()));
        }
    }
    found
}

#[test]
fn ros2_client_and_rustdds_are_named_only_under_src_dds() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let found = offenders(&src);
    assert!(
        found.is_empty(),
        "ros2-client or RustDDS named outside src/dds/ (go through crate::dds):\n{}",
        found.join("\n")
    );
}

#[test]
fn the_scan_sees_code_and_skips_comments() {
    let dir = std::env::temp_dir().join(format!("quadsim-dds-boundary-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("dds")).unwrap();
    std::fs::create_dir_all(dir.join("logtools")).unwrap();
    let write = |p: &str, text: &str| std::fs::write(dir.join(p), text).unwrap();
    write("dds/node.rs", "use ros2_client::Node;\n");
    write(
        "ok.rs",
        "//! Talks to ros2_client through dds.\n/* rustdds */ fn f() {} // rustdds\n",
    );
    write("logtools/bad.rs", "fn f() {}\nuse ros2_client::Context;\n");
    write("bad_string.rs", "const F: &str = \"rustdds::x=error\";\n");
    let found = offenders(&dir);
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(found.len(), 2, "{found:?}");
    assert!(found[0].contains("bad_string.rs:1:"), "{found:?}");
    assert!(
        found[1].contains("bad.rs:2: use ros2_client::Context;"),
        "{found:?}"
    );
}
