//! No function longer than [`MAX_FN_LINES`] lines and no struct with more than
//! [`MAX_STRUCT_FIELDS`] fields in the library's and the core's sources (`src/`, `crates/*/src/`;
//! not vendor/, fuzz/ or target/). A function's length runs from its `fn` line to its closing
//! brace; a struct's fields are those of its braces (tuple structs are not counted). The sources
//! are read with comments and string and char literals blanked out, then braces are counted: no
//! parser, so an offender is found by the same rule a reader applies.

#![allow(clippy::unwrap_used)] // a test (or bench) helper may unwrap

use std::path::{Path, PathBuf};

#[path = "common/rust_files.rs"]
mod rust_files;
use rust_files::rust_files;

const MAX_FN_LINES: usize = 100;
const MAX_STRUCT_FIELDS: usize = 20;

/// Known offenders, (path from the repository's root, function or struct name): none since the
/// redesign of issue 21 (one input stream, the DDS edge in parts). The list may only shrink: an
/// entry that no longer exceeds its limit fails the test.
const KNOWN: &[(&str, &str)] = &[];

/// What a source holds that is over a limit.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Offender {
    /// 1-based line of the `fn` or `struct` keyword.
    line: usize,
    /// The function's or struct's name.
    name: String,
    /// `fn` or `struct`.
    kind: &'static str,
    /// Lines (a function) or fields (a struct).
    size: usize,
}

/// `text` with comments removed and string and char literals emptied (`""`, `' '`), line breaks
/// kept, so that line numbers are the source's and every brace left is code.
fn strip(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    let ident = |ch: char| ch.is_alphanumeric() || ch == '_';
    // Keeps the line breaks of the skipped `c[from..to]`.
    let breaks = |out: &mut String, from: usize, to: usize| {
        out.extend(c[from..to.min(c.len())].iter().filter(|&&ch| ch == '\n'));
    };
    while i < c.len() {
        let at = |k: usize| c.get(i + k).copied().unwrap_or('\0');
        let word_start = i == 0 || !ident(c[i - 1]);
        if at(0) == '/' && at(1) == '/' {
            while i < c.len() && c[i] != '\n' {
                i += 1;
            }
        } else if at(0) == '/' && at(1) == '*' {
            // Block comments nest.
            let (start, mut depth) = (i, 0usize);
            while i < c.len() {
                if c[i] == '/' && c.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if c[i] == '*' && c.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            breaks(&mut out, start, i);
        } else if let Some((p, hashes)) = raw_string_at(&c, i).filter(|_| word_start) {
            // A raw string: r"…", r#"…"#, br"…".
            let start = i;
            i += p + hashes + 1;
            while i < c.len() {
                let closes = c[i + 1..]
                    .iter()
                    .take(hashes)
                    .filter(|&&h| h == '#')
                    .count();
                if c[i] == '"' && closes == hashes {
                    i += 1 + hashes;
                    break;
                }
                i += 1;
            }
            out.push_str("\"\"");
            breaks(&mut out, start, i);
        } else if at(0) == '"' || (word_start && at(0) == 'b' && at(1) == '"') {
            let start = i;
            i += if at(0) == 'b' { 2 } else { 1 };
            while i < c.len() && c[i] != '"' {
                i += if c[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
            breaks(&mut out, start, i);
        } else if at(0) == '\'' && (at(1) == '\\' || at(2) == '\'') {
            // A char literal ('x', '\n', '\u{7f}', '{'); a lifetime ('a) is left as it is.
            i += 2;
            while i < c.len() && c[i] != '\'' {
                i += 1;
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(c[i]);
            i += 1;
        }
    }
    out
}

/// At `c[i]`, the start of a raw string (`r"`, `r#"`, `br"`): its prefix's length and its
/// number of `#`.
fn raw_string_at(c: &[char], i: usize) -> Option<(usize, usize)> {
    let p = match (c.get(i), c.get(i + 1)) {
        (Some('r'), _) => 1,
        (Some('b'), Some('r')) => 2,
        _ => return None,
    };
    let hashes = c.iter().skip(i + p).take_while(|&&ch| ch == '#').count();
    (c.get(i + p + hashes) == Some(&'"')).then_some((p, hashes))
}

/// The name an item line declares with `keyword` (`fn`, `struct`), after its qualifiers.
fn declares<'a>(code: &'a str, keyword: &str) -> Option<&'a str> {
    let mut rest = code.trim_start();
    loop {
        if let Some(r) = rest.strip_prefix("pub(") {
            rest = r.split_once(')')?.1.trim_start();
            continue;
        }
        let (word, r) = rest.split_once(char::is_whitespace)?;
        match word {
            "pub" | "const" | "async" | "unsafe" | "default" | "extern" => {
                rest = r.trim_start();
                // `extern "C"`: the ABI's literal is blanked to "".
                rest = rest.strip_prefix("\"\"").unwrap_or(rest).trim_start();
            }
            w if w == keyword => {
                let r = r.trim_start();
                let end = r
                    .find(|ch: char| !(ch.is_alphanumeric() || ch == '_'))
                    .unwrap_or(r.len());
                return (end > 0).then(|| &r[..end]);
            }
            _ => return None,
        }
    }
}

/// Where the item starting on line `from` opens its body: the line and the byte of its first
/// `{`, or `None` if a `;` (a declaration, a unit struct) or, with `paren_ends`, a `(` outside
/// the generics (a tuple struct) comes first.
fn body_start(lines: &[&str], from: usize, paren_ends: bool) -> Option<(usize, usize)> {
    // Generics may hold parentheses (`F: Fn(u8)`): only one outside them starts a tuple struct.
    let mut angles = 0i64;
    for (l, line) in lines.iter().enumerate().skip(from) {
        let mut prev = ' ';
        for (b, ch) in line.char_indices() {
            match ch {
                '{' => return Some((l, b)),
                ';' => return None,
                '<' => angles += 1,
                '>' if prev != '-' => angles -= 1,
                '(' if paren_ends && angles == 0 => return None,
                _ => {}
            }
            prev = ch;
        }
    }
    None
}

/// The line of the brace closing the one at (`line`, `byte`).
fn body_end(lines: &[&str], line: usize, byte: usize) -> usize {
    let mut depth = 0i64;
    for (l, text) in lines.iter().enumerate().skip(line) {
        let from = if l == line { byte } else { 0 };
        for ch in text[from..].chars() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        return l;
                    }
                }
                _ => {}
            }
        }
    }
    lines.len() - 1
}

