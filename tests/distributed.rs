//! Distributed runs without a scheduler: plan, ranks from flags and the environment,
//! finalize, faults (kill -9 after a shard and in the middle of one), two workers on one
//! rank, refusals (plan parameters, world size, incomplete ranks).

use crate::common;

use common::{assert_same_dataset, bin, dataset_shapes, text};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const DEPTH: &str = "7";

fn run(args: &[&str], env: &[(&str, &str)]) -> Output {
    bin()
        .args(args)
        .envs(env.iter().copied())
        .output()
        .expect("binary runs")
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}", text(&o));
    o
}

fn inputs() -> String {
    common::small_fixture_set()
}

/// A single-process run of the fixture set at DEPTH, made once per test binary.
fn reference() -> &'static Path {
    static REF: OnceLock<PathBuf> = OnceLock::new();
    REF.get_or_init(|| {
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("distributed-reference");
        let _ = fs::remove_dir_all(&out);
        let o = out.to_str().unwrap();
        ok(run(
            &[
                "-i",
                &inputs(),
                "--depth",
                DEPTH,
                "-o",
                o,
                "--progress",
                "quiet",
            ],
            &[],
        ));
        out
    })
}

fn plan(out: &Path, world: Option<u32>) {
    let w = world.map(|w| w.to_string());
    let mut args = vec![
        "plan",
        "-i",
        &*Box::leak(inputs().into_boxed_str()),
        "--depth",
        DEPTH,
        "-o",
        out.to_str().unwrap(),
    ];
    if let Some(w) = &w {
        args.extend(["--world", w.as_str()]);
    }
    ok(run(&args, &[]));
}

fn manifest(out: &Path) -> serde_json::Value {
    serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap()
}

/// Waits until `cond` holds or the child ends; returns whether `cond` held while it ran.
fn wait_for(child: &mut Child, cond: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    loop {
        if cond() {
            return child.try_wait().unwrap().is_none();
        }
        if child.try_wait().unwrap().is_some() || start.elapsed() > Duration::from_secs(120) {
            return false;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = fs::read_dir(dir)
        .map(|rd| {
            rd.map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

#[test]
fn ranks_from_the_environment_finalize_to_the_single_process_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, None);
    let p: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    // Every mesh file of the fixture set (the count grew with the layout fixtures).
    let files = gen_dataset::run::source::files(&[inputs()]).unwrap();
    assert!(files.len() >= 15);
    assert_eq!(p["shapes"].as_array().unwrap().len(), files.len());
    assert_eq!(p["params"]["depth"], 7);
    // A world of 3: rank 0 from a Slurm array based at 5, rank 1 from a Kubernetes index,
    // rank 2 from RANK / WORLD_SIZE.
    let r0 = ok(run(
        &["-o", o, "--progress", "quiet"],
        &[
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "3"),
        ],
    ));
    assert!(
        String::from_utf8_lossy(&r0.stderr).contains("rank 0 of 3"),
        "{}",
        text(&r0)
    );
    // Finalize refuses while ranks are missing.
    let f = run(&["finalize", o], &[]);
    assert_eq!(f.status.code(), Some(2), "{}", text(&f));
    assert!(String::from_utf8_lossy(&f.stderr).contains("ranks not complete: [1, 2]"));
    let st = ok(run(&["status", o], &[]));
    let st = String::from_utf8_lossy(&st.stdout).into_owned();
    assert!(
        st.contains("3 ranks: 1 done, 0 running, 0 interrupted, 2 not started"),
        "{st}"
    );
    assert_eq!(
        String::from_utf8_lossy(&ok(run(&["status", o, "--incomplete"], &[])).stdout).trim(),
        "1-2"
    );
    // Kubernetes needs the world size.
    let k = run(&["-o", o], &[("JOB_COMPLETION_INDEX", "1")]);
    assert_eq!(k.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&k.stderr).contains("pass --world N"));
    let r1 = ok(run(
        &["-o", o, "--world", "3", "--progress", "quiet"],
        &[("JOB_COMPLETION_INDEX", "1")],
    ));
    assert!(
        String::from_utf8_lossy(&r1.stderr)
            .contains("rank 1 of 3 (rank from JOB_COMPLETION_INDEX=1")
    );
    // A fourth rank of a world of 4 is refused: ranks 0 and 1 completed as one of 3.
    let bad = run(&["-o", o, "--rank", "3", "--world", "4"], &[]);
    assert_eq!(bad.status.code(), Some(2), "{}", text(&bad));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("completed as one of 3 ranks"));
    let r2 = ok(run(
        &["run", "-o", o, "--progress", "quiet"],
        &[("RANK", "2"), ("WORLD_SIZE", "3")],
    ));
    assert!(String::from_utf8_lossy(&r2.stderr).contains("rank 2 of 3 (rank from RANK=2"));
    // No manifest before finalize (world > 1), then the merged one.
    assert!(!out.join("manifest.json").exists());
    ok(run(&["finalize", o], &[]));
    let m = manifest(&out);
    assert_eq!(m["world"], 3);
    assert_eq!(m["partial"], false);
    assert_eq!(m["totals"]["shapes"], files.len());
    assert_eq!(m["stats"]["ranks"], 3);
    assert_eq!(m["stats"]["per_rank"].as_array().unwrap().len(), 3);
    let want = manifest(reference());
    assert_eq!(m["totals"], want["totals"]);
    assert_same_dataset(&out, reference());
    let st = ok(run(&["status", o], &[]));
    let st = String::from_utf8_lossy(&st.stdout).into_owned();
    assert!(st.contains("3 done") && st.contains("finalized"), "{st}");
    assert!(
        st.contains(&format!(
            "shapes: {n} done of {n} planned, 0 failed",
            n = files.len()
        )),
        "{st}"
    );
    // Replanning the same work is a no-op; other work is refused once shards exist.
    plan(&out, None);
    let re = run(
        &[
            "plan",
            "-i",
            &inputs(),
            "--depth",
            "6",
            "-o",
            o,
            "--overwrite",
        ],
        &[],
    );
    assert_eq!(re.status.code(), Some(2), "{}", text(&re));
    assert!(String::from_utf8_lossy(&re.stderr).contains("already written shards"));
}

