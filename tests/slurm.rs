//! On a real single-node Slurm cluster started by this test (scripts/ci/slurm-up.sh):
//! plan, a 4-task array through the project's own scripts/slurm/submit.sh and sbatch
//! script, finalize (afterok), and the dataset equals a single-process run shape by shape;
//! a second call has nothing to do; an interrupted rank is resubmitted alone.
//!
//! Skipped, loudly, only when Slurm is not installed (`sinfo` not found); .ci/run installs it.

use crate::common;

use common::{assert_same_dataset, dataset_shapes};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn installed(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .output()
        .is_ok_and(|o| o.status.success())
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The cluster of this test; stopped (by its recorded PIDs) when dropped.
struct Cluster {
    dir: PathBuf,
    conf: PathBuf,
}

impl Cluster {
    fn start(dir: &Path) -> Cluster {
        let (a, b) = (free_port(), free_port());
        let o = Command::new(repo().join("scripts/ci/slurm-up.sh"))
            .arg(dir)
            .env("SLURM_CI_CTLD_PORT", a.to_string())
            .env("SLURM_CI_SLURMD_PORT", b.to_string())
            .output()
            .expect("slurm-up.sh runs");
        let c = Cluster {
            dir: dir.to_path_buf(),
            conf: dir.join("slurm.conf"),
        };
        assert!(o.status.success(), "slurm-up.sh failed: {}", text(&o));
        c
    }

    fn cmd(&self, program: impl AsRef<std::ffi::OsStr>) -> Command {
        let mut c = Command::new(program);
        c.env("SLURM_CONF", &self.conf);
        for k in [
            "SLURM_ARRAY_TASK_ID",
            "RANK",
            "WORLD_SIZE",
            "JOB_COMPLETION_INDEX",
        ] {
            c.env_remove(k);
        }
        c
    }

    /// Waits until none of `jobs` is queued or running.
    fn wait(&self, jobs: &[&str]) {
        let start = Instant::now();
        loop {
            let o = self
                .cmd("squeue")
                .args(["-h", "-j", &jobs.join(",")])
                .output()
                .unwrap();
            if o.status.success() && o.stdout.iter().all(|b| b.is_ascii_whitespace()) {
                return;
            }
            assert!(
                start.elapsed() < Duration::from_secs(300),
                "jobs {jobs:?} did not end: {}",
                text(&o)
            );
            std::thread::sleep(Duration::from_millis(300));
        }
    }

    /// `(array task id or "-", JobState)` of every record of `job`.
    fn states(&self, job: &str) -> Vec<(String, String)> {
        let o = self
            .cmd("scontrol")
            .args(["-o", "show", "job", job])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| {
                let field = |k: &str| {
                    l.split_whitespace()
                        .find_map(|f| f.strip_prefix(k))
                        .unwrap_or("-")
                        .to_string()
                };
                (field("ArrayTaskId="), field("JobState="))
            })
            .collect()
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        let _ = Command::new(repo().join("scripts/ci/slurm-down.sh"))
            .arg(&self.dir)
            .output();
    }
}

/// Runs scripts/slurm/submit.sh and returns its `key=value` lines.
fn submit(c: &Cluster, cwd: &Path, out: &Path, args: &[&str]) -> Vec<(String, String)> {
    submit_with(c, cwd, out, args, &[])
}

/// [`submit`] with extra environment variables (`SBATCH_HOLD=1`: every job held).
fn submit_with(
    c: &Cluster,
    cwd: &Path,
    out: &Path,
    args: &[&str],
    env: &[(&str, &str)],
) -> Vec<(String, String)> {
    let o = c
        .cmd(repo().join("scripts/slurm/submit.sh"))
        .arg(out)
        .arg("4")
        .args(args)
        .env("GEN_DATASET_BIN", env!("CARGO_BIN_EXE_gen-dataset"))
        .envs(env.iter().copied())
        .current_dir(cwd)
        .output()
        .unwrap();
    assert!(o.status.success(), "submit.sh: {}", text(&o));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

fn get<'a>(kv: &'a [(String, String)], k: &str) -> &'a str {
    kv.iter()
        .find(|(a, _)| a == k)
        .map(|(_, v)| v.as_str())
        .unwrap_or_else(|| panic!("submit.sh printed no {k}= line: {kv:?}"))
}

/// One cluster at a time: the tests of this file share the machine's two CPUs.
static ONE_CLUSTER: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn slurm_installed(test: &str) -> bool {
    let ok = installed("sinfo") && installed("slurmctld") && installed("munged");
    if !ok {
        eprintln!(
            "\n*** SKIPPED {test}: Slurm is not installed \
             (apt-get install slurmctld slurmd slurm-client munge; .ci/run does it) ***\n"
        );
    }
    ok
}