/// The fields of the struct body that starts at (`line`, `byte`): the identifiers followed by a
/// single `:` at the body's own level (outside any (), [], {} or <>).
fn fields(lines: &[&str], line: usize, byte: usize) -> usize {
    let end = body_end(lines, line, byte);
    let mut body = String::new();
    for (l, text) in lines.iter().enumerate().take(end + 1).skip(line) {
        body.push_str(if l == line { &text[byte + 1..] } else { text });
        body.push('\n');
    }
    let c: Vec<char> = body.chars().collect();
    let (mut depth, mut n, mut word) = (0i64, 0, false);
    for (i, &ch) in c.iter().enumerate() {
        let prev = if i > 0 { c[i - 1] } else { ' ' };
        match ch {
            '(' | '[' | '{' | '<' => depth += 1,
            '>' if prev == '-' || prev == '=' => {}
            ')' | ']' | '}' | '>' => depth -= 1,
            ':' if depth == 0 && word && c.get(i + 1) != Some(&':') && prev != ':' => n += 1,
            _ => {}
        }
        if ch.is_alphanumeric() || ch == '_' {
            word = true;
        } else if !ch.is_whitespace() {
            word = false;
        }
    }
    n
}

/// Every function over [`MAX_FN_LINES`] and struct over [`MAX_STRUCT_FIELDS`] in `text`.
fn offenders(text: &str) -> Vec<Offender> {
    let code = strip(text);
    let lines: Vec<&str> = code.lines().collect();
    let mut out = Vec::new();
    for (l, line) in lines.iter().enumerate() {
        if let Some(name) = declares(line, "fn") {
            if let Some((bl, bb)) = body_start(&lines, l, false) {
                let size = body_end(&lines, bl, bb) - l + 1;
                if size > MAX_FN_LINES {
                    out.push(Offender {
                        line: l + 1,
                        name: name.to_string(),
                        kind: "fn",
                        size,
                    });
                }
            }
        } else if let Some(name) = declares(line, "struct") {
            if let Some((bl, bb)) = body_start(&lines, l, true) {
                let size = fields(&lines, bl, bb);
                if size > MAX_STRUCT_FIELDS {
                    out.push(Offender {
                        line: l + 1,
                        name: name.to_string(),
                        kind: "struct",
                        size,
                    });
                }
            }
        }
    }
    out
}

