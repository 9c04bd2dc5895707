//! Every command the documentation shows runs here, on the fixtures, and exits as documented
//! (issue 18: the README's second example failed and nothing noticed).
//!
//! `common::examples` finds the commands (the ```sh blocks and `$ ` transcripts of every
//! Markdown file, the `Examples:` of `gen-dataset [VERB] --help`); [`treat`] says what each
//! kind gets:
//!
//! - `gen-dataset ...` and `cargo run --release -- ...` (the binary under test): run in the
//!   document's [`Workspace`], in document order, as a reader following the document would,
//!   with `/data/...` and `/scratch/...` moved into the workspace (the table on `Workspace`
//!   says which fixture stands for which dataset). Exit 0 unless [`EXIT_CODES`] says otherwise.
//!   `run ... --rank R --world N` stands for every rank: the other ranks run after it, as the
//!   cluster would, so that the `status` and `finalize` after it see a whole run.
//! - A transcript (`$ ` in a text block, with output): run in a fresh workspace; every line
//!   shown must be printed, durations, rates and sizes in bytes aside ([`output_shape`]).
//! - `scripts/slurm/submit.sh`: run for real with a stand-in `sbatch` that records what it is
//!   asked to submit (no Slurm here; `tests/slurm.rs` uses a real one when installed); then
//!   the first array task runs as Slurm would start it, with the flags it was given.
//! - Everything else is checked, not run, for the reason in [`NOT_RUN`]: the files it names
//!   exist, scripts pass `bash -n` and know the flags given, the image tag is the one the
//!   Kubernetes manifests run.
//!
//! A command that matches no rule fails: a new kind of example needs a rule here.

use crate::common;

use common::examples::{self, Example, Workspace, output_shape};
use std::fs;
use std::path::Path;
use std::process::{Command, Output};

/// Documented commands that exit with another code than 0: (the command as shown, exit code).
const EXIT_CODES: &[(&str, i32)] = &[];

/// Commands checked but not run, by their first words, and why.
const NOT_RUN: &[(&str, &str)] = &[
    (
        "scripts/test.sh",
        "the whole test suite, this test included; .ci/run runs it",
    ),
    (
        "scripts/test-python.sh",
        "the Python reader's tests: scripts/test.sh and .ci/run run them",
    ),
    (
        "scripts/build-wheel.sh",
        "builds the wheel (cargo and auditwheel); scripts/test-python.sh runs it and tests the wheel",
    ),
    (
        "scripts/bench/",
        "a benchmark: minutes and a cached Python venv; its numbers are in docs/PERFORMANCE.md",
    ),
    (
        "cargo test",
        "a part of the test suite this test belongs to",
    ),
    (
        "python3 tests/bad/",
        "regenerates the committed corpus of tests/bad",
    ),
    (
        "python3 python/examples/",
        "a Python example: needs the package and Pillow in a venv; python/tests runs each",
    ),
    (
        "pip install",
        "installs into the reader's Python; scripts/test-python.sh installs the same package",
    ),
    (
        "docker",
        "no image registry is reachable from these machines and docker build does not work here",
    ),
    (
        "podman",
        "no image registry is reachable from these machines",
    ),
    ("kubectl", "needs a Kubernetes cluster; there is none in CI"),
    (
        "apptainer",
        "needs the image from a registry, and Apptainer",
    ),
];

fn binary(ws: &Workspace, args: &[String], env: &[(String, String)]) -> Output {
    common::bin()
        .args(args)
        .envs(env.iter().map(|(k, v)| (k, v)))
        .current_dir(ws.root())
        .output()
        .expect("binary runs")
}

fn assert_exit(ex: &Example, o: &Output, what: &str) {
    let want = EXIT_CODES
        .iter()
        .find(|(c, _)| *c == ex.command)
        .map_or(0, |x| x.1);
    assert_eq!(
        o.status.code(),
        Some(want),
        "{}: `{}` ({what}) should exit {want}\n{}",
        ex.place,
        ex.command,
        common::text(o)
    );
}

fn value_of(args: &[String], flag: &str) -> Option<u32> {
    let i = args.iter().position(|a| a == flag)?;
    args.get(i + 1)?.parse().ok()
}

