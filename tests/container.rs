//! The container recipe (`Containerfile`), read as a builder reads it: its stages, what each
//! copies and runs, each stage's COPY context assembled and resolved (cargo offline for the
//! builder, pip without Rust for the reader), the image and the user the Kubernetes manifests
//! name. The image is not built here (no registry is reachable and docker cannot build on these
//! machines); hadolint lints the file in `.ci/run` (`scripts/ci/lint-containerfile.sh`), and here
//! too when it is on PATH.

use crate::common;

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
fn copy_args(args: &str) -> (Option<String>, Vec<String>, String) {
    let mut w: Vec<&str> = args.split_whitespace().collect();
    let from = w
        .iter()
        .find_map(|x| x.strip_prefix("--from="))
        .map(str::to_string);
    w.retain(|x| !x.starts_with("--"));
    let dest = w.pop().expect("COPY destination").to_string();
    (from, w.iter().map(|s| s.to_string()).collect(), dest)
}

/// The stage's COPY instructions as (from, sources, destination).
fn copies(stage: &Stage) -> Vec<(Option<String>, Vec<String>, String)> {
    stage.all("COPY").iter().map(|a| copy_args(a)).collect()
}

/// `.dockerignore` as a builder applies it: patterns in order, and the last one that matches
/// a path or one of its parent folders decides (`!` admits); `*` does not cross a `/`, `**`
/// matches any number of folders.
struct Ignore(Vec<(bool, glob::Pattern)>);

impl Ignore {
    fn load() -> Ignore {
        let text = fs::read_to_string(root().join(".dockerignore")).unwrap_or_default();
        let rules = text
            .lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with('#'))
            .map(|l| {
                let (negated, p) = l.strip_prefix('!').map_or((false, l), |r| (true, r));
                let p = p.trim_start_matches('/').trim_end_matches('/');
                let pattern = glob::Pattern::new(p)
                    .unwrap_or_else(|e| panic!(".dockerignore: bad pattern {l:?}: {e}"));
                (negated, pattern)
            })
            .collect();
        Ignore(rules)
    }

    /// Whether the path `rel` (relative to the repository root) is in the build context.
    fn admits(&self, rel: &Path) -> bool {
        let options = glob::MatchOptions {
            require_literal_separator: true,
            ..Default::default()
        };
        let mut ok = true;
        for (negated, pattern) in &self.0 {
            if rel
                .ancestors()
                .filter(|a| !a.as_os_str().is_empty())
                .any(|a| pattern.matches_path_with(a, options))
            {
                ok = *negated;
            }
        }
        ok
    }
}

/// Whether `.dockerignore` admits the top-level path `name` into the build context.
fn admitted(name: &str) -> bool {
    Ignore::load().admits(Path::new(name))
}

/// `path` without `.` components (`/src/./src` is `/src/src`).
fn clean(path: &Path) -> PathBuf {
    path.components()
        .filter(|c| *c != std::path::Component::CurDir)
        .collect()
}

/// Puts what `stage`'s COPY lines take from the build context (the repository less what
/// `.dockerignore` leaves out) under `into`, at their destinations in the image (relative ones
/// from the stage's WORKDIR), as a builder does: a folder's contents go into the destination;
/// a file goes into it when it ends with `/` or several sources share it. COPY --from lines
/// (other stages' files) are left out. Returns the stage's last WORKDIR under `into`.
fn assemble(stage: &Stage, into: &Path) -> PathBuf {
    let ignore = Ignore::load();
    let mut workdir = PathBuf::from("/");
    for i in &stage.body {
        match i.keyword.as_str() {
            "WORKDIR" => workdir = clean(&workdir.join(&i.args)),
            "COPY" => {
                let (from, sources, dest) = copy_args(&i.args);
                if from.is_none() {
                    let target = clean(&workdir.join(&dest));
                    let into_folder = dest.ends_with('/') || sources.len() > 1;
                    for s in &sources {
                        copy_source(s, &target, into_folder, into, &ignore);
                    }
                }
            }
            _ => {}
        }
    }
    into.join(workdir.strip_prefix("/").unwrap())
}

