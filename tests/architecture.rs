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

/// A module's path from `src/`: `dataset/write/mod.rs` is `dataset::write`, `run/driver.rs`
/// is `run::driver`.
fn module_of(rel: &Path) -> Vec<String> {
    let mut m: Vec<String> = rel
        .with_extension("")
        .components()
        .map(|c| c.as_os_str().to_string_lossy().into_owned())
        .collect();
    if m.last().is_some_and(|l| l == "mod") {
        m.pop();
    }
    m
}

/// The paths a Rust file names: every `crate::a::b` and `super::a` (with `use` groups
/// `{..}` expanded), as absolute module paths.
fn rust_references(text: &str, own: &[String]) -> Vec<Vec<String>> {
    let code: String = text
        .lines()
        .filter(|l| {
            let t = l.trim_start();
            !(t.starts_with("//") || t.starts_with("#[doc"))
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut out = Vec::new();
    for root in ["crate::", "super::"] {
        for (i, _) in code.match_indices(root) {
            let before = code[..i].chars().last();
            if before.is_some_and(|c| c.is_ascii_alphanumeric() || c == '_' || c == ':') {
                continue;
            }
            let base: Vec<String> = if root == "crate::" {
                Vec::new()
            } else {
                // `super` of `a/b.rs` is `a`; of `a/b/mod.rs` (module a::b) it is `a` too.
                own[..own.len().saturating_sub(1)].to_vec()
            };
            for tail in expand(&code[i + root.len()..]) {
                let mut p = base.clone();
                p.extend(tail.into_iter().filter(|s| s != "self"));
                out.push(p);
            }
        }
    }
    out
}

/// The paths of one path expression at the start of `s`: `a::b::C` or `a::{b, c::D}`.
fn expand(s: &str) -> Vec<Vec<String>> {
    let mut words = Vec::new();
    let mut rest = s;
    loop {
        let end = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .unwrap_or(rest.len());
        if end == 0 {
            break;
        }
        words.push(rest[..end].to_string());
        rest = &rest[end..];
        if let Some(r) = rest.strip_prefix("::") {
            rest = r;
            if rest.starts_with('{') {
                let mut depth = 0;
                let mut close = rest.len();
                for (k, c) in rest.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                close = k;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                let inner = &rest[1..close];
                let mut items = Vec::new();
                let (mut depth, mut start) = (0, 0);
                for (k, c) in inner.char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => depth -= 1,
                        ',' if depth == 0 => {
                            items.push(&inner[start..k]);
                            start = k + 1;
                        }
                        _ => {}
                    }
                }
                items.push(&inner[start..]);
                let mut out = Vec::new();
                for item in items.iter().map(|x| x.trim()).filter(|x| !x.is_empty()) {
                    for tail in expand(item) {
                        let mut p = words.clone();
                        p.extend(tail);
                        out.push(p);
                    }
                }
                return out;
            }
        } else {
            break;
        }
    }
    vec![words]
}

/// The import graph between the modules of one part, each edge lifted to the two sibling
/// modules under the edge's common ancestor (a module naming its own parent or children
/// adds no edge: a `mod.rs` declares and re-exports its children).
fn module_edges(
    modules: &[Vec<String>],
    refs: &[(Vec<String>, Vec<String>)],
) -> Vec<(String, String)> {
    let mut edges = Vec::new();
    for (from, path) in refs {
        // The longest known module that prefixes the path.
        let Some(to) = modules
            .iter()
            .filter(|m| m.len() <= path.len() && path[..m.len()] == m[..])
            .max_by_key(|m| m.len())
        else {
            continue;
        };
        let common = from.iter().zip(to).take_while(|(a, b)| a == b).count();
        if common == 0 || common == from.len() || common == to.len() {
            continue; // another part (checked above), or an ancestor or descendant
        }
        let a = from[..=common].join("::");
        let b = to[..=common].join("::");
        if !edges.contains(&(a.clone(), b.clone())) {
            edges.push((a, b));
        }
    }
    edges
}