/// Runs a gen-dataset example; `run --rank R --world N` also runs the other ranks.
fn run_gen(ex: &Example, args: &[String], ws: &Workspace) {
    let args: Vec<String> = args.iter().map(|a| ws.substitute(a)).collect();
    let o = binary(ws, &args, &ex.env);
    assert_exit(ex, &o, "as shown, paths substituted");
    if args.first().map(String::as_str) != Some("run") {
        return;
    }
    let (Some(rank), Some(world)) = (value_of(&args, "--rank"), value_of(&args, "--world")) else {
        return;
    };
    let at = args.iter().position(|a| a == "--rank").unwrap() + 1;
    for other in (0..world).filter(|&r| r != rank) {
        let mut a = args.clone();
        a[at] = other.to_string();
        assert_exit(ex, &binary(ws, &a, &ex.env), &format!("as rank {other}"));
    }
}

/// Runs a transcript in a fresh workspace and compares what it prints with what is shown.
fn run_transcript(ex: &Example) {
    let ws = Workspace::new();
    let [first, args @ ..] = ex.words.as_slice() else {
        unreachable!()
    };
    assert_eq!(
        first, "gen-dataset",
        "{}: transcripts show gen-dataset",
        ex.place
    );
    let args: Vec<String> = args.iter().map(|a| ws.substitute(a)).collect();
    let o = binary(&ws, &args, &ex.env);
    assert_exit(ex, &o, "a transcript");
    let printed: Vec<String> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .chain(String::from_utf8_lossy(&o.stderr).lines())
        .map(output_shape)
        .collect();
    for line in ex.output.iter().flatten().filter(|l| !l.trim().is_empty()) {
        assert!(
            printed.contains(&output_shape(line)),
            "{}: the transcript of `{}` shows\n  {line}\nbut the run printed no such line (durations, rates and sizes aside):\n{}",
            ex.place,
            ex.command,
            common::text(&o)
        );
    }
}