/// One source of a COPY line: the repository's `s` to `target` in the image under `into`.
fn copy_source(s: &str, target: &Path, into_folder: bool, into: &Path, ignore: &Ignore) {
    assert!(
        !s.contains(['*', '?', '[']),
        "COPY {s}: wildcards are not handled here"
    );
    let rel = clean(Path::new(s.trim_start_matches('/')));
    let src = root().join(&rel);
    assert!(src.exists(), "COPY {s}: no such path in the repository");
    assert!(
        ignore.admits(&rel),
        "COPY {s}: left out of the context by .dockerignore"
    );
    let at = if src.is_file() && into_folder {
        target.join(rel.file_name().unwrap())
    } else {
        target.to_path_buf()
    };
    copy_tree(
        &src,
        &rel,
        &into.join(at.strip_prefix("/").unwrap()),
        ignore,
    );
}

/// Copies `src` (the repository's `rel`) to `dest`, less what `ignore` leaves out.
fn copy_tree(src: &Path, rel: &Path, dest: &Path, ignore: &Ignore) {
    if !ignore.admits(rel) {
        return;
    }
    if src.is_dir() {
        fs::create_dir_all(dest).unwrap();
        for e in fs::read_dir(src).unwrap() {
            let name = e.unwrap().file_name();
            copy_tree(
                &src.join(&name),
                &rel.join(&name),
                &dest.join(&name),
                ignore,
            );
        }
    } else {
        fs::create_dir_all(dest.parent().unwrap()).unwrap();
        fs::copy(src, dest).unwrap_or_else(|e| panic!("copy {}: {e}", src.display()));
    }
}

/// The stage named `name`.
fn stage<'a>(stages: &'a [Stage], name: &str) -> &'a Stage {
    stages
        .iter()
        .find(|s| s.name.as_deref() == Some(name))
        .unwrap_or_else(|| panic!("no stage {name} in the Containerfile"))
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

/// The host's target triple (`rustc -vV`).
fn host() -> String {
    let o = Command::new("rustc").arg("-vV").output().unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("rustc -vV names the host")
        .to_string()
}

fn cargo() -> Command {
    Command::new(std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into()))
}

/// `cargo metadata --locked --offline` for the host in `dir`: the JSON, or what cargo said.
fn cargo_metadata(dir: &Path) -> Result<serde_json::Value, String> {
    let o = cargo()
        .args(["metadata", "--locked", "--offline", "--format-version", "1"])
        .args(["--filter-platform", &host()])
        .current_dir(dir)
        .output()
        .unwrap();
    if !o.status.success() {
        return Err(common::text(&o));
    }
    Ok(serde_json::from_slice(&o.stdout).expect("cargo metadata prints JSON"))
}

/// The repository's own metadata; `cargo fetch` first when the local cache lacks a crate
/// (offline resolution needs every crate of the host's graph downloaded once).
fn reference_metadata() -> serde_json::Value {
    cargo_metadata(&root()).unwrap_or_else(|_| {
        let o = cargo()
            .args(["fetch", "--locked", "--target", &host()])
            .current_dir(root())
            .output()
            .unwrap();
        assert!(o.status.success(), "cargo fetch: {}", common::text(&o));
        cargo_metadata(&root()).unwrap_or_else(|e| panic!("the repository itself: {e}"))
    })
}

/// The resolved graph without paths: `name version` of every package (the workspace's own
/// marked `(workspace)`), sorted.
fn resolved(meta: &serde_json::Value) -> Vec<String> {
    let members: Vec<&str> = meta["workspace_members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    let mut all: Vec<String> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let own = members.contains(&p["id"].as_str().unwrap());
            format!(
                "{} {}{}",
                p["name"].as_str().unwrap(),
                p["version"].as_str().unwrap(),
                if own { " (workspace)" } else { "" }
            )
        })
        .collect();
    all.sort();
    all
}

