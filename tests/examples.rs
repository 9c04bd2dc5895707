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

mod common;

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
                assert!(
                    text.contains(&format!("image: {image}")),
                    "{}: {f}",
                    ex.place
                );
            }
        }
        _ => panic!("{}: `{}`: no rule for this command", ex.place, ex.command),
    }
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
        ["cargo", "test", .., "--test", name] => assert!(
            examples::root().join(format!("tests/{name}.rs")).is_file(),
            "{}: no test target {name}",
            ex.place
        ),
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

#[test]
fn readme_examples_run_as_documented() {
    let examples = examples::in_markdown(Path::new("README.md"));
    assert!(
        examples.len() >= 20,
        "{} examples in README.md",
        examples.len()
    );
    run_all(&examples);
}

#[test]
fn examples_of_every_other_document_run_as_documented() {
    let mut seen = 0;
    for doc in examples::documents() {
        if doc != Path::new("README.md") {
            let examples = examples::in_markdown(&doc);
            seen += examples.len();
            run_all(&examples);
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