/// `scripts/slurm/submit.sh` with a stand-in `sbatch`, then its first array task.
fn run_submit(ex: &Example, args: &[String], ws: &Workspace) {
    let fake = ws.root().join("fake-slurm");
    fs::create_dir_all(&fake).unwrap();
    let sbatch = fake.join("sbatch");
    fs::write(
        &sbatch,
        "#!/bin/sh\necho \"$@\" >> \"$FAKE_SBATCH_LOG\"\necho 4242\n",
    )
    .unwrap();
    make_executable(&sbatch);
    let log = fake.join("sbatch.log");
    let args: Vec<String> = args.iter().map(|a| ws.substitute(a)).collect();
    let path = format!(
        "{}:{}",
        fake.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let script = |name: &str| {
        let mut c = Command::new("bash");
        c.arg(examples::root().join("scripts/slurm").join(name))
            .env("PATH", &path)
            .env("GEN_DATASET_BIN", env!("CARGO_BIN_EXE_gen-dataset"))
            .env("FAKE_SBATCH_LOG", &log)
            .current_dir(ws.root());
        for k in common::RANK_VARIABLES {
            c.env_remove(k);
        }
        c
    };
    let o = script("submit.sh").args(&args).output().unwrap();
    assert_exit(ex, &o, "with a stand-in sbatch");
    let (out, world) = (Path::new(&args[0]), &args[1]);
    let plan: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    assert_eq!(
        plan["world"].to_string(),
        *world,
        "{}: the plan's world",
        ex.place
    );
    // The array submission, and its first task as Slurm would start it.
    let calls = fs::read_to_string(&log).unwrap();
    let array = calls
        .lines()
        .find(|l| l.contains("--array="))
        .unwrap_or_else(|| panic!("{}: no array was submitted:\n{calls}", ex.place));
    let words: Vec<&str> = array.split_whitespace().collect();
    let at = words.iter().position(|w| w.ends_with(".sbatch")).unwrap();
    let first = words
        .iter()
        .find_map(|w| w.strip_prefix("--array="))
        .and_then(|s| s.split([',', '-']).next())
        .unwrap();
    let mut task = script(Path::new(words[at]).file_name().unwrap().to_str().unwrap());
    task.args(&words[at + 1..])
        .env("SLURM_ARRAY_JOB_ID", "4242")
        .env("SLURM_ARRAY_TASK_ID", first);
    if let Some(exports) = words.iter().find_map(|w| w.strip_prefix("--export=")) {
        for kv in exports.split(',').filter_map(|x| x.split_once('=')) {
            task.env(kv.0, kv.1);
        }
    }
    let o = task.output().unwrap();
    assert!(
        o.status.success(),
        "{}: array task {first}: {}",
        ex.place,
        common::text(&o)
    );
    assert!(
        out.join(format!("completions/{:05}", first.parse::<u32>().unwrap()))
            .is_file(),
        "{}: array task {first} did not complete its rank",
        ex.place
    );
    assert!(
        calls.contains("--dependency=afterok:4242"),
        "{}: {calls}",
        ex.place
    );
}

fn make_executable(p: &Path) {
    use std::os::unix::fs::PermissionsExt;
    fs::set_permissions(p, fs::Permissions::from_mode(0o755)).unwrap();
}

/// A script that is not run: it exists, is executable, parses, and knows every flag given
/// (in its own text or in the files of its folder that it hands its arguments to).
fn check_script(ex: &Example, script: &str, args: &[String]) {
    let path = examples::root().join(script);
    let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {script}: {e}", ex.place));
    use std::os::unix::fs::PermissionsExt;
    let mode = fs::metadata(&path).unwrap().permissions().mode();
    assert!(
        mode & 0o111 != 0,
        "{}: {script} is not executable",
        ex.place
    );
    let o = Command::new("bash").arg("-n").arg(&path).output().unwrap();
    assert!(
        o.status.success(),
        "{}: bash -n {script}: {}",
        ex.place,
        common::text(&o)
    );
    let folder: String = fs::read_dir(path.parent().unwrap())
        .unwrap()
        .filter_map(|e| fs::read_to_string(e.unwrap().path()).ok())
        .collect();
    for flag in args.iter().filter(|a| a.starts_with("--")) {
        let flag = flag.split('=').next().unwrap();
        assert!(
            text.contains(flag) || folder.contains(flag),
            "{}: {script} knows no {flag}",
            ex.place
        );
    }
}

/// The image every Kubernetes manifest runs.
fn manifest_image() -> String {
    let mut images: Vec<String> = fs::read_dir(examples::root().join("scripts/k8s"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .flat_map(|p| {
            fs::read_to_string(p)
                .unwrap()
                .lines()
                .filter_map(|l| l.trim().strip_prefix("image:"))
                .map(|i| i.split('#').next().unwrap().trim().to_string())
                .collect::<Vec<_>>()
        })
        .collect();
    images.dedup();
    assert_eq!(images.len(), 1, "one image for every manifest: {images:?}");
    images.remove(0)
}

/// A container or cluster command: the files and the image it names.
fn check_container(ex: &Example, w: &[&str]) {
    let image = manifest_image();
    let value = |flag: &str| w.iter().position(|x| *x == flag).map(|i| w[i + 1]);
    match w {
        ["apptainer", "build", _, uri] => assert_eq!(
            *uri,
            format!("docker://{image}"),
            "{}: the manifests' image",
            ex.place
        ),
        ["docker" | "podman", "build", .., context] => {
            let file = value("-f").unwrap_or("Containerfile");
            assert!(
                examples::root().join(file).is_file(),
                "{}: no {file}",
                ex.place
            );
            assert!(
                examples::root().join(context).is_dir(),
                "{}: no {context}",
                ex.place
            );
            assert_eq!(
                value("-t"),
                Some(image.as_str()),
                "{}: the manifests' image",
                ex.place
            );
        }
        [_, "push", tag] => assert_eq!(*tag, image, "{}: the manifests' image", ex.place),
        ["kubectl", ..] => {
            if let Some(f) = value("-f") {
                let text = fs::read_to_string(examples::root().join(f))
                    .unwrap_or_else(|e| panic!("{}: {f}: {e}", ex.place));
                // A manifest with containers runs the image; one without (a volume claim) has none.
                assert!(
                    !text.contains("image:") || text.contains(&format!("image: {image}")),
                    "{}: {f}",
                    ex.place
                );
            }
        }
        _ => panic!("{}: `{}`: no rule for this command", ex.place, ex.command),
    }
}

/// A documented `cargo test --test suite NAME::` names the one test target and a file of it:
/// `tests/NAME.rs`, a module of `tests/suite.rs`.
fn cargo_test_targets_exist(w: &[&str], place: &str) {
    let Some(at) = w.iter().position(|a| *a == "--test") else {
        return;
    };
    assert_eq!(
        w.get(at + 1),
        Some(&"suite"),
        "{place}: the one test target is `suite`"
    );
    let Some(name) = w.get(at + 2).and_then(|f| f.strip_suffix("::")) else {
        return;
    };
    let suite = fs::read_to_string(examples::root().join("tests/suite.rs")).unwrap();
    assert!(
        examples::root().join(format!("tests/{name}.rs")).is_file()
            && suite.lines().any(|l| l == format!("mod {name};")),
        "{place}: no test file tests/{name}.rs in tests/suite.rs"
    );
}
/// What the harness does with one example (see the module's documentation).
fn treat(ex: &Example, ws: &Workspace) {
    if ex.output.is_some() {
        eprintln!(
            "{}: transcript, run in a fresh workspace: {}",
            ex.place, ex.command
        );
        return run_transcript(ex);
    }
    let owned = &ex.words;
    let w: Vec<&str> = owned.iter().map(String::as_str).collect();
    let operator = ["&&", "||", "|", ";", ">", "<", "&"];
    assert!(
        !w.iter().any(|x| operator.contains(x)),
        "{}: `{}`: one command per line (no shell operators), so that each can be run and checked",
        ex.place,
        ex.command
    );
    match w.as_slice() {
        ["gen-dataset", ..] => {
            eprintln!("{}: run: {}", ex.place, ex.command);
            return run_gen(ex, &owned[1..], ws);
        }
        ["cargo", "run", "--release", "--", ..] => {
            eprintln!("{}: run as the binary under test: {}", ex.place, ex.command);
            return run_gen(ex, &owned[4..], ws);
        }
        ["scripts/slurm/submit.sh", ..] => {
            eprintln!("{}: run with a stand-in sbatch: {}", ex.place, ex.command);
            return run_submit(ex, &owned[1..], ws);
        }
        _ => {}
    }
    // A shell loop or test around cluster commands (scripts/k8s/README.md): its keywords
    // alone, or a condition that is a kubectl command, checked as that command would be.
    const SHELL_WORDS: [&str; 6] = ["fi", "done", "break", "then", "else", "do"];
    match w.as_slice() {
        [k] if SHELL_WORDS.contains(k) => {
            eprintln!(
                "{}: shell keyword of a loop shown: {}",
                ex.place, ex.command
            );
            return;
        }
        ["until" | "while" | "if", "kubectl", ..] => {
            eprintln!(
                "{}: checked, not run (a loop's condition; needs a Kubernetes cluster): {}",
                ex.place, ex.command
            );
            return;
        }
        _ => {}
    }
    let why = NOT_RUN
        .iter()
        .find(|(prefix, _)| ex.command.starts_with(prefix) || w[0].starts_with(prefix))
        .unwrap_or_else(|| {
            panic!(
                "{}: `{}`: no rule for this command in tests/examples.rs (run it, or say why not)",
                ex.place, ex.command
            )
        })
        .1;
    eprintln!("{}: checked, not run ({why}): {}", ex.place, ex.command);
    match w.as_slice() {
        ["cargo", "test", ..] => cargo_test_targets_exist(&w, &ex.place),
        ["python3", script] => assert!(examples::root().join(script).is_file(), "{}", ex.place),
        ["python3", script, ..] if script.starts_with("python/examples/") => {
            assert!(examples::root().join(script).is_file(), "{}", ex.place)
        }
        ["pip", "install", spec] => {
            let (dir, extras) = spec.split_once('[').unwrap_or((spec, "]"));
            let py = fs::read_to_string(examples::root().join(dir).join("pyproject.toml")).unwrap();
            for extra in extras
                .trim_end_matches(']')
                .split(',')
                .filter(|e| !e.is_empty())
            {
                assert!(
                    py.contains(&format!("{extra} = [")),
                    "{}: no extra {extra}",
                    ex.place
                );
            }
        }
        ["docker" | "podman" | "kubectl" | "apptainer", ..] => check_container(ex, &w),
        [script, ..] if script.starts_with("scripts/") => check_script(ex, script, &owned[1..]),
        _ => panic!("{}: `{}`: no check for this command", ex.place, ex.command),
    }
}

fn run_all(examples: &[Example]) {
    let ws = Workspace::new();
    for ex in examples {
        treat(ex, &ws);
    }
}

/// ```python blocks that are not run, by a line they contain, and why.
const PYTHON_NOT_RUN: &[(&str, &str)] = &[
    (
        "split=(\"all.csv\"",
        "needs a ShapeNet dataset and its split CSV (python/tests/test_split.py runs splits)",
    ),
    (
        "gd.label(vertices, faces",
        "labels the reader's own arrays and chair.obj (python/tests/test_label.py runs gd.label)",
    ),
];

/// A Python with numpy and pyarrow to run the documents' snippets in: `GEN_DATASET_PYTHON`,
/// else the venv `scripts/test-python.sh` makes.
fn snippet_python() -> Option<std::path::PathBuf> {
    if let Ok(p) = std::env::var("GEN_DATASET_PYTHON") {
        return Some(p.into());
    }
    let cache = std::env::var("GEN_DATASET_CACHE")
        .map(Into::into)
        .unwrap_or_else(|_| {
            let base = std::env::var("XDG_CACHE_HOME")
                .map(std::path::PathBuf::from)
                .unwrap_or_else(|_| {
                    Path::new(&std::env::var("HOME").unwrap_or_default()).join(".cache")
                });
            base.join("gen-dataset")
        });
    let mut venvs: Vec<_> = fs::read_dir(cache)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path().join("bin/python")))
        .filter(|p| p.is_file())
        .collect();
    venvs.sort();
    venvs.pop()
}

fn python_has(python: &Path, module: &str) -> bool {
    Command::new(python)
        .args(["-c", &format!("import {module}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// Runs one document: its commands in document order, then its ```python blocks in the same
/// workspace (the datasets the commands made), each as a script, with the repository's
/// `python/` first on the path.
fn run_document(doc: &Path) -> usize {
    let ws = Workspace::new();
    let examples = examples::in_markdown(doc);
    for ex in &examples {
        treat(ex, &ws);
    }
    let snippets = examples::blocks(doc, "python");
    if snippets.is_empty() {
        return examples.len();
    }
    let Some(python) = snippet_python().filter(|p| python_has(p, "numpy, pyarrow")) else {
        eprintln!(
            "{}: {} Python snippets NOT RUN: no Python with numpy and pyarrow (set GEN_DATASET_PYTHON, or run scripts/test-python.sh once)",
            doc.display(),
            snippets.len()
        );
        return examples.len();
    };
    let torch = python_has(&python, "torch");
    for (place, code) in &snippets {
        if let Some((_, why)) = PYTHON_NOT_RUN.iter().find(|(m, _)| code.contains(m)) {
            eprintln!("{place}: Python snippet checked, not run ({why})");
            continue;
        }
        if code.contains("torch") && !torch {
            eprintln!(
                "{place}: Python snippet NOT RUN: needs torch, which {} lacks",
                python.display()
            );
            continue;
        }
        eprintln!("{place}: Python snippet, run");
        let o = Command::new(&python)
            .args(["-c", code])
            .env("PYTHONPATH", examples::root().join("python"))
            .current_dir(ws.root())
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{place}: the Python snippet fails as shown:\n{code}\n{}",
            common::text(&o)
        );
    }
    examples.len() + snippets.len()
}

#[test]
fn readme_examples_run_as_documented() {
    let n = run_document(Path::new("README.md"));
    assert!(n >= 20, "{n} examples in README.md");
}

#[test]
fn examples_of_every_other_document_run_as_documented() {
    let mut seen = 0;
    for doc in examples::documents() {
        if doc != Path::new("README.md") {
            seen += run_document(&doc);
        }
    }
    assert!(
        seen >= 10,
        "only {seen} examples found in the other documents"
    );
}

/// The sections of a pipeline file: a ```toml block that starts with one is a pipeline file.
const PIPELINE_SECTIONS: [&str; 7] = [
    "[source]",
    "[octree]",
    "[normalise]",
    "[orient]",
    "[label]",
    "[output]",
    "[run]",
];

#[test]
fn pipeline_files_shown_in_the_documents_are_valid() {
    let mut seen = 0;
    for doc in examples::documents() {
        for (place, text) in examples::toml_blocks(&doc) {
            let first = text
                .lines()
                .map(str::trim)
                .find(|l| !l.is_empty() && !l.starts_with('#'));
            assert!(
                first.is_some_and(|f| PIPELINE_SECTIONS.contains(&f)),
                "{place}: a toml block that is not a pipeline file; add a rule in tests/examples.rs"
            );
            // Written into a workspace and planned: the keys parse, the values resolve, the
            // inputs (relative to the file) are found.
            let ws = Workspace::new();
            fs::write(ws.root().join("shown.toml"), &text).unwrap();
            let args: Vec<String> = ["plan", "--pipeline", "shown.toml", "--output", "planned"]
                .map(String::from)
                .to_vec();
            let o = binary(&ws, &args, &[]);
            assert!(
                o.status.success(),
                "{place}: the pipeline file shown: {}",
                common::text(&o)
            );
            seen += 1;
        }
    }
    assert!(seen >= 1, "no pipeline file found in the documents");
}

#[test]
fn help_examples_run_as_documented() {
    let help = |args: &[&str]| {
        let o = common::run(args);
        assert!(o.status.success(), "{}", common::text(&o));
        String::from_utf8(o.stdout).unwrap()
    };
    let root = help(&["--help"]);
    let mut examples = examples::in_help(&root, "gen-dataset --help");
    let verbs: Vec<String> = root
        .lines()
        .skip_while(|l| l.trim_end() != "Commands:")
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|v| v != "help")
        .collect();
    assert!(verbs.contains(&"check".to_string()), "{verbs:?}");
    for v in &verbs {
        examples.extend(examples::in_help(
            &help(&[v, "--help"]),
            &format!("gen-dataset {v} --help"),
        ));
    }
    assert!(examples.len() >= 5, "{examples:?}");
    run_all(&examples);
}

#[test]
fn the_harness_reads_commands_as_a_shell_and_a_reader_do() {
    let md = "text\n```sh\ngen-dataset --box -5,-5,-5,5,5,5 \\\n  --input 'more/**/*.glb'   # a comment\n# only a comment\nGEN_X=1 scripts/test.sh --flag \"a b\"\n```\n```text\n$ gen-dataset --depth 8\nline one\n  line two\n```\n```text\nnot output\n```\n```python\nimport x\n```\n";
    let ex = examples::in_markdown_text(md, "t.md");
    assert_eq!(ex.len(), 3, "{ex:?}");
    assert_eq!(ex[0].place, "t.md:3");
    assert_eq!(
        ex[0].words,
        [
            "gen-dataset",
            "--box",
            "-5,-5,-5,5,5,5",
            "--input",
            "more/**/*.glb"
        ]
    );
    assert_eq!(
        ex[0].command,
        "gen-dataset --box -5,-5,-5,5,5,5 --input 'more/**/*.glb'"
    );
    assert_eq!(ex[1].env, [("GEN_X".to_string(), "1".to_string())]);
    assert_eq!(ex[1].words, ["scripts/test.sh", "--flag", "a b"]);
    assert_eq!(ex[2].words, ["gen-dataset", "--depth", "8"]);
    assert_eq!(
        ex[2].output.as_deref(),
        Some(&["line one".to_string(), "  line two".to_string()][..])
    );
    let help = "Usage: x\n\nExamples:\n  gen-dataset --depth 8   # demo\n  gen-dataset check out/\n\nMore\n  not one\n";
    let h = examples::in_help(help, "h");
    assert_eq!(h.len(), 2);
    assert_eq!(h[1].words, ["gen-dataset", "check", "out/"]);
    // Durations, rates and sizes are not compared; counts and percentages are.
    assert_eq!(
        output_shape("[    1.4s] 7 shapes, 3.33M points, 0 failed"),
        "[ #s] 7 shapes, 3.33M points, 0 failed"
    );
    assert_eq!(
        output_shape("gen-dataset: 7 shapes done, 0 failed in 1.40 s"),
        "gen-dataset: 7 shapes done, 0 failed in # s"
    );
    assert_eq!(
        output_shape("points: 3.33M (inside 29.6%, null 39.9%), 2.39M points/s"),
        "points: 3.33M (inside 29.6%, null 39.9%), # points/s"
    );
    assert_eq!(
        output_shape("output: dataset (1 shard pairs, 8.0 MB), manifest dataset/manifest.json"),
        "output: dataset (1 shard pairs, # MB), manifest dataset/manifest.json"
    );
    assert_eq!(
        output_shape("rate 397.3k points/s"),
        output_shape("rate 2.39M points/s")
    );
    assert_ne!(output_shape("7 shapes"), output_shape("6 shapes"));
    // Paths of the reader's data move into the workspace; no other absolute path may be named.
    let ws = Workspace::new();
    let moved = ws.substitute("/data/ShapeNetCore.v2");
    assert!(Path::new(&moved).join("03001627").is_dir(), "{moved}");
    assert_eq!(ws.try_substitute("/home/me/meshes"), None);
    assert_eq!(ws.try_substitute("meshes/"), Some("meshes/".to_string()));
    let moved = ws.substitute("--ids=/data/splits/all.csv");
    assert!(
        moved.starts_with("--ids=") && Path::new(&moved[6..]).is_file(),
        "{moved}"
    );
}

#[test]
fn repository_pipeline_files_run_from_a_fresh_clone() {
    // Their relative inputs resolve against the file, in the repository as shipped (not in
    // a workspace that might hold a folder a clone lacks); /data/ ones name a reader's data.
    let mut seen = 0;
    for e in fs::read_dir(examples::root().join("pipelines")).unwrap() {
        let p = e.unwrap().path();
        if fs::read_to_string(&p).unwrap().contains("\"/data/") {
            continue;
        }
        let out = tempfile::tempdir().unwrap();
        let o = common::bin()
            .arg("plan")
            .arg("--pipeline")
            .arg(p.strip_prefix(examples::root()).unwrap())
            .arg("--output")
            .arg(out.path().join("planned"))
            .current_dir(examples::root())
            .output()
            .unwrap();
        assert!(o.status.success(), "{}: {}", p.display(), common::text(&o));
        seen += 1;
    }
    assert!(seen >= 2, "{seen} pipeline files without /data/");
}

#[test]
fn bench_depth_reports_a_failing_depth_as_it_says() {
    // Its header: "A depth whose shape fails prints its failure." (GNU time writes a line
    // before its figures then, which once ended the script with `unbound variable`.)
    let o = Command::new("bash")
        .arg(examples::root().join("scripts/bench/depth.sh"))
        .arg(common::fixture("classic/spot_triangulated.obj"))
        .args(["6M", "5"])
        .env("GEN_DATASET_BIN", env!("CARGO_BIN_EXE_gen-dataset"))
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", common::text(&o));
    assert!(
        out.lines().any(|l| l.starts_with("| 5 | whole (6M) |")
            && l.contains("| failed: ")
            && l.contains("does not fit")),
        "{}",
        common::text(&o)
    );
    assert!(
        out.lines()
            .any(|l| l.starts_with("| 5 | whole |") && l.contains("| 7465 |")),
        "{out}"
    );
}

#[test]
fn bench_compare_writes_the_tracked_docs_only_when_asked() {
    // compare.sh with a stand-in venv whose python records what it is asked to run.
    let dir = tempfile::tempdir().unwrap();
    let venv = dir.path().join("venv");
    fs::create_dir_all(venv.join("bin")).unwrap();
    let log = dir.path().join("calls");
    let py = venv.join("bin/python");
    fs::write(
        &py,
        format!("#!/bin/sh\necho \"$@\" >> {}\n", log.display()),
    )
    .unwrap();
    make_executable(&py);
    let req = fs::read(examples::root().join("scripts/bench/requirements.txt")).unwrap();
    let stamp = Command::new("sha256sum")
        .arg(examples::root().join("scripts/bench/requirements.txt"))
        .output()
        .unwrap();
    assert!(!req.is_empty());
    let stamp = String::from_utf8_lossy(&stamp.stdout);
    fs::write(
        venv.join(".requirements"),
        format!("{}\n", stamp.split(' ').next().unwrap()),
    )
    .unwrap();
    let run = |args: &[&str]| {
        fs::write(&log, "").unwrap();
        let o = Command::new("bash")
            .arg(examples::root().join("scripts/bench/compare.sh"))
            .args(args)
            .env("GEN_DATASET_BENCH_VENV", &venv)
            .env("GEN_DATASET_BIN", env!("CARGO_BIN_EXE_gen-dataset"))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", common::text(&o));
        fs::read_to_string(&log).unwrap()
    };
    let plain = run(&["--shapes", "spot"]);
    assert!(
        plain.contains("compare.py --bin") && !plain.contains("--out") && !plain.contains(" docs/"),
        "{plain}"
    );
    let asked = run(&["--update-docs", "--shapes", "spot"]);
    assert!(
        asked.contains("--out docs/bench --plot docs/compare-time-vs-depth.png --shapes spot"),
        "{asked}"
    );
    // compare.py's own default is outside the tracked tree.
    let text = fs::read_to_string(examples::root().join("scripts/bench/compare.py")).unwrap();
    assert!(text.contains("default=scratch") && text.contains("tempfile.gettempdir()"));
    assert!(
        !text.contains("os.path.join(ROOT, \"docs\""),
        "compare.py writes into docs/ by default"
    );
}

#[test]
fn the_readme_pictures_exist_and_the_command_that_made_them_runs() {
    // Every docs/preview-*.png the README shows: committed, small, and made by the
    // `gen-dataset preview` the README shows (run by readme_examples_run_as_documented);
    // here the same commands run again and give pictures of the committed ones' size.
    let readme = fs::read_to_string(examples::root().join("README.md")).unwrap();
    let pictures: Vec<&str> = readme
        .match_indices("](docs/preview-")
        .map(|(i, _)| {
            let rest = &readme[i + 2..];
            &rest[..rest.find(')').unwrap()]
        })
        .collect();
    assert!(
        pictures.len() >= 2,
        "a label slice and a reconstruction: {pictures:?}"
    );
    let examples = examples::in_markdown(Path::new("README.md"));
    let made = |verb: &str| {
        examples
            .iter()
            .find(|e| e.words.len() > 1 && e.words[1] == verb && e.command.contains("spot-d7"))
            .unwrap_or_else(|| panic!("README shows no `gen-dataset {verb} spot-d7 ...`"))
    };
    let ws = Workspace::new();
    let label = examples
        .iter()
        .find(|e| e.command.contains("--output spot-d7/"))
        .expect("README shows the command that made spot-d7");
    treat(label, &ws);
    let preview = made("preview");
    treat(preview, &ws);
    for pic in pictures {
        let committed = examples::root().join(pic);
        let size = fs::metadata(&committed)
            .unwrap_or_else(|e| panic!("{pic}: {e}"))
            .len();
        assert!(size < 200_000, "{pic}: {size} bytes, over 200 KB");
        // docs/preview-spot-NAME.png is the preview's NAME.png.
        let name = pic.strip_prefix("docs/preview-spot-").unwrap();
        let fresh = ws.root().join("pics").join(name);
        assert!(fresh.is_file(), "{pic}: preview wrote no {name}");
        let dims = |p: &Path| {
            let b = fs::read(p).unwrap();
            assert_eq!(&b[1..4], b"PNG", "{}", p.display());
            (
                u32::from_be_bytes(b[16..20].try_into().unwrap()),
                u32::from_be_bytes(b[20..24].try_into().unwrap()),
            )
        };
        assert_eq!(
            dims(&committed),
            dims(&fresh),
            "{pic}: not the preview's picture"
        );
    }
}
