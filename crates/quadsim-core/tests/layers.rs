//! The core's layer rule, checked on its own sources: quadsim-core does no I/O, reads no clock,
//! starts no thread and speaks no DDS. No `.rs` file under `src/` may use ros2-client, mcap,
//! clap, tokio, libc or anyhow, or `std::{fs, time, thread, net, process}`, and `Cargo.toml` may
//! not name those crates. Comments are not code: they may mention them.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Crates the core must not use (as written in Rust code and in a manifest).
const CRATES: &[&str] = &["ros2_client", "mcap", "clap", "tokio", "libc", "anyhow"];
/// `std` modules the core must not use.
const STD: &[&str] = &["fs", "time", "thread", "net", "process"];

/// One token of Rust code and the line it is on. Identifiers, `::`, and single punctuation.
struct Token<'a> {
    text: &'a str,
    line: usize,
}

/// Tokens of `src`, `//` comments (doc comments too) left out. Strings are not special: a
/// string that looks like a forbidden path is reported too (the safe side).
fn tokens(src: &str) -> Vec<Token<'_>> {
    let mut out = Vec::new();
    for (n, line) in src.lines().enumerate() {
        let code = line.find("//").map_or(line, |i| &line[..i]);
        let mut rest = code;
        while let Some(c) = rest.chars().next() {
            let len = if c.is_alphanumeric() || c == '_' {
                rest.find(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .unwrap_or(rest.len())
            } else if rest.starts_with("::") {
                2
            } else {
                c.len_utf8()
            };
            if !c.is_whitespace() {
                out.push(Token {
                    text: &rest[..len],
                    line: n + 1,
                });
            }
            rest = &rest[len..];
        }
    }
    out
}

/// The forbidden uses in one Rust source: (line, what).
fn rust_violations(src: &str) -> Vec<(usize, String)> {
    let t = tokens(src);
    let at = |i: usize| t.get(i).map_or("", |t| t.text);
    let mut found = Vec::new();
    for (i, tok) in t.iter().enumerate() {
        // A crate as a path root (`mcap::Writer`, `::mcap::x`), a macro (`anyhow!`), an import
        // (`use clap;`, `use {libc, ..}` is caught by `libc::` or a later use) or `extern crate`.
        if CRATES.contains(&tok.text) {
            let next = at(i + 1);
            let prev = if i > 0 { at(i - 1) } else { "" };
            if next == "::" || next == "!" || prev == "use" || prev == "crate" {
                found.push((tok.line, format!("crate `{}`", tok.text)));
            }
        }
        // `std::fs...`, and `std::{fs, ...}` (nested groups too).
        if tok.text == "std" && at(i + 1) == "::" {
            if STD.contains(&at(i + 2)) {
                found.push((tok.line, format!("`std::{}`", at(i + 2))));
            } else if at(i + 2) == "{" {
                let mut depth = 0;
                for g in &t[i + 2..] {
                    match g.text {
                        "{" => depth += 1,
                        "}" => depth -= 1,
                        name if depth == 1 && STD.contains(&name) => {
                            found.push((g.line, format!("`std::{name}` (in `std::{{..}}`)")))
                        }
                        _ => {}
                    }
                    if depth == 0 {
                        break;
                    }
                }
            }
        }
    }
    found
}

/// The forbidden crates a manifest names outside its comments: (line, what).
fn manifest_violations(toml: &str) -> Vec<(usize, String)> {
    let mut found = Vec::new();
    for (n, line) in toml.lines().enumerate() {
        let code = line.find('#').map_or(line, |i| &line[..i]);
        let words = code.split(|c: char| !(c.is_alphanumeric() || c == '_' || c == '-'));
        for w in words {
            let w = w.replace('-', "_");
            if CRATES.contains(&w.as_str()) {
                found.push((n + 1, format!("crate `{w}`")));
            }
        }
    }
    found
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_core_uses_no_io_clock_thread_or_dds() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    rust_files(&root.join("src"), &mut files);
    files.sort();
    assert!(files.len() >= 10, "too few sources found: {files:?}");
    let mut report = String::new();
    for f in &files {
        let src = std::fs::read_to_string(f).unwrap();
        for (line, what) in rust_violations(&src) {
            let shown = src.lines().nth(line - 1).unwrap_or("").trim();
            let _ = writeln!(report, "{}:{line}: {what}: {shown}", f.display());
        }
    }
    let manifest = root.join("Cargo.toml");
    let toml = std::fs::read_to_string(&manifest).unwrap();
    for (line, what) in manifest_violations(&toml) {
        let shown = toml.lines().nth(line - 1).unwrap_or("").trim();
        let _ = writeln!(report, "{}:{line}: {what}: {shown}", manifest.display());
    }
    assert!(
        report.is_empty(),
        "quadsim-core must not do I/O, read a clock, start threads or speak DDS \
         (that belongs to the quadsim crate):\n{report}"
    );
}

#[test]
fn the_checker_finds_what_it_must_and_only_that() {
    let bad = "use std::fs;\nfn f() { let _ = std::time::Instant::now(); }\n\
               use std::{io, thread::spawn};\nuse std::{\n    collections::HashMap,\n    net,\n};\n\
               extern crate libc;\nfn g() -> anyhow::Result<()> { anyhow!(\"x\") }\n\
               use ::mcap::Writer;\nuse clap;\n";
    let lines: Vec<usize> = rust_violations(bad).iter().map(|v| v.0).collect();
    assert_eq!(
        lines,
        [1, 2, 3, 6, 8, 9, 9, 10, 11],
        "{:?}",
        rust_violations(bad)
    );
    let fine = "//! Recordings are mcap files; std::fs is the quadsim crate's.\n\
                use std::fmt; // not std::time\nuse std::{collections::BTreeMap, mem};\n\
                const NAME: &str = \"quadsim_x.mcap\";\nfn timeout() {}\n";
    assert!(
        rust_violations(fine).is_empty(),
        "{:?}",
        rust_violations(fine)
    );
    let toml = "# no ros2-client here\n[dependencies]\nserde = \"1\"\nros2-client = \"0.12\"\n\
                x = { package = \"mcap\" }\n";
    let lines: Vec<usize> = manifest_violations(toml).iter().map(|v| v.0).collect();
    assert_eq!(lines, [4, 5]);
}