#[test]
fn four_task_array_on_a_real_slurm_cluster_equals_a_single_process_run() {
    if !slurm_installed("four_task_array_on_a_real_slurm_cluster") {
        return;
    }
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let cluster = Cluster::start(&dir.path().join("slurm"));
    let input = common::small_fixture_set();
    let input = input.as_str();
    let bin = env!("CARGO_BIN_EXE_gen-dataset");

    let reference = dir.path().join("reference");
    let o = Command::new(bin)
        .args(["-i", input, "--depth", "5", "--progress", "quiet", "-o"])
        .arg(&reference)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));

    let out = dir.path().join("dataset");
    let kv = submit(
        &cluster,
        dir.path(),
        &out,
        &["--input", input, "--depth", "5"],
    );
    let (array, fin) = (get(&kv, "array_job"), get(&kv, "finalize_job"));
    assert_eq!(get(&kv, "array"), "0-3");
    cluster.wait(&[array, fin]);
    let tasks = cluster.states(array);
    let mut ids: Vec<&str> = tasks.iter().map(|(a, _)| a.as_str()).collect();
    ids.sort();
    assert_eq!(ids, ["0", "1", "2", "3"], "{tasks:?}");
    assert!(tasks.iter().all(|(_, s)| s == "COMPLETED"), "{tasks:?}");
    assert_eq!(cluster.states(fin)[0].1, "COMPLETED");
    // One log per task, named with %A_%a, each rank from the environment.
    let logs = PathBuf::from(format!("{}.logs", out.display()));
    for r in 0..4 {
        let log = fs::read_to_string(logs.join(format!("gen-dataset-{array}_{r}.out")))
            .unwrap_or_else(|e| panic!("log of task {r}: {e}"));
        assert!(
            log.contains(&format!("rank {r} of 4 (rank from SLURM_ARRAY_TASK_ID={r}")),
            "{log}"
        );
    }
    // The finalize job wrote the manifest: 4 ranks, every planned shape exactly once,
    // the same rows as one process.
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    let want: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(reference.join("manifest.json")).unwrap())
            .unwrap();
    assert_eq!(m["world"], 4);
    assert_eq!(m["partial"], false);
    assert_eq!(m["totals"], want["totals"]);
    let plan: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("plan.json")).unwrap()).unwrap();
    let planned: Vec<&str> = plan["shapes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["id"].as_str().unwrap())
        .collect();
    let got = dataset_shapes(&out);
    assert_eq!(got.keys().map(String::as_str).collect::<Vec<_>>(), planned);
    assert_same_dataset(&out, &reference);
    let ranks_with_shards: std::collections::BTreeSet<String> = m["shards"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["points"].as_str().unwrap()[12..17].to_string())
        .collect();
    assert_eq!(
        ranks_with_shards.len(),
        4,
        "every rank wrote: {ranks_with_shards:?}"
    );

    // A second call has nothing to do.
    let kv = submit(
        &cluster,
        dir.path(),
        &out,
        &["--input", input, "--depth", "5"],
    );
    assert_eq!(get(&kv, "nothing_to_do"), "1");

    // Rank 2 loses its completion marker and a shard pair (as if killed): only it is resubmitted.
    let shard = m["shards"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["shapes"].as_str().unwrap().to_string())
        .find(|s| s.contains("part-00002-"))
        .unwrap();
    fs::remove_file(out.join(&shard)).unwrap();
    fs::remove_file(out.join("completions/00002")).unwrap();
    let kv = submit(
        &cluster,
        dir.path(),
        &out,
        &["--input", input, "--depth", "5"],
    );
    assert_eq!(get(&kv, "array"), "2");
    let (array, fin) = (get(&kv, "array_job"), get(&kv, "finalize_job"));
    cluster.wait(&[array, fin]);
    let tasks = cluster.states(array);
    assert_eq!(tasks, [("2".to_string(), "COMPLETED".to_string())]);
    assert_eq!(cluster.states(fin)[0].1, "COMPLETED");
    assert_same_dataset(&out, &reference);
    let m2: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m2["totals"], want["totals"]);
    drop(cluster);
}

/// `key=value` of every line of OUT/slurm/jobs (kind, job id, ranks, time).
fn recorded_jobs(out: &Path) -> Vec<String> {
    fs::read_to_string(out.join("slurm/jobs"))
        .unwrap_or_default()
        .lines()
        .map(String::from)
        .collect()
}