#[test]
fn a_worker_with_other_parameters_or_an_edited_plan_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, Some(2));
    let e = run(&["-o", o, "--rank", "0", "--depth", "6"], &[]);
    assert_eq!(e.status.code(), Some(2), "{}", text(&e));
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        err.contains("plan was made with other parameters")
            && err.contains("depth: plan 7, worker 6"),
        "{err}"
    );
    let e = run(&["-o", o, "--rank", "0", "--xyz"], &[]);
    assert!(String::from_utf8_lossy(&e.stderr).contains("xyz: plan false, worker true"));
    // The plan's world size is enforced, and a rank is needed.
    let e = run(&["-o", o, "--rank", "0", "--world", "3"], &[]);
    assert!(String::from_utf8_lossy(&e.stderr).contains("the plan is for 2 ranks"));
    let e = run(&["-o", o], &[]);
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("--rank R"),
        "{}",
        text(&e)
    );
    let e = run(&["-o", o, "--rank", "0", "-i", &inputs()], &[]);
    assert!(String::from_utf8_lossy(&e.stderr).contains("drop --input"));
    // Explicit parameters equal to the plan's are accepted.
    ok(run(
        &[
            "-o",
            o,
            "--rank",
            "1",
            "--depth",
            DEPTH,
            "--progress",
            "quiet",
        ],
        &[],
    ));
    // An edited plan (parameters changed, hash not) is refused by every verb.
    let path = out.join("plan.json");
    let t = fs::read_to_string(&path)
        .unwrap()
        .replace("\"depth\":7", "\"depth\":9");
    fs::write(&path, t).unwrap();
    for args in [
        vec!["-o", o, "--rank", "0"],
        vec!["finalize", o],
        vec!["status", o],
    ] {
        let e = run(&args, &[]);
        assert_eq!(e.status.code(), Some(2), "{args:?}: {}", text(&e));
        assert!(
            String::from_utf8_lossy(&e.stderr).contains("was edited"),
            "{}",
            text(&e)
        );
    }
    // Without a plan, a world > 1 is refused.
    let e = run(
        &[
            "-o",
            dir.path().join("none").to_str().unwrap(),
            "--rank",
            "0",
            "--world",
            "2",
        ],
        &[],
    );
    assert!(String::from_utf8_lossy(&e.stderr).contains("no plan.json"));
}

