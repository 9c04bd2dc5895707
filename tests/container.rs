//! The container recipe (`Containerfile`), read as a builder reads it: its stages, what each
//! copies and runs, the image the Kubernetes manifests name. The image is not built here (no
//! registry is reachable and docker cannot build on these machines); hadolint lints the file
//! in `.ci/run` (`scripts/ci/lint-containerfile.sh`), and here too when it is on PATH.

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// One instruction: keyword (upper case) and its arguments, continuation lines joined.
#[derive(Debug, Clone)]
struct Instruction {
    keyword: String,
    args: String,
}

/// A build stage: its base image, name and instructions.
#[derive(Debug)]
struct Stage {
    image: String,
    name: Option<String>,
    body: Vec<Instruction>,
}

impl Stage {
    fn all(&self, keyword: &str) -> Vec<&str> {
        self.body
            .iter()
            .filter(|i| i.keyword == keyword)
            .map(|i| i.args.as_str())
            .collect()
    }
}

/// Parses Containerfile syntax: comments, `\` continuations, FROM ... [AS name].
fn parse(text: &str) -> Vec<Stage> {
    let mut instructions = Vec::new();
    let mut pending = String::new();
    for line in text.lines() {
        let t = line.trim();
        if pending.is_empty() && (t.is_empty() || t.starts_with('#')) {
            continue;
        }
        if let Some(head) = t.strip_suffix('\\') {
            pending += head;
            pending += " ";
            continue;
        }
        pending += t;
        let (k, a) = pending
            .split_once(char::is_whitespace)
            .unwrap_or((&pending, ""));
        instructions.push(Instruction {
            keyword: k.to_ascii_uppercase(),
            args: a.split_whitespace().collect::<Vec<_>>().join(" "),
        });
        pending.clear();
    }
    let mut stages: Vec<Stage> = Vec::new();
    for i in instructions {
        if i.keyword == "FROM" {
            let w: Vec<&str> = i.args.split_whitespace().collect();
            let name = match w.as_slice() {
                [_, as_, n] if as_.eq_ignore_ascii_case("as") => Some(n.to_string()),
                [_] => None,
                _ => panic!("FROM {}: expected IMAGE [AS NAME]", i.args),
            };
            stages.push(Stage {
                image: w[0].to_string(),
                name,
                body: Vec::new(),
            });
        } else {
            stages
                .last_mut()
                .unwrap_or_else(|| panic!("{} before the first FROM", i.keyword))
                .body
                .push(i);
        }
    }
    stages
}

fn containerfile() -> Vec<Stage> {
    parse(&fs::read_to_string(root().join("Containerfile")).expect("Containerfile"))
}

/// `COPY [--from=S] SRC... DEST` as (from, sources, destination).
fn copies(stage: &Stage) -> Vec<(Option<String>, Vec<String>, String)> {
    stage
        .all("COPY")
        .iter()
        .map(|a| {
            let mut w: Vec<&str> = a.split_whitespace().collect();
            let from = w
                .iter()
                .find_map(|x| x.strip_prefix("--from="))
                .map(str::to_string);
            w.retain(|x| !x.starts_with("--"));
            let dest = w.pop().expect("COPY destination").to_string();
            (from, w.iter().map(|s| s.to_string()).collect(), dest)
        })
        .collect()
}

/// Whether `.dockerignore` admits the top-level path `name` into the build context
/// (last matching pattern wins; only top-level patterns are evaluated).
fn admitted(name: &str) -> bool {
    let Ok(text) = fs::read_to_string(root().join(".dockerignore")) else {
        return true;
    };
    let mut ok = true;
    for p in text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
    {
        let (negated, p) = p.strip_prefix('!').map_or((false, p), |r| (true, r));
        let p = p.trim_end_matches('/');
        if p.contains('/') {
            continue;
        }
        if p == "*" || p == name {
            ok = negated;
        }
    }
    ok
}

/// The image every Kubernetes manifest runs.
fn manifest_images() -> Vec<String> {
    let mut images = Vec::new();
    for e in fs::read_dir(root().join("scripts/k8s")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "yaml") {
            for l in fs::read_to_string(&p).unwrap().lines() {
                if let Some(i) = l.trim().strip_prefix("image:") {
                    images.push(i.split('#').next().unwrap().trim().to_string());
                }
            }
        }
    }
    images
}

fn package_version() -> String {
    let cargo = fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let v = cargo
        .lines()
        .find_map(|l| l.strip_prefix("version = "))
        .expect("package version");
    v.trim_matches('"').to_string()
}

#[test]
fn the_builder_stage_makes_the_release_binary_with_the_projects_toolchain() {
    let stages = containerfile();
    assert!(stages.len() >= 2, "multi-stage: {stages:?}");
    let b = &stages[0];
    assert_eq!(b.name.as_deref(), Some("builder"), "{b:?}");
    let rustc = Command::new("rustc").arg("--version").output().unwrap();
    let rustc = String::from_utf8_lossy(&rustc.stdout).to_string();
    let minor: String = rustc
        .split_whitespace()
        .nth(1)
        .unwrap()
        .splitn(3, '.')
        .take(2)
        .collect::<Vec<_>>()
        .join(".");
    let (repo, tag) = b.image.rsplit_once(':').expect("a tagged image");
    assert!(repo.ends_with("rust"), "{}", b.image);
    assert!(
        tag.starts_with(&format!("{minor}-")),
        "{} for {rustc}",
        b.image
    );
    let runs = b.all("RUN").join("\n");
    assert!(runs.contains("cargo build --release --locked"), "{runs}");
    // What the build needs is copied, and admitted into the build context.
    for (from, sources, _) in copies(b) {
        assert_eq!(from, None);
        for s in sources {
            let top = s
                .trim_start_matches("./")
                .split('/')
                .next()
                .unwrap()
                .to_string();
            assert!(root().join(&top).exists(), "COPY {s}: no such path");
            assert!(
                admitted(&top),
                "COPY {s}: left out of the context by .dockerignore"
            );
        }
    }
    let copied: Vec<String> = copies(b).into_iter().flat_map(|c| c.1).collect();
    for needed in ["Cargo.toml", "Cargo.lock", "src", "assets"] {
        assert!(
            copied.iter().any(|c| c == needed),
            "the build needs {needed}: {copied:?}"
        );
    }
}