/// Every `include_bytes!("...")` / `include_str!("...")` in the Rust files under `dir` names a
/// file that exists (relative to the including file).
fn includes_resolve(dir: &Path) -> Vec<String> {
    let mut missing = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                let text = fs::read_to_string(&p).unwrap();
                for mac in ["include_bytes!(\"", "include_str!(\""] {
                    for (at, _) in text.match_indices(mac) {
                        let lit = &text[at + mac.len()..];
                        let lit = &lit[..lit.find('"').unwrap()];
                        if !p.parent().unwrap().join(lit).exists() {
                            missing.push(format!("{}: {mac}{lit}\")", p.display()));
                        }
                    }
                }
            }
        }
    }
    missing
}

#[test]
fn the_builder_stages_context_resolves_with_cargo_offline_as_the_repository_does() {
    let stages = containerfile();
    let b = stage(&stages, "builder");
    let ctx = tempfile::tempdir().unwrap();
    let workdir = assemble(b, ctx.path());
    assert!(workdir.join("Cargo.toml").is_file(), "{workdir:?}");
    let want = reference_metadata();
    let got = cargo_metadata(&workdir).unwrap_or_else(|e| {
        panic!("cargo metadata in the builder stage's COPY context {workdir:?} fails: {e}")
    });
    assert_eq!(
        resolved(&got),
        resolved(&want),
        "the same graph as the repository's"
    );
    let bin = got["packages"].as_array().unwrap().iter().any(|p| {
        p["name"] == "gen-dataset"
            && p["targets"]
                .as_array()
                .unwrap()
                .iter()
                .any(|t| t["name"] == "gen-dataset" && t["kind"][0] == "bin")
    });
    assert!(bin, "the context has the gen-dataset binary target");
    let missing = includes_resolve(&workdir);
    assert!(
        missing.is_empty(),
        "files the build includes are not copied: {missing:?}"
    );
}

#[test]
fn a_builder_stage_without_the_workspace_member_fails_that_check() {
    // The Containerfile before issue 36: the member python/native not copied.
    let text = fs::read_to_string(root().join("Containerfile")).unwrap();
    assert!(
        text.contains("COPY python/native"),
        "the builder copies python/native"
    );
    let old: String = text
        .lines()
        .filter(|l| !l.starts_with("COPY python/native"))
        .map(|l| format!("{l}\n"))
        .collect();
    let ctx = tempfile::tempdir().unwrap();
    let workdir = assemble(stage(&parse(&old), "builder"), ctx.path());
    reference_metadata();
    let e = cargo_metadata(&workdir).expect_err("the workspace member is missing");
    assert!(e.contains("python/native"), "{e}");
}

/// PATH less the folders that hold `rustc` or `cargo`.
fn path_without_rust() -> String {
    let path = std::env::var_os("PATH").unwrap_or_default();
    let kept: Vec<PathBuf> = std::env::split_paths(&path)
        .filter(|d| !d.join("rustc").exists() && !d.join("cargo").exists())
        .collect();
    std::env::join_paths(kept)
        .unwrap()
        .to_string_lossy()
        .into_owned()
}