/// Every cycle of a directed graph, one per strongly connected component of two or more
/// nodes, as the component's nodes sorted.
fn cycles(edges: &[(String, String)]) -> Vec<Vec<String>> {
    let mut nodes: Vec<&String> = edges.iter().flat_map(|(a, b)| [a, b]).collect();
    nodes.sort();
    nodes.dedup();
    let reach = |from: &String| {
        let mut seen = vec![from.clone()];
        let mut i = 0;
        while i < seen.len() {
            let n = seen[i].clone();
            for (a, b) in edges {
                if *a == n && !seen.contains(b) {
                    seen.push(b.clone());
                }
            }
            i += 1;
        }
        seen
    };
    let mut out: Vec<Vec<String>> = Vec::new();
    for n in &nodes {
        let from_n = reach(n);
        let mut comp: Vec<String> = from_n
            .iter()
            .filter(|m| *m != *n && reach(m).contains(n))
            .cloned()
            .collect();
        if comp.is_empty() {
            continue;
        }
        comp.push((*n).clone());
        comp.sort();
        if !out.contains(&comp) {
            out.push(comp);
        }
    }
    out
}

#[test]
fn no_circle_of_imports_within_a_part() {
    let mut files = Vec::new();
    rust_files(&src(), &mut files);
    let mut modules = Vec::new();
    let mut refs = Vec::new();
    for f in &files {
        let rel = f.strip_prefix(src()).unwrap();
        if rel.components().count() < 2 {
            continue; // lib.rs
        }
        let own = module_of(rel);
        let text = fs::read_to_string(f).unwrap();
        for r in rust_references(&text, &own) {
            refs.push((own.clone(), r));
        }
        modules.push(own);
    }
    let found = cycles(&module_edges(&modules, &refs));
    assert!(
        found.is_empty(),
        "modules that import each other, in a circle (move what they share into a lower module):\n{}",
        found
            .iter()
            .map(|c| c.join(" <-> "))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// The modules of the Python package `gen_dataset` that each module imports (`from .x`,
/// `from . import x`, `from gen_dataset.x`, `import gen_dataset.x`, at any indentation:
/// an import inside a function is still an import).
fn python_edges(dir: &Path) -> Vec<(String, String)> {
    let mut edges = Vec::new();
    for e in fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "py") {
            continue;
        }
        let own = p.file_stem().unwrap().to_string_lossy().into_owned();
        if own == "__init__" {
            continue; // the package's face: it imports what it re-exports
        }
        let text = fs::read_to_string(&p).unwrap();
        let mut type_only: Option<usize> = None; // the indent of an `if TYPE_CHECKING:`
        for line in text.lines() {
            let indent = line.len() - line.trim_start().len();
            if let Some(i) = type_only {
                if line.trim().is_empty() || indent > i {
                    continue; // annotations only: never imported at run time
                }
                type_only = None;
            }
            if line.split('#').next().unwrap().trim() == "if TYPE_CHECKING:" {
                type_only = Some(indent);
                continue;
            }
            let w: Vec<&str> = line.split_whitespace().collect();
            let targets: Vec<String> = match w.as_slice() {
                ["from", ".", "import", names @ ..] => names
                    .iter()
                    .map(|n| {
                        n.trim_matches(|c| c == ',' || c == '(' || c == ')')
                            .to_string()
                    })
                    .filter(|n| !n.is_empty() && n != "as")
                    .collect(),
                ["from", m, "import", ..] => m
                    .strip_prefix('.')
                    .or_else(|| m.strip_prefix("gen_dataset."))
                    .map(|x| x.split('.').next().unwrap().to_string())
                    .into_iter()
                    .collect(),
                ["import", m, ..] => m
                    .strip_prefix("gen_dataset.")
                    .map(|x| x.split('.').next().unwrap().to_string())
                    .into_iter()
                    .collect(),
                _ => Vec::new(),
            };
            for t in targets {
                if t != own && dir.join(format!("{t}.py")).is_file() {
                    let edge = (own.clone(), t);
                    if !edges.contains(&edge) {
                        edges.push(edge);
                    }
                }
            }
        }
    }
    edges
}