#[test]
fn kill_9_after_a_closed_shard_then_rerun_equals_a_clean_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, Some(2));
    // Rank 1 on one thread, one shape per shard; killed once its first shard pair is committed.
    let mut child = bin()
        .args([
            "-o",
            o,
            "--rank",
            "1",
            "--threads",
            "1",
            "--shard-size",
            "1",
            "--progress",
            "quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let first = out.join("shapes/part-00001-000.parquet");
    assert!(
        wait_for(&mut child, || first.exists()),
        "rank 1 ended before its first shard was committed"
    );
    child.kill().unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "the worker was killed");
    assert!(!out.join("completions/00001").exists());
    let committed_before = names(&out.join("shapes")).len();
    assert!(committed_before >= 1);
    let st = String::from_utf8_lossy(&ok(run(&["status", o], &[])).stdout).into_owned();
    assert!(st.contains("1 interrupted"), "{st}");
    // The rerun replaces the stale lock, skips the committed shapes and redoes the rest.
    let again = ok(run(
        &[
            "-o",
            o,
            "--rank",
            "1",
            "--shard-size",
            "1",
            "--progress",
            "log",
        ],
        &[],
    ));
    let log = text(&again);
    assert!(log.contains("replaced the stale lock of rank 1"), "{log}");
    assert!(log.contains("already committed"), "{log}");
    ok(run(&["-o", o, "--rank", "0", "--progress", "quiet"], &[]));
    ok(run(&["finalize", o], &[]));
    assert_same_dataset(&out, reference());
    assert!(
        names(&out.join("points"))
            .iter()
            .all(|n| !n.ends_with(".tmp"))
    );
    assert!(names(&out.join("locks")).is_empty(), "locks are released");
    assert_eq!(manifest(&out)["totals"], manifest(reference())["totals"]);
}

#[test]
fn kill_9_while_a_shard_is_half_written_then_rerun_equals_a_clean_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    // One rank, one big shard (about 2 MB): its temporary file reaches the disk in 1 MiB
    // writes, the footer only at the end.
    plan(&out, None);
    let mut child = bin()
        .args(["-o", o, "--threads", "1", "--progress", "quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let tmp = out.join("points/.part-00000-000.parquet.tmp");
    let shapes = out.join("shapes");
    assert!(
        wait_for(&mut child, || fs::metadata(&tmp).is_ok_and(|m| m.len() > 0)
            && names(&shapes).is_empty()),
        "the worker ended before its shard was half written"
    );
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        fs::metadata(&tmp).unwrap().len() > 0,
        "the half-written shard is left behind"
    );
    assert!(names(&shapes).is_empty(), "nothing was committed");
    assert!(!out.join("manifest.json").exists());
    let again = ok(run(&["-o", o, "--progress", "log"], &[]));
    assert!(
        !text(&again).contains("already committed"),
        "{}",
        text(&again)
    );
    assert!(!tmp.exists(), "the temporary file was discarded");
    assert!(
        out.join("manifest.json").exists(),
        "a world of 1 writes its manifest"
    );
    ok(run(&["finalize", o], &[]));
    assert_same_dataset(&out, reference());
}