/// The tasks of `job` that squeue lists as `state`.
fn tasks_in(c: &Cluster, job: &str, state: &str) -> usize {
    let o = c
        .cmd("squeue")
        .args(["-h", "-r", "-j", job, "-o", "%T"])
        .output()
        .unwrap();
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter(|l| l.trim() == state)
        .count()
}

/// Issue 22, cases 3 and 4: `submit.sh` called again while tasks were pending (or running
/// but not yet holding their locks) resubmitted them, and it could not resume once a file
/// had been added to the input folder (it re-planned and was refused). Now it records its
/// jobs in OUT/slurm/jobs, asks squeue about them and submits nothing Slurm already has;
/// the plan on disk is reused.
#[test]
fn a_second_submit_while_tasks_are_pending_or_running_submits_nothing() {
    if !slurm_installed("a_second_submit_while_tasks_are_pending_or_running") {
        return;
    }
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let cluster = Cluster::start(&dir.path().join("slurm"));
    // A private copy of the fixture set, so that a file can be added to it later.
    let input_root = dir.path().join("in");
    fs::create_dir_all(&input_root).unwrap();
    for sub in ["classic", "garments", "gltf", "topology"] {
        let o = Command::new("cp")
            .arg("-r")
            .arg(common::fixture(sub))
            .arg(input_root.join(sub))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    let input = format!("{}/[cgt]*/**/*", input_root.display());
    let input = input.as_str();
    let bin = env!("CARGO_BIN_EXE_gen-dataset");
    let reference = dir.path().join("reference");
    let o = Command::new(bin)
        .args(["-i", input, "--depth", "5", "--progress", "quiet", "-o"])
        .arg(&reference)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("dataset");
    let args = ["--input", input, "--depth", "5"];

    // 1. Every job held: all four tasks and the finalize job are pending.
    let kv = submit_with(&cluster, dir.path(), &out, &args, &[("SBATCH_HOLD", "1")]);
    let (array, fin) = (
        get(&kv, "array_job").to_string(),
        get(&kv, "finalize_job").to_string(),
    );
    assert_eq!(get(&kv, "array"), "0-3");
    assert_eq!(tasks_in(&cluster, &array, "PENDING"), 4);
    assert_eq!(recorded_jobs(&out).len(), 2, "{:?}", recorded_jobs(&out));
    // 2. Called again while they are pending: nothing is submitted.
    let kv = submit(&cluster, dir.path(), &out, &args);
    assert_eq!(get(&kv, "nothing_to_do"), "1", "{kv:?}");
    assert_eq!(get(&kv, "active"), "0-3");
    assert!(kv.iter().all(|(k, _)| k != "array_job"), "{kv:?}");
    assert_eq!(recorded_jobs(&out).len(), 2, "{:?}", recorded_jobs(&out));
    // 3. Released; called again as soon as a task runs (before or after it took its lock).
    for job in [&array, &fin] {
        let o = cluster
            .cmd("scontrol")
            .args(["release", job])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    let start = Instant::now();
    while tasks_in(&cluster, &array, "RUNNING") == 0 && tasks_in(&cluster, &array, "PENDING") > 0 {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no task started"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let kv = submit(&cluster, dir.path(), &out, &args);
    assert!(kv.iter().all(|(k, _)| k != "array_job"), "{kv:?}");
    assert_eq!(recorded_jobs(&out).len(), 2, "{:?}", recorded_jobs(&out));
    cluster.wait(&[&array, &fin]);
    // Every rank ran exactly once, in the first array; the finalize job ran once.
    let tasks = cluster.states(&array);
    assert_eq!(tasks.len(), 4, "{tasks:?}");
    assert!(tasks.iter().all(|(_, s)| s == "COMPLETED"), "{tasks:?}");
    assert_eq!(cluster.states(&fin)[0].1, "COMPLETED");
    let logs: Vec<String> = fs::read_dir(format!("{}.logs", out.display()))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.contains("finalize"))
        .collect();
    assert_eq!(logs.len(), 4, "{logs:?}");
    assert_same_dataset(&out, &reference);
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["partial"], false);

    // 4. A file added to the input folder after planning: the plan on disk is reused, and
    // an interrupted rank is resumed under it.
    fs::copy(
        input_root.join("topology/disk.obj"),
        input_root.join("topology/added_later.obj"),
    )
    .unwrap();
    let plan_before = fs::read(out.join("plan.json")).unwrap();
    let shard = m["shards"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["shapes"].as_str().unwrap().to_string())
        .find(|s| s.contains("part-00001-"))
        .unwrap();
    fs::remove_file(out.join(&shard)).unwrap();
    fs::remove_file(out.join("completions/00001")).unwrap();
    let kv = submit(&cluster, dir.path(), &out, &args);
    assert_eq!(get(&kv, "array"), "1");
    let (array, fin) = (
        get(&kv, "array_job").to_string(),
        get(&kv, "finalize_job").to_string(),
    );
    cluster.wait(&[&array, &fin]);
    assert_eq!(cluster.states(&fin)[0].1, "COMPLETED");
    assert_eq!(fs::read(out.join("plan.json")).unwrap(), plan_before);
    assert_same_dataset(&out, &reference);
    // And once everything is done, a further call has nothing to do.
    let kv = submit(&cluster, dir.path(), &out, &args);
    assert_eq!(get(&kv, "nothing_to_do"), "1");
    drop(cluster);
}

/// Issue 36: a completed rank's failed shapes were never retried by `submit.sh` (it submits
/// only incomplete ranks). Now `--retry-failed` submits the completed ranks with failures
/// too; without it, a finalized dataset with failures has nothing to do.
#[test]
fn retry_failed_resubmits_the_completed_ranks_with_failed_shapes() {
    if !slurm_installed("retry_failed_resubmits_the_completed_ranks_with_failed_shapes") {
        return;
    }
    let _one = ONE_CLUSTER.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let cluster = Cluster::start(&dir.path().join("slurm"));
    let input_root = dir.path().join("in");
    fs::create_dir_all(&input_root).unwrap();
    for sub in ["classic", "garments", "gltf", "topology"] {
        let o = Command::new("cp")
            .arg("-r")
            .arg(common::fixture(sub))
            .arg(input_root.join(sub))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", text(&o));
    }
    let input = format!("{}/[cgt]*/**/*", input_root.display());
    let bin = env!("CARGO_BIN_EXE_gen-dataset");
    let reference = dir.path().join("reference");
    let o = Command::new(bin)
        .args(["-i", &input, "--depth", "5", "--progress", "quiet", "-o"])
        .arg(&reference)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.path().join("dataset");
    let o = Command::new(bin)
        .args(["plan", "-i", &input, "--depth", "5", "--world", "4", "-o"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", text(&o));
    // A planned file is away while the ranks run (a mount that was missing): its shape
    // fails at load, its rank completes with the failure listed, finalize runs.
    let file = input_root.join("topology/disk.obj");
    let away = dir.path().join("disk.obj.away");
    fs::rename(&file, &away).unwrap();
    let kv = submit(&cluster, dir.path(), &out, &[]);
    assert_eq!(get(&kv, "array"), "0-3");
    let (array, fin) = (get(&kv, "array_job"), get(&kv, "finalize_job"));
    cluster.wait(&[array, fin]);
    assert!(
        cluster.states(array).iter().all(|(_, s)| s == "COMPLETED"),
        "{:?}",
        cluster.states(array)
    );
    assert_eq!(cluster.states(fin)[0].1, "COMPLETED");
    let failed: Vec<String> = (0..4)
        .map(|r| format!("{r}"))
        .filter(|r| {
            let f = out.join(format!("failures/{:05}.jsonl", r.parse::<u32>().unwrap()));
            !fs::read_to_string(f).unwrap().trim().is_empty()
        })
        .collect();
    assert_eq!(failed.len(), 1, "one rank has the failed shape: {failed:?}");
    let rank = failed[0].clone();
    // Restored (the same bytes and time: rename keeps them). Without --retry-failed nothing
    // is submitted: every rank is complete and the manifest describes them.
    fs::rename(&away, &file).unwrap();
    let kv = submit(&cluster, dir.path(), &out, &[]);
    assert_eq!(get(&kv, "nothing_to_do"), "1", "{kv:?}");
    // With it, only the rank with the failure runs again, and the dataset is whole.
    let kv = submit(&cluster, dir.path(), &out, &["--retry-failed"]);
    assert_eq!(get(&kv, "array"), rank, "{kv:?}");
    let (array, fin) = (get(&kv, "array_job"), get(&kv, "finalize_job"));
    cluster.wait(&[array, fin]);
    assert_eq!(cluster.states(array), [(rank.clone(), "COMPLETED".into())]);
    assert_eq!(cluster.states(fin)[0].1, "COMPLETED");
    let m: serde_json::Value =
        serde_json::from_str(&fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["failures"].as_array().map(Vec::len), Some(0), "{m}");
    assert_same_dataset(&out, &reference);
    // Nothing failed any more: --retry-failed has nothing to do either.
    let kv = submit(&cluster, dir.path(), &out, &["--retry-failed"]);
    assert_eq!(get(&kv, "nothing_to_do"), "1", "{kv:?}");
    drop(cluster);
}