#[test]
fn the_reader_stage_installs_the_reader_alone_from_its_context() {
    let stages = containerfile();
    let r = stage(&stages, "reader");
    let (_, _, dest) = copies(r)
        .into_iter()
        .find(|c| c.0.is_none() && c.1 == ["python"])
        .expect("the reader stage copies python/");
    let pip = r.all("RUN").join("\n");
    assert!(
        pip.contains(&format!("pip install --no-cache-dir {dest}")),
        "{pip}"
    );
    // No Rust in this stage: setup.py must leave the Rust parts out instead of failing.
    assert!(!r.image.contains("rust") && !pip.contains("cargo") && !pip.contains("rustup"));
    let ctx = tempfile::tempdir().unwrap();
    assemble(r, ctx.path());
    let python = ctx.path().join(dest.trim_start_matches('/'));
    let pyproject: toml::Table = toml::from_str(
        &fs::read_to_string(python.join("pyproject.toml")).expect("pyproject.toml copied"),
    )
    .unwrap();
    let readme = pyproject["project"]["readme"].as_str().unwrap();
    assert!(python.join(readme).is_file(), "{readme} copied");
    for p in pyproject["tool"]["setuptools"]["packages"]
        .as_array()
        .unwrap()
    {
        let p = p.as_str().unwrap();
        assert!(
            python.join(p).join("__init__.py").is_file(),
            "package {p} copied"
        );
    }
    // python/setup.py builds the Rust parts only where cargo and the crate's sources are
    // there (issue 40), so this copy without either installs the reader alone.
    assert!(python.join("setup.py").is_file(), "setup.py copied");
    pip_install_without_rust(&python);
}

/// `pip install` of the stage's python/ as the stage runs it (build isolation: pip fetches
/// setuptools and setuptools-rust from PyPI), with no Rust on PATH: the reader installs and
/// the native module is not built. Skips loudly without pip or PyPI.
fn pip_install_without_rust(python: &Path) {
    let site = tempfile::tempdir().unwrap();
    let pip = || {
        let mut c = Command::new("python3");
        c.env("PATH", path_without_rust())
            .env_remove("CARGO")
            .env_remove("RUSTC")
            .env("PIP_DISABLE_PIP_VERSION_CHECK", "1");
        c
    };
    if !pip()
        .args(["-m", "pip", "--version"])
        .output()
        .is_ok_and(|o| o.status.success())
    {
        eprintln!("SKIPPED: python3 -m pip is not there: the reader's pip install is not tried");
        return;
    }
    let o = pip()
        .args(["-m", "pip", "install", "--quiet", "--no-deps", "--target"])
        .arg(site.path())
        .arg(python)
        .output()
        .unwrap();
    let said = common::text(&o);
    if !o.status.success() && said.contains("No matching distribution found") {
        eprintln!("SKIPPED: pip could not fetch the build backend from PyPI: {said}");
        return;
    }
    assert!(o.status.success(), "pip install {python:?}: {said}");
    let pkg = site.path().join("gen_dataset");
    assert!(pkg.join("__init__.py").is_file(), "{said}");
    let native: Vec<_> = fs::read_dir(&pkg)
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("_native"))
        .map(|e| e.path())
        .collect();
    assert!(native.is_empty(), "built without Rust, yet {native:?}");
    // said on the console although pip is --quiet (python/setup.py writes to pip's stderr)
    assert!(
        said.contains("installing the reader alone"),
        "pip install without Rust did not say so: {said}"
    );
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
fn every_pod_runs_as_the_images_user_with_its_group_on_the_volume() {
    let stages = containerfile();
    let user = stages
        .last()
        .unwrap()
        .all("USER")
        .last()
        .unwrap()
        .to_string();
    let (uid, gid) = user.split_once(':').expect("USER uid:gid");
    let mut pods = 0;
    for e in fs::read_dir(root().join("scripts/k8s")).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_none_or(|x| x != "yaml") {
            continue;
        }
        let text = fs::read_to_string(&p).unwrap();
        if !text.contains("containers:") {
            continue;
        }
        pods += 1;
        let fields: Vec<String> = text
            .lines()
            .map(|l| l.split('#').next().unwrap().trim().to_string())
            .collect();
        for want in [
            "runAsNonRoot: true".to_string(),
            format!("runAsUser: {uid}"),
            format!("runAsGroup: {gid}"),
            format!("fsGroup: {gid}"),
        ] {
            assert!(fields.contains(&want), "{}: no {want}", p.display());
        }
    }
    assert!(pods >= 4, "the plan, rank, finalize and debug pods");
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