#[test]
fn the_runtime_stage_is_slim_with_the_binary_the_reader_and_an_entrypoint() {
    let stages = containerfile();
    let last = stages.last().unwrap();
    assert!(
        last.image.contains("slim"),
        "a slim runtime image: {}",
        last.image
    );
    assert!(
        !last.image.contains("rust"),
        "no toolchain in the runtime: {}",
        last.image
    );
    let earlier: Vec<&str> = stages[..stages.len() - 1]
        .iter()
        .filter_map(|s| s.name.as_deref())
        .collect();
    let copies = copies(last);
    for (from, _, _) in &copies {
        if let Some(f) = from {
            assert!(
                earlier.contains(&f.as_str()),
                "COPY --from={f}: no earlier stage"
            );
        }
    }
    // The binary, from the stage that built it, to where it is on PATH.
    let (from, src, dest) = copies
        .iter()
        .find(|c| c.2 == "/usr/local/bin/gen-dataset")
        .expect("the binary copied to /usr/local/bin/gen-dataset");
    let builder = stages.iter().find(|s| s.name == *from).unwrap();
    assert!(
        builder
            .all("RUN")
            .iter()
            .any(|r| r.contains(&src[0]) && r.contains("target/release/gen-dataset")),
        "{dest} comes from {src:?} of stage {from:?}, which must put the release binary there"
    );
    // The Python reader: installed from python/ in a stage whose venv the runtime copies
    // and puts first on PATH.
    let reader = stages
        .iter()
        .find(|s| copies_python(s))
        .expect("a stage that copies python/");
    assert!(
        reader.all("RUN").iter().any(|r| r.contains("pip install")),
        "{reader:?}"
    );
    let venv = copies
        .iter()
        .find(|c| c.0 == reader.name)
        .map(|c| c.2.clone())
        .expect("the runtime copies the reader's environment");
    assert!(
        last.all("ENV")
            .iter()
            .any(|e| e.contains(&format!("{venv}/bin"))),
        "{venv}/bin on PATH"
    );
    // Exec-form entrypoint: the binary, so that the manifests' args are its arguments.
    let entry = last.all("ENTRYPOINT");
    assert_eq!(entry.len(), 1, "{entry:?}");
    let words: Vec<String> = serde_json::from_str(entry[0]).expect("exec-form ENTRYPOINT");
    assert_eq!(words, ["gen-dataset"]);
    let user = last.all("USER");
    assert!(
        user.last().is_some_and(|u| *u != "root" && *u != "0"),
        "the runtime runs as a user: {user:?}"
    );
}

fn copies_python(s: &Stage) -> bool {
    copies(s)
        .iter()
        .any(|c| c.0.is_none() && c.1.iter().any(|x| x.trim_start_matches("./") == "python"))
}

#[test]
fn the_manifests_and_the_docs_name_the_image_the_recipe_builds() {
    let images = manifest_images();
    assert!(images.len() >= 3, "{images:?}");
    let image = &images[0];
    assert!(
        images.iter().all(|i| i == image),
        "one image for every manifest: {images:?}"
    );
    let (_, tag) = image.rsplit_once(':').unwrap();
    assert_eq!(
        tag,
        package_version(),
        "the image's tag is the package's version"
    );
    let text = fs::read_to_string(root().join("Containerfile")).unwrap();
    assert!(
        text.contains(&format!("-t {image} .")) && text.contains(&format!("push {image}")),
        "the Containerfile's build and push commands name {image}"
    );
    let k8s = fs::read_to_string(root().join("scripts/k8s/README.md")).unwrap();
    assert!(
        k8s.contains(&format!("-t {image}")),
        "scripts/k8s/README.md builds {image}"
    );
    assert!(
        k8s.contains("not built here"),
        "scripts/k8s/README.md says the image is not built here"
    );
    let slurm = fs::read_to_string(root().join("docs/DISTRIBUTED.md")).unwrap();
    assert!(
        slurm.contains(image.as_str()),
        "docs/DISTRIBUTED.md names {image}"
    );
}

#[test]
fn the_parser_reads_continuations_stages_and_copies() {
    let s = parse(
        "# c\nFROM a:1 AS one\nRUN x \\\n && y\n\nFROM b:2-slim\nCOPY --from=one /o/bin /usr/bin/bin\n",
    );
    assert_eq!(s.len(), 2);
    assert_eq!(s[0].all("RUN"), ["x && y"]);
    assert_eq!(s[1].name, None);
    assert_eq!(
        copies(&s[1]),
        [(
            Some("one".to_string()),
            vec!["/o/bin".to_string()],
            "/usr/bin/bin".to_string()
        )]
    );
}

#[test]
fn hadolint_finds_nothing_when_it_is_installed() {
    let found = Command::new("hadolint").arg("--version").output();
    if found.is_err() {
        eprintln!(
            "SKIPPED: hadolint is not on PATH (scripts/ci/lint-containerfile.sh installs it for .ci/run)"
        );
        return;
    }
    let o = Command::new("hadolint")
        .arg("--no-color")
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("Containerfile"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", common::text(&o));
}
