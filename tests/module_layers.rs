//! The library's modules depend on one another in one direction only: every `crate::<module>`
//! path in a module's sources (comments left out) is an edge, and the graph has no cycle. The
//! edges the layering forbids (an edge that imports a driver, the formats importing their I/O)
//! are named, so a change that adds one fails here with the file that did it.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

#[path = "common/rust_files.rs"]
mod rust_files;
use rust_files::rust_files;

/// The library's top modules (src/<m>.rs or src/<m>/), not the binary's files.
const MODULES: [&str; 10] = [
    "dds", "files", "keystore", "live", "logtools", "os", "record", "ros", "runtime", "sink",
];

fn sources(m: &str) -> Vec<PathBuf> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let file = src.join(format!("{m}.rs"));
    if file.exists() {
        return vec![file];
    }
    rust_files(&src.join(m))
}

/// module → (module it names → a file that names it).
fn graph() -> BTreeMap<&'static str, BTreeMap<&'static str, String>> {
    let mut g = BTreeMap::new();
    for m in MODULES {
        let mut edges = BTreeMap::new();
        for f in sources(m) {
            let text = std::fs::read_to_string(&f).unwrap();
            for line in text.lines() {
                let code = line.split("//").next().unwrap_or("");
                for n in MODULES {
                    if n != m && code.contains(&format!("crate::{n}")) {
                        edges.entry(n).or_insert_with(|| f.display().to_string());
                    }
                }
            }
        }
        g.insert(m, edges);
    }
    g
}

#[test]
fn the_modules_have_no_cycle() {
    let g = graph();
    // Depth-first search for a back edge.
    fn visit<'a>(
        m: &'a str,
        g: &BTreeMap<&'a str, BTreeMap<&'a str, String>>,
        path: &mut Vec<&'a str>,
        done: &mut BTreeSet<&'a str>,
    ) {
        if done.contains(m) {
            return;
        }
        if let Some(i) = path.iter().position(|p| *p == m) {
            panic!("a cycle: {} -> {m}", path[i..].join(" -> "));
        }
        path.push(m);
        for n in g[m].keys() {
            visit(n, g, path, done);
        }
        path.pop();
        done.insert(m);
    }
    let mut done = BTreeSet::new();
    for m in MODULES {
        visit(m, &g, &mut Vec::new(), &mut done);
    }
}

#[test]
fn edges_point_down_the_layers() {
    let g = graph();
    let forbidden = [
        (
            "ros",
            ["dds", "record", "runtime", "logtools", "live", "sink"].as_slice(),
        ),
        ("dds", &["record", "runtime", "logtools", "live"]),
        ("record", &["dds", "runtime", "logtools", "live"]),
        ("live", &["dds", "record", "runtime", "logtools"]),
        // The frame and the Sink trait sit below the drivers and the edges that implement it.
        ("sink", &["dds", "record", "live", "runtime", "logtools"]),
        ("runtime", &["logtools"]),
        (
            "keystore",
            &["record", "live", "runtime", "logtools", "sink"],
        ),
        (
            "os",
            &["dds", "files", "logtools", "record", "ros", "runtime"],
        ),
        ("files", &["dds", "logtools", "record", "runtime"]),
    ];
    for (m, not) in forbidden {
        for n in not {
            assert!(
                !g[m].contains_key(n),
                "{m} must not use {n}: {} does",
                g[m][n]
            );
        }
    }
}
