//! Walks the valid and invalid config and scenario files: every valid one loads, every invalid
//! one fails with a message containing its `# expect:` line (which names the key).

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::path::{Path, PathBuf};

use quadsim::config::Config;
use quadsim::files::FromFile;
use quadsim::scenario::Scenario;

fn yaml_files(dirs: &[&str]) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files: Vec<PathBuf> = dirs
        .iter()
        .flat_map(|d| std::fs::read_dir(root.join(d)).unwrap_or_else(|e| panic!("{d}: {e}")))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no files in {dirs:?}");
    files
}

fn expectation(path: &Path) -> String {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .next()
        .and_then(|l| l.strip_prefix("# expect: "))
        .unwrap_or_else(|| panic!("{}: first line must be `# expect: ...`", path.display()))
        .to_string()
}

fn check_invalid(dir: &str, load: impl Fn(&Path) -> Result<(), String>) {
    for f in yaml_files(&[dir]) {
        let want = expectation(&f);
        match load(&f) {
            Ok(()) => panic!("{} loaded but should fail with `{want}`", f.display()),
            Err(e) => assert!(
                e.contains(&want),
                "{}: error does not contain `{want}`:\n{e}",
                f.display()
            ),
        }
    }
}

#[test]
fn valid_configs_load() {
    for f in yaml_files(&["tests/data/config/valid", "config"]) {
        Config::from_file(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
}

#[test]
fn invalid_configs_fail_naming_the_key() {
    check_invalid("tests/data/config/invalid", |p| {
        Config::from_file(p).map(|_| ()).map_err(|e| e.to_string())
    });
}

#[test]
fn valid_scenarios_load() {
    for f in yaml_files(&["tests/data/scenario/valid", "config/scenarios"]) {
        Scenario::from_file(&f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
    }
}

#[test]
fn invalid_scenarios_fail_naming_the_key() {
    check_invalid("tests/data/scenario/invalid", |p| {
        Scenario::from_file(p)
            .map(|_| ())
            .map_err(|e| e.to_string())
    });
}