/// Python circles known and not yet removed, with why: the test fails when one is removed
/// (take it off here) as when a new one appears.
const KNOWN_PYTHON_CIRCLES: &[(&str, &str)] = &[(
    "loader <-> sample_items",
    "loader re-exports sample_items' classes lazily (a module __getattr__) for old imports; \
     sample_items builds on loader's bases. Fix: import them from gen_dataset.sample_items \
     and drop the re-export (loader.py is being changed on another branch)",
)];

#[test]
fn no_circle_of_imports_in_the_python_package() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("python/gen_dataset");
    let found: Vec<Vec<String>> = cycles(&python_edges(&dir))
        .into_iter()
        .filter(|c| {
            let name = c.join(" <-> ");
            let known = KNOWN_PYTHON_CIRCLES.iter().any(|(k, _)| *k == name);
            if known {
                eprintln!("known circle, allowed for now: {name}");
            }
            !known
        })
        .collect();
    for (k, _) in KNOWN_PYTHON_CIRCLES {
        assert!(
            cycles(&python_edges(&dir))
                .iter()
                .any(|c| c.join(" <-> ") == *k),
            "{k} is gone: take it off KNOWN_PYTHON_CIRCLES"
        );
    }
    assert!(
        found.is_empty(),
        "Python modules that import each other, in a circle:\n{}",
        found
            .iter()
            .map(|c| c.join(" <-> "))
            .collect::<Vec<_>>()
            .join("\n")
    );
}

#[test]
fn the_circle_check_sees_a_circle() {
    let e = |a: &str, b: &str| (a.to_string(), b.to_string());
    assert_eq!(
        cycles(&[e("a", "b"), e("b", "c"), e("c", "a"), e("c", "d")]),
        vec![vec!["a".to_string(), "b".to_string(), "c".to_string()]]
    );
    assert!(cycles(&[e("a", "b"), e("b", "c")]).is_empty());
    let own: Vec<String> = ["dataset", "check"].map(String::from).to_vec();
    let refs = rust_references(
        "use crate::dataset::{report::{Kind, Tally}, read};\nuse super::write::x;\n",
        &own,
    );
    let s = |v: &[&str]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>();
    assert_eq!(
        refs,
        vec![
            s(&["dataset", "report", "Kind"]),
            s(&["dataset", "report", "Tally"]),
            s(&["dataset", "read"]),
            s(&["dataset", "write", "x"]),
        ]
    );
}

/// The `mod NAME;` lines of the test suite's root.
fn suite_modules(suite: &str) -> Vec<String> {
    suite
        .lines()
        .filter_map(|l| l.strip_prefix("mod ")?.strip_suffix(';'))
        .map(str::to_string)
        .collect()
}

/// `Cargo.toml` turns off one test binary per file (`autotests = false`), so a file of
/// `tests/` that `tests/suite.rs` does not declare would never be compiled or run.
#[test]
fn every_test_file_is_a_module_of_the_suite() {
    let tests = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
    let declared = suite_modules(&fs::read_to_string(tests.join("suite.rs")).unwrap());
    let mut files: Vec<String> = fs::read_dir(&tests)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "rs"))
        .map(|p| p.file_stem().unwrap().to_string_lossy().into_owned())
        .filter(|name| name != "suite")
        .collect();
    files.sort();
    assert!(files.len() >= 20, "{files:?}");
    let missing: Vec<&String> = files.iter().filter(|f| !declared.contains(f)).collect();
    assert!(
        missing.is_empty(),
        "tests/suite.rs does not declare {missing:?}"
    );
    assert!(declared.contains(&"common".to_string()));
    assert_eq!(
        suite_modules("//! x\nmod common;\nmod a;\nuse b;\n"),
        ["common", "a"],
        "the declaration reader"
    );
}