#[test]
fn no_function_over_100_lines_and_no_struct_over_20_fields() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut roots = vec![root.join("src")];
    let mut crates: Vec<PathBuf> = std::fs::read_dir(root.join("crates"))
        .unwrap()
        .map(|e| e.unwrap().path().join("src"))
        .filter(|p| p.is_dir())
        .collect();
    crates.sort();
    roots.extend(crates);
    let (mut failures, mut known_seen) = (Vec::new(), Vec::new());
    let mut files = 0;
    for file in roots.iter().flat_map(|r| rust_files(r)) {
        files += 1;
        let rel = file.strip_prefix(root).unwrap().display().to_string();
        for o in offenders(&std::fs::read_to_string(&file).unwrap()) {
            let what = match o.kind {
                "fn" => format!("fn {} is {} lines (max {MAX_FN_LINES})", o.name, o.size),
                _ => format!(
                    "struct {} has {} fields (max {MAX_STRUCT_FIELDS})",
                    o.name, o.size
                ),
            };
            if KNOWN.contains(&(rel.as_str(), o.name.as_str())) {
                println!("known (issue 21): {rel}:{}: {what}", o.line);
                known_seen.push((rel.clone(), o.name.clone()));
            } else {
                failures.push(format!("{rel}:{}: {what}", o.line));
            }
        }
    }
    assert!(
        files > 50,
        "found only {files} source files under {roots:?}"
    );
    for (path, name) in KNOWN {
        if !known_seen.iter().any(|(p, n)| p == path && n == name) {
            failures.push(format!(
                "{path}: {name} is in KNOWN but no longer over the limit (or gone): remove it \
                 from KNOWN in tests/code_size.rs"
            ));
        }
    }
    assert!(failures.is_empty(), "\n{}\n", failures.join("\n"));
}

#[test]
fn strip_blanks_comments_strings_and_chars_and_keeps_lines() {
    let src = "let a = \"{ // not a comment\"; // a { comment\n\
               /* a { /* nested */ block\n } */ let b = '{';\n\
               let c = r#\"raw \"{\" string\"#; let d: &'static str = \"\\\"{\";\n\
               let e = b'}'; let f = '\\u{7b}'; let g = br\"}\";";
    let s = strip(src);
    assert_eq!(s.lines().count(), src.lines().count(), "{s}");
    assert!(!s.contains('{') && !s.contains('}'), "{s}");
    assert!(s.contains("&'static str"), "lifetimes stay: {s}");
    assert!(
        !s.contains("comment") && !s.contains("nested") && !s.contains("raw"),
        "{s}"
    );
}

#[test]
fn offenders_finds_long_functions_and_wide_structs_by_name_and_line() {
    let body = "    x += 1;\n".repeat(98);
    let src = format!(
        "/// fn doc {{\nfn short() {{ let s = \"}}\"; }}\n\
         pub(crate) fn exactly_100(\n    x: &mut u8,\n) {{\n{}}}\n\
         impl T {{\n    pub async fn long<T>(x: T) -> u8\n    where\n        T: Copy,\n    {{\n{body}{body}    }}\n}}\n\
         trait U {{ fn declared(&self); }}\n\
         struct Tuple(u8, u8);\nstruct Generic<F: Fn(u8) -> u8> {{ f: F }}\n\
         pub struct Narrow<T> {{ a: T, b: Vec<(u8, u8)> }}\n\
         #[derive(Debug)]\nstruct Wide {{\n{}    f: std::collections::HashMap<u8, u8>,\n    g: fn(u8) -> u8,\n}}\n",
        "    x += 1;\n".repeat(96),
        (0..19)
            .map(|k| format!("    /// field {k}: u8\n    #[allow(dead_code)]\n    pub(crate) f{k}: u8,\n"))
            .collect::<String>(),
    );
    let got: Vec<(usize, String, &str, usize)> = offenders(&src)
        .into_iter()
        .map(|o| (o.line, o.name, o.kind, o.size))
        .collect();
    let long_at = 1 + src.lines().position(|l| l.contains("fn long")).unwrap();
    let wide_at = 1 + src.lines().position(|l| l.contains("struct Wide")).unwrap();
    assert_eq!(
        got,
        vec![
            (long_at, "long".to_string(), "fn", 201),
            (wide_at, "Wide".to_string(), "struct", 21),
        ],
        "{src}"
    );
    // exactly_100 is 100 lines: its `fn` line, `x`, `) {`, 96 body lines and `}`.
    let at = src
        .lines()
        .position(|l| l.contains("fn exactly_100"))
        .unwrap();
    let close = at + src.lines().skip(at).position(|l| l == "}").unwrap();
    assert_eq!(close - at + 1, 100);
}