#[test]
fn a_second_worker_on_the_same_rank_is_refused_and_nothing_is_corrupted() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, Some(2));
    // A lock held by a live process on this host (this test) refuses the rank outright.
    fs::create_dir_all(out.join("locks")).unwrap();
    let lock = out.join("locks/00000.lock");
    let held = serde_json::json!({
        "host": gen_dataset::run::lock::host_name(), "pid": std::process::id(),
        "start_ticks": null, "rank": 0, "world": 2, "since_unix": 1
    })
    .to_string();
    fs::write(&lock, &held).unwrap();
    let e = run(&["-o", o, "--rank", "0"], &[]);
    assert_eq!(e.status.code(), Some(2), "{}", text(&e));
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        err.contains("rank 0 is already being processed by pid")
            && err.contains(&std::process::id().to_string()),
        "{err}"
    );
    assert_eq!(
        fs::read_to_string(&lock).unwrap(),
        held,
        "the holder's lock is untouched"
    );
    assert!(names(&out.join("points")).is_empty());
    fs::remove_file(&lock).unwrap();
    // Two real workers: the second one started while the first runs is refused.
    let mut first = bin()
        .args([
            "-o",
            o,
            "--rank",
            "0",
            "--threads",
            "1",
            "--progress",
            "quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let first_pid = first.id();
    assert!(
        wait_for(&mut first, || lock.exists()),
        "the first worker ended before it was seen holding the lock"
    );
    let st = ok(run(&["status", o], &[]));
    let second = run(&["-o", o, "--rank", "0", "--threads", "1"], &[]);
    let still_running = first.try_wait().unwrap().is_none();
    let first_out = first.wait_with_output().unwrap();
    assert!(first_out.status.success(), "{}", text(&first_out));
    assert!(
        still_running,
        "the first worker was still running when the second was refused"
    );
    assert_eq!(second.status.code(), Some(2), "{}", text(&second));
    assert!(String::from_utf8_lossy(&second.stderr).contains("already being processed"));
    let st = String::from_utf8_lossy(&st.stdout).into_owned();
    assert!(
        st.contains("1 running") && st.contains(&format!("(pid {} on", first_pid)),
        "{st}"
    );
    ok(run(&["-o", o, "--rank", "1", "--progress", "quiet"], &[]));
    ok(run(&["finalize", o], &[]));
    assert_same_dataset(&out, reference());
}

#[test]
fn finalize_allow_partial_and_detects_a_doubled_shape() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, Some(2));
    ok(run(&["-o", o, "--rank", "1", "--progress", "quiet"], &[]));
    ok(run(&["finalize", o, "--allow-partial"], &[]));
    let m = manifest(&out);
    assert_eq!(m["partial"], true);
    assert_eq!(m["missing_ranks"], serde_json::json!([0]));
    let shapes_1 = dataset_shapes(&out).len() as u64;
    assert_eq!(m["totals"]["shapes"], shapes_1);
    ok(run(&["-o", o, "--rank", "0", "--progress", "quiet"], &[]));
    ok(run(&["finalize", o], &[]));
    assert_eq!(manifest(&out)["partial"], false);
    // A shard pair of rank 0 copied into rank 1's sequence and completion: refused.
    for d in ["points", "shapes"] {
        fs::copy(
            out.join(d).join("part-00000-000.parquet"),
            out.join(d).join("part-00001-001.parquet"),
        )
        .unwrap();
    }
    let cpath = out.join("completions/00001");
    let mut c: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(&cpath).unwrap()).unwrap();
    c["shards"]
        .as_array_mut()
        .unwrap()
        .push("points/part-00001-001.parquet".into());
    fs::write(&cpath, c.to_string()).unwrap();
    let e = run(&["finalize", o], &[]);
    assert_eq!(e.status.code(), Some(2), "{}", text(&e));
    assert!(
        String::from_utf8_lossy(&e.stderr).contains("is in two shards"),
        "{}",
        text(&e)
    );
}

