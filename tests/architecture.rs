//! The library's parts and their allowed imports (docs/ARCHITECTURE.md): a part imports only
//! the parts below it, and no function in `src/` grows past a screenful.

use std::fs;
use std::path::{Path, PathBuf};

/// The parts, lowest first, as `src/lib.rs` lists them.
const PARTS: [&str; 9] = [
    "geometry",
    "mesh",
    "field",
    "orient",
    "views",
    "dataset",
    "run",
    "distributed",
    "inspect",
];

/// The longest function body allowed in `src/`, in lines.
const MAX_FUNCTION_LINES: usize = 150;

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

/// Every `crate::NAME` a file mentions.
fn crate_paths(text: &str) -> Vec<&str> {
    text.match_indices("crate::")
        .map(|(i, m)| {
            let rest = &text[i + m.len()..];
            let end = rest
                .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                .unwrap_or(rest.len());
            &rest[..end]
        })
        .collect()
}

#[test]
fn lib_lists_the_parts_in_order() {
    let lib = fs::read_to_string(src().join("lib.rs")).unwrap();
    let mods: Vec<&str> = lib
        .lines()
        .filter_map(|l| l.strip_prefix("pub mod "))
        .map(|l| l.trim_end_matches(';'))
        .collect();
    assert_eq!(
        mods, PARTS,
        "src/lib.rs must list exactly the parts, lowest first"
    );
    for part in PARTS {
        let m = src().join(part).join("mod.rs");
        let text = fs::read_to_string(&m).unwrap_or_else(|e| panic!("{}: {e}", m.display()));
        assert!(
            text.starts_with("//! "),
            "{} must open with what the part owns",
            m.display()
        );
    }
}

#[test]
fn lower_parts_never_import_higher_ones() {
    let mut files = Vec::new();
    for part in PARTS {
        rust_files(&src().join(part), &mut files);
    }
    let mut bad = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(src()).unwrap();
        let own = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_str()
            .unwrap();
        let level = PARTS.iter().position(|p| *p == own).unwrap();
        let text = fs::read_to_string(f).unwrap();
        for name in crate_paths(&text) {
            match PARTS.iter().position(|p| *p == name) {
                Some(l) if l > level => bad.push(format!("{}: crate::{name}", rel.display())),
                Some(_) => {}
                None => bad.push(format!("{}: crate::{name} is not a part", rel.display())),
            }
        }
    }
    assert!(
        bad.is_empty(),
        "imports against the part order:\n{}",
        bad.join("\n")
    );
}

/// Lengths of the `fn` items of a file: from the line of `fn` to its closing brace at the
/// same indentation.
fn function_lengths(text: &str) -> Vec<(usize, usize, String)> {
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let is_fn = [
            "fn ",
            "pub fn ",
            "pub(crate) fn ",
            "pub(super) fn ",
            "const fn ",
        ]
        .iter()
        .any(|p| t.starts_with(p));
        if !is_fn || t.ends_with(';') {
            continue;
        }
        let indent = l.len() - t.len();
        let close = format!("{}}}", " ".repeat(indent));
        if let Some(n) = lines[i..].iter().position(|x| *x == close) {
            out.push((i + 1, n + 1, t.to_string()));
        }
    }
    out
}

#[test]
fn no_function_in_src_is_longer_than_a_screenful() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut long = Vec::new();
    for f in &files {
        let text = fs::read_to_string(f).unwrap();
        for (line, len, head) in function_lengths(&text) {
            if len > MAX_FUNCTION_LINES {
                long.push(format!("{}:{line}: {len} lines: {head}", f.display()));
            }
        }
    }
    assert!(
        long.is_empty(),
        "functions over {MAX_FUNCTION_LINES} lines:\n{}",
        long.join("\n")
    );
}

#[test]
fn the_function_measure_sees_a_long_function() {
    let body = "    let x = 1;\n".repeat(MAX_FUNCTION_LINES + 1);
    let text = format!("pub fn long() {{\n{body}}}\nfn short() {{\n}}\n");
    let lens = function_lengths(&text);
    assert_eq!(lens.len(), 2);
    assert_eq!(lens[0].1, MAX_FUNCTION_LINES + 3);
    assert_eq!(lens[1].1, 2);
}