/// Kill -9 at seeded random moments of a multi-shape run, again and again on each resume,
/// until a run completes: the dataset equals the clean run (several seeds).
#[test]
fn kill_9_at_random_points_then_resume_equals_a_clean_run() {
    let want = reference();
    // How long a clean run takes here, so the kill points spread over the whole run.
    let t0 = Instant::now();
    let probe = tempfile::tempdir().unwrap();
    plan(&probe.path().join("out"), None);
    ok(run(
        &[
            "-o",
            probe.path().join("out").to_str().unwrap(),
            "--shard-size",
            "200000",
            "--progress",
            "quiet",
        ],
        &[],
    ));
    let clean_ms = t0.elapsed().as_millis().max(50) as u64;
    let mut total_kills = 0;
    let seeds = [1u64, 2, 3, 4];
    for seed in seeds {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let o = out.to_str().unwrap();
        plan(&out, None);
        let mut state = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) | 1;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state
        };
        let mut kills = 0;
        let mut done = false;
        for _ in 0..6 {
            let mut child = bin()
                .args(["-o", o, "--shard-size", "200000", "--progress", "quiet"])
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .unwrap();
            // Early enough in the run that the first attempt is nearly always killed.
            let after = Duration::from_millis(clean_ms / 20 + next() % (clean_ms / 2));
            let start = Instant::now();
            while start.elapsed() < after && child.try_wait().unwrap().is_none() {
                std::thread::sleep(Duration::from_millis(1));
            }
            if child.try_wait().unwrap().is_some() {
                done = true;
                break;
            }
            child.kill().unwrap();
            child.wait().unwrap();
            kills += 1;
        }
        if !done {
            ok(run(
                &["-o", o, "--shard-size", "200000", "--progress", "quiet"],
                &[],
            ));
        }
        total_kills += kills;
        assert!(out.join("completions/00000").is_file(), "seed {seed}");
        assert!(
            names(&out.join("points"))
                .iter()
                .all(|n| !n.ends_with(".tmp")),
            "seed {seed}"
        );
        assert_eq!(
            dataset_shapes(&out).len(),
            dataset_shapes(want).len(),
            "seed {seed}"
        );
        assert_same_dataset(&out, want);
        eprintln!("seed {seed}: killed {kills} times, then resumed to the clean dataset");
    }
    assert!(
        total_kills >= seeds.len(),
        "only {total_kills} kills over {} seeds",
        seeds.len()
    );
}

/// The whole fixture set gives byte-identical points shards on 1 and 3 threads.
#[test]
fn thread_count_does_not_change_the_fixture_dataset() {
    let dir = tempfile::tempdir().unwrap();
    let mut files = Vec::new();
    for threads in ["1", "3"] {
        let out = dir.path().join(format!("t{threads}"));
        ok(run(
            &[
                "-i",
                &inputs(),
                "--depth",
                DEPTH,
                "--threads",
                threads,
                "-o",
                out.to_str().unwrap(),
                "--progress",
                "quiet",
            ],
            &[],
        ));
        let pts: Vec<Vec<u8>> = names(&out.join("points"))
            .iter()
            .map(|n| fs::read(out.join("points").join(n)).unwrap())
            .collect();
        assert!(!pts.is_empty());
        files.push((names(&out.join("points")), pts, out));
    }
    assert_eq!(files[0].0, files[1].0, "shard names");
    for (k, (a, b)) in files[0].1.iter().zip(&files[1].1).enumerate() {
        assert!(
            a == b,
            "points shard {} differs between 1 and 3 threads",
            files[0].0[k]
        );
    }
    assert_same_dataset(&files[0].2, reference());
}

fn installed(tool: &str) -> bool {
    std::process::Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

/// A lock of rank `rank` held by a live worker on another node (fresh heartbeat, the
/// default 30 s lease).
fn remote_lock(out: &Path, rank: u32, world: u32) -> String {
    fs::create_dir_all(out.join("locks")).unwrap();
    let held = serde_json::json!({
        "host": "some-other-node", "pid": 4242, "start_ticks": null,
        "rank": rank, "world": world, "since_unix": 1, "lease_secs": 30
    })
    .to_string();
    fs::write(out.join(format!("locks/{rank:05}.lock")), &held).unwrap();
    held
}

/// Issue 22, case 6: a worker whose clock is 15 minutes ahead saw a fresh lock of another
/// node as 15 minutes old and took it over while its holder was alive. The age is now
/// measured on the file system's clock. (The skewed clock comes from libfaketime.)
#[test]
fn a_live_lock_of_another_node_is_not_taken_over_by_a_worker_with_a_skewed_clock() {
    if !installed("faketime") {
        eprintln!(
            "\n*** SKIPPED the clock-skew lock test: faketime is not installed \
             (apt-get install faketime; .ci/run does it) ***\n"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, Some(2));
    let held = remote_lock(&out, 0, 2);
    for skew in ["+15m", "-15m", "+2d"] {
        let mut c = std::process::Command::new("faketime");
        c.args(["-f", skew, env!("CARGO_BIN_EXE_gen-dataset")])
            .args(["-o", o, "--rank", "0", "--progress", "quiet"]);
        let e = common::output_within(&mut c, Duration::from_secs(120));
        assert_eq!(e.status.code(), Some(2), "{skew}: {}", text(&e));
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(
            err.contains("rank 0 is already being processed by pid 4242 on host some-other-node"),
            "{skew}: {err}"
        );
        assert_eq!(
            fs::read_to_string(out.join("locks/00000.lock")).unwrap(),
            held
        );
    }
    assert!(names(&out.join("points")).is_empty(), "nothing was written");
}

/// Issue 22, case 6: a worker that finds its lock taken over (another worker replaced it)
/// stops: exit 2 with the reason, nothing committed after it noticed, no completion marker,
/// and the other worker's lock untouched.
#[test]
fn a_worker_that_lost_its_lock_stops_without_committing_more() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, Some(2));
    let mut child = bin()
        .args([
            "-o",
            o,
            "--rank",
            "1",
            "--threads",
            "1",
            "--shard-size",
            "1",
        ])
        .args(["--progress", "quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let first = out.join("shapes/part-00001-000.parquet");
    assert!(
        wait_for(&mut child, || first.exists()),
        "rank 1 ended before its first shard was committed"
    );
    // Another worker takes the rank over (as after a lease of silence).
    fs::remove_file(out.join("locks/00001.lock")).unwrap();
    let held = remote_lock(&out, 1, 2);
    let committed = names(&out.join("shapes")).len();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(120) {
            child.kill().unwrap();
            panic!("the worker went on after losing its lock");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let e = child.wait_with_output().unwrap();
    assert_eq!(e.status.code(), Some(2), "{}", text(&e));
    let err = String::from_utf8_lossy(&e.stderr);
    assert!(
        err.contains("lost the lock of rank 1")
            && err.contains("taken over by pid 4242 on host some-other-node")
            && err.contains("00001.lock"),
        "{err}"
    );
    // At most the shard pair being committed at the moment of the takeover.
    assert!(
        names(&out.join("shapes")).len() <= committed + 1,
        "{committed} then {:?}",
        names(&out.join("shapes"))
    );
    assert!(!out.join("completions/00001").exists());
    assert_eq!(
        fs::read_to_string(out.join("locks/00001.lock")).unwrap(),
        held
    );
    // Once the other worker is gone, a rerun resumes and the dataset is whole.
    fs::remove_file(out.join("locks/00001.lock")).unwrap();
    ok(run(&["-o", o, "--rank", "1", "--progress", "quiet"], &[]));
    ok(run(&["-o", o, "--rank", "0", "--progress", "quiet"], &[]));
    ok(run(&["finalize", o], &[]));
    assert_same_dataset(&out, reference());
}

/// Issue 22, case 5: a rank rerun under another world size than its committed shards were
/// made with (the plan does not fix the world) was accepted and kept shapes of its old share;
/// finalize failed only at the end. Now it is refused before anything is touched.
#[test]
fn a_rank_rerun_under_another_world_size_is_refused_up_front() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    plan(&out, None);
    ok(run(
        &[
            "-o",
            o,
            "--rank",
            "0",
            "--world",
            "2",
            "--progress",
            "quiet",
        ],
        &[],
    ));
    // As if killed before its completion marker: shards, no marker.
    fs::remove_file(out.join("completions/00000")).unwrap();
    let shards = names(&out.join("shapes"));
    assert!(!shards.is_empty());
    for world in ["3", "1"] {
        let e = run(
            &[
                "-o",
                o,
                "--rank",
                "0",
                "--world",
                world,
                "--progress",
                "quiet",
            ],
            &[],
        );
        assert_eq!(e.status.code(), Some(2), "{}", text(&e));
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(
            err.contains(&format!(
                "was written by rank 0 of 2, this worker is rank 0 of {world}"
            )) && err.contains("--world 2")
                && err.contains("part-00000-000.parquet"),
            "{err}"
        );
        assert_eq!(names(&out.join("shapes")), shards, "nothing was removed");
        assert!(!out.join("completions/00000").exists());
        assert!(names(&out.join("locks")).is_empty());
    }
    // Under its own world size it resumes.
    let again = ok(run(
        &["-o", o, "--rank", "0", "--world", "2", "--progress", "log"],
        &[],
    ));
    assert!(
        text(&again).contains("already committed"),
        "{}",
        text(&again)
    );
    ok(run(
        &[
            "-o",
            o,
            "--rank",
            "1",
            "--world",
            "2",
            "--progress",
            "quiet",
        ],
        &[],
    ));
    ok(run(&["finalize", o], &[]));
    assert_same_dataset(&out, reference());
}

/// Issue 22, case 6: a planned file whose size changed was processed silently. A planned
/// file whose size or modification time differs from the plan's now fails its shape (stage
/// load, naming the file and both states); restored, it is done by the next run.
#[test]
fn a_planned_file_that_changed_since_planning_fails_its_shape() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    fs::create_dir(&inputs).unwrap();
    for f in ["cube_soup", "disk", "hemisphere"] {
        fs::copy(
            common::fixture(&format!("topology/{f}.obj")),
            inputs.join(format!("{f}.obj")),
        )
        .unwrap();
    }
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    ok(run(
        &[
            "plan",
            "-i",
            inputs.to_str().unwrap(),
            "--depth",
            "5",
            "-o",
            o,
        ],
        &[],
    ));
    let grown = inputs.join("disk.obj");
    let touched = inputs.join("hemisphere.obj");
    let original = fs::read(&grown).unwrap();
    let planned_mtime = fs::metadata(&touched).unwrap().modified().unwrap();
    fs::write(&grown, [original.as_slice(), b"# one more line\n"].concat()).unwrap();
    let set_mtime = |t: std::time::SystemTime| {
        fs::File::options()
            .append(true)
            .open(&touched)
            .unwrap()
            .set_modified(t)
            .unwrap()
    };
    set_mtime(planned_mtime + Duration::from_secs(3600));
    let r = run(&["-o", o, "--progress", "quiet"], &[]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r));
    let fails: Vec<serde_json::Value> = fs::read_to_string(out.join("failures/00000.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(fails.len(), 2, "{fails:?}");
    let n = original.len();
    for (f, file, want) in [
        (&fails[0], &grown, format!("plan.json: {n} bytes")),
        (&fails[1], &touched, "now: ".to_string()),
    ] {
        assert_eq!(f["stage"], "load");
        let e = f["error"].as_str().unwrap();
        assert!(
            e.starts_with(&format!("{}: changed since it was planned", file.display()))
                && e.contains(&want)
                && e.contains("plan the changed inputs again"),
            "{e}"
        );
    }
    assert!(
        fails[0]["error"]
            .as_str()
            .unwrap()
            .contains(&format!("now: {} bytes", n + 16)),
        "{fails:?}"
    );
    assert_eq!(
        dataset_shapes(&out).keys().collect::<Vec<_>>(),
        ["cube_soup.obj"]
    );
    // Restored (content and modification time), both are done by the next run.
    fs::write(&grown, &original).unwrap();
    fs::File::options()
        .append(true)
        .open(&grown)
        .unwrap()
        .set_modified(planned_mtime_of(&out, "disk.obj"))
        .unwrap();
    set_mtime(planned_mtime);
    ok(run(&["-o", o, "--progress", "quiet"], &[]));
    assert_eq!(dataset_shapes(&out).len(), 3);
}

/// The modification time plan.json recorded for shape `id`.
fn planned_mtime_of(out: &Path, id: &str) -> std::time::SystemTime {
    let p: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    let s = p["shapes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["id"] == id)
        .unwrap();
    std::time::UNIX_EPOCH + Duration::from_nanos(s["mtime_ns"].as_u64().unwrap())
}

/// Issue 22, case 2: a shape that failed (its file missing), retried by a rank run after
/// `finalize`, landed in a new shard while `manifest.json` kept saying `"failed": 1` and
/// status said finalized. A run now removes the manifest; status says so; finalize again
/// folds the late shape in. A stale manifest (older generator) is reported as stale, and
/// finalize refuses while a rank is running, also with --allow-partial.
#[test]
fn a_rank_run_after_finalize_invalidates_the_manifest_and_finalize_folds_it_in() {
    let dir = tempfile::tempdir().unwrap();
    let inputs = dir.path().join("in");
    fs::create_dir(&inputs).unwrap();
    let names_in = ["cube_soup", "disk", "hemisphere", "torus3_in"];
    for f in names_in {
        fs::copy(
            common::fixture(&format!("topology/{f}.obj")),
            inputs.join(format!("{f}.obj")),
        )
        .unwrap();
    }
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    ok(run(
        &[
            "plan",
            "-i",
            inputs.to_str().unwrap(),
            "--depth",
            "5",
            "--world",
            "2",
            "-o",
            o,
        ],
        &[],
    ));
    let gone = inputs.join("disk.obj");
    let kept = fs::read(&gone).unwrap();
    fs::remove_file(&gone).unwrap();
    let mut owner = None;
    for r in ["0", "1"] {
        let e = run(&["-o", o, "--rank", r, "--progress", "quiet"], &[]);
        match e.status.code() {
            Some(1) => owner = Some(r),
            Some(0) => {}
            _ => panic!("{}", text(&e)),
        }
    }
    let owner = owner.expect("one rank failed the missing file");
    ok(run(&["finalize", o], &[]));
    assert_eq!(manifest(&out)["totals"]["failed"], 1);
    let status = |args: &[&str]| {
        let mut a = vec!["status", o];
        a.extend(args);
        String::from_utf8_lossy(&ok(run(&a, &[])).stdout).into_owned()
    };
    assert!(status(&[]).contains("2 done, 0 running, 0 interrupted, 0 not started; finalized"));
    // The file is back (as planned: same bytes and time); its rank is run again after
    // finalize.
    fs::write(&gone, &kept).unwrap();
    fs::File::options()
        .append(true)
        .open(&gone)
        .unwrap()
        .set_modified(planned_mtime_of(&out, "disk.obj"))
        .unwrap();
    ok(run(&["-o", o, "--rank", owner, "--progress", "quiet"], &[]));
    assert!(!out.join("manifest.json").exists(), "the run removed it");
    let st = status(&[]);
    assert!(st.contains("2 done") && !st.contains("finalized"), "{st}");
    assert!(status(&["--json"]).contains("\"manifest\": \"none\""));
    ok(run(&["finalize", o], &[]));
    let m = manifest(&out);
    assert_eq!(m["totals"]["failed"], 0);
    assert_eq!(m["totals"]["shapes"], names_in.len());
    let c = run(&["check", o], &[]);
    assert_eq!(c.status.code(), Some(0), "{}", text(&c));
    assert!(status(&[]).contains("; finalized"));

    // A manifest that does not match the ranks (as an older gen-dataset left it): stale.
    let current = fs::read(out.join("manifest.json")).unwrap();
    let mut old = manifest(&out);
    old["shards"].as_array_mut().unwrap().pop();
    fs::write(out.join("manifest.json"), old.to_string()).unwrap();
    let st = status(&[]);
    assert!(
        st.contains(
            "manifest.json is STALE (it does not list the committed shard pair points/part-"
        ) && st.contains("run finalize again"),
        "{st}"
    );
    assert!(status(&["--json"]).contains("\"manifest\": \"stale\""));
    fs::write(out.join("manifest.json"), &current).unwrap();

    // While a rank is running, finalize is refused, with --allow-partial too.
    fs::remove_file(out.join("completions/00000")).unwrap();
    let held = serde_json::json!({
        "host": gen_dataset::run::lock::host_name(), "pid": std::process::id(),
        "start_ticks": null, "rank": 0, "world": 2, "since_unix": 1
    })
    .to_string();
    fs::write(out.join("locks/00000.lock"), held).unwrap();
    fs::remove_file(out.join("manifest.json")).unwrap();
    for args in [vec!["finalize", o], vec!["finalize", o, "--allow-partial"]] {
        let e = run(&args, &[]);
        assert_eq!(e.status.code(), Some(2), "{}", text(&e));
        let err = String::from_utf8_lossy(&e.stderr);
        assert!(
            err.contains("rank(s) 0 are running")
                && err.contains(&format!("pid {}", std::process::id())),
            "{err}"
        );
        assert!(!out.join("manifest.json").exists());
    }
}
