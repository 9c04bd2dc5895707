//! Rank locks across hosts: a worker on another host (another UTS namespace, `unshare
//! --uts`, as a replacement pod is) takes over the rank of a worker killed with `kill -9`
//! once the dead worker's lease lapses, and the finished rank equals a single uninterrupted
//! run; a live holder on another host is never taken over, however long it runs.
//!
//! Skipped, loudly, where `unshare --uts` is not permitted (it needs root or a user
//! namespace).

use crate::common;

use common::{assert_same_dataset, bin, text};
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The shortest lease (`--lock-lease 15`), so that a lapse takes 15 s.
const LEASE: u64 = gen_dataset::run::lock::MIN_LEASE_SECS;

/// Whether this process may make UTS namespaces.
fn unshare_permitted() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        let ok = Command::new("unshare")
            .args(["--uts", "sh", "-c", "hostname takeover-probe"])
            .output()
            .is_ok_and(|o| o.status.success());
        if !ok {
            eprintln!(
                "\n*** SKIPPED the takeover tests: `unshare --uts` is not permitted here \
                 (it needs root or user namespaces) ***\n"
            );
        }
        ok
    })
}

/// gen-dataset with `args` in a UTS namespace of its own whose host name is `host`; the
/// process is gen-dataset itself (`unshare` and `sh` exec it), so its pid is the child's.
fn on_host(host: &str, args: &[&str]) -> Command {
    let mut c = Command::new("unshare");
    c.args(["--uts", "sh", "-c", "hostname \"$0\" && exec \"$@\"", host])
        .arg(env!("CARGO_BIN_EXE_gen-dataset"))
        .args(args);
    for k in common::RANK_VARIABLES {
        c.env_remove(k);
    }
    c
}

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "{}", text(&o));
    o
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

/// Waits until `cond` holds while `child` runs (at most 120 s); whether it did.
fn wait_for(child: &mut Child, cond: impl Fn() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(120) {
        if cond() {
            return child.try_wait().unwrap().is_none();
        }
        if child.try_wait().unwrap().is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    false
}

/// The heartbeat age a refusal reports (`its heartbeat is N s old`).
fn reported_age(err: &str) -> u64 {
    let rest = err
        .split("its heartbeat is ")
        .nth(1)
        .unwrap_or_else(|| panic!("no heartbeat age in: {err}"));
    rest.split(' ').next().unwrap().parse().unwrap()
}

#[test]
fn a_worker_on_another_host_takes_over_a_killed_rank_once_its_lease_lapses() {
    if !unshare_permitted() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    ok(bin()
        .args(["plan", "-i", &common::small_fixture_set(), "--depth", "7"])
        .args(["--world", "2", "-o", o])
        .output()
        .unwrap());
    let lease = LEASE.to_string();
    let rank1 = [
        "-o",
        o,
        "--rank",
        "1",
        "--threads",
        "1",
        "--shard-size",
        "1",
        "--lock-lease",
        &lease,
    ];
    // Rank 1 on node-a, one shape per shard, killed once its first shard pair is committed.
    let mut first = on_host("node-a", &rank1)
        .args(["--progress", "quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = first.id();
    let committed = out.join("shapes/part-00001-000.parquet");
    assert!(
        wait_for(&mut first, || committed.exists()),
        "rank 1 ended before its first shard was committed"
    );
    first.kill().unwrap();
    first.wait().unwrap();
    let killed = Instant::now();
    let lock = out.join("locks/00001.lock");
    let left = fs::read_to_string(&lock).unwrap();
    assert!(left.contains("\"host\": \"node-a\""), "{left}");
    assert!(left.contains(&format!("\"lease_secs\": {LEASE}")), "{left}");
    // A replacement on node-b: refused while the dead worker's lease is fresh, with the
    // heartbeat's age and the lease; the lock and the rank's files untouched.
    let shapes_before = names(&out.join("shapes"));
    let refused = on_host("node-b", &rank1).output().unwrap();
    assert_eq!(refused.status.code(), Some(2), "{}", text(&refused));
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        err.contains(&format!(
            "rank 1 is already being processed by pid {pid} on host node-a"
        )) && err.contains(&format!("older than the holder's lease of {LEASE} s")),
        "{err}"
    );
    assert!(reported_age(&err) < LEASE, "{err}");
    assert_eq!(fs::read_to_string(&lock).unwrap(), left);
    assert_eq!(names(&out.join("shapes")), shapes_before);
    // Retried every 2 s, as a Job retries a pod: refused until the lease lapses, then it
    // takes the rank over and completes it, within 90 s of the kill.
    let (taken, after) = loop {
        assert!(
            killed.elapsed() < Duration::from_secs(90),
            "no takeover within 90 s of the kill"
        );
        std::thread::sleep(Duration::from_secs(2));
        let after = killed.elapsed();
        let o = on_host("node-b", &rank1)
            .args(["--progress", "log"])
            .output()
            .unwrap();
        if o.status.success() {
            break (o, after);
        }
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(
            String::from_utf8_lossy(&o.stderr).contains("already being processed"),
            "{}",
            text(&o)
        );
        assert_eq!(
            fs::read_to_string(&lock).unwrap(),
            left,
            "refused, untouched"
        );
    };
    eprintln!(
        "taken over by the attempt started {:.1} s after the kill (lease {LEASE} s)",
        after.as_secs_f64()
    );
    let log = text(&taken);
    assert!(
        log.contains("replaced the stale lock of rank 1 (no heartbeat from host node-a for")
            && log.contains(&format!("more than its {LEASE} s lease"))
            && log.contains(&format!("it was taken by pid {pid} on node-a")),
        "{log}"
    );
    assert!(log.contains("already committed"), "it resumed: {log}");
    // The finished dataset equals a single uninterrupted run.
    ok(bin()
        .args(["-o", o, "--rank", "0", "--progress", "quiet"])
        .output()
        .unwrap());
    ok(bin().args(["finalize", o]).output().unwrap());
    let reference = dir.path().join("reference");
    ok(bin()
        .args(["-i", &common::small_fixture_set(), "--depth", "7"])
        .args(["-o", reference.to_str().unwrap(), "--progress", "quiet"])
        .output()
        .unwrap());
    assert_same_dataset(&out, &reference);
    assert!(names(&out.join("locks")).is_empty(), "locks are released");
    for d in ["points", "shapes"] {
        assert!(names(&out.join(d)).iter().all(|n| !n.ends_with(".tmp")));
    }
    let ok_check = bin().args(["check", o]).output().unwrap();
    assert_eq!(ok_check.status.code(), Some(0), "{}", text(&ok_check));
}

/// Sets the modification time of `path` (a FIFO too: it is not opened) to `t`.
fn set_mtime(path: &Path, t: std::time::SystemTime) {
    let d = t.duration_since(std::time::UNIX_EPOCH).unwrap();
    let times = [
        libc::timespec {
            tv_sec: d.as_secs() as libc::time_t,
            tv_nsec: d.subsec_nanos() as libc::c_long,
        },
        libc::timespec {
            tv_sec: d.as_secs() as libc::time_t,
            tv_nsec: d.subsec_nanos() as libc::c_long,
        },
    ];
    let c = std::ffi::CString::new(path.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid C string and two timespecs.
    let rc = unsafe { libc::utimensat(libc::AT_FDCWD, c.as_ptr(), times.as_ptr(), 0) };
    assert_eq!(rc, 0, "utimensat {path:?}");
}

/// A planned input folder of two shapes: a fixture, then `stall.obj`, planned as an empty
/// file and then replaced by a FIFO with the same size (0) and time, so that the worker
/// that loads it waits in open(2) until the test opens the FIFO's other end: a live
/// holder (its heartbeat thread runs) that stays busy for as long as the test wants.
fn stalling_plan(dir: &Path, out: &Path) -> PathBuf {
    let inputs = dir.join("inputs");
    fs::create_dir_all(&inputs).unwrap();
    fs::copy(common::fixture("topology/disk.obj"), inputs.join("a.obj")).unwrap();
    let stall = inputs.join("stall.obj");
    fs::write(&stall, "").unwrap();
    ok(bin()
        .args(["plan", "-i", inputs.to_str().unwrap(), "--depth", "5"])
        .args(["-o", out.to_str().unwrap()])
        .output()
        .unwrap());
    let planned = fs::metadata(&stall).unwrap().modified().unwrap();
    fs::remove_file(&stall).unwrap();
    let c = std::ffi::CString::new(stall.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a valid C string.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o644) }, 0, "mkfifo");
    set_mtime(&stall, planned);
    stall
}

/// Releases a worker waiting in open(2) on the FIFO `stall` (see [`stalling_plan`]).
fn release(stall: &Path) {
    use std::os::unix::fs::OpenOptionsExt;
    let planned = fs::metadata(stall).unwrap().modified().unwrap();
    let empty = stall.with_extension("empty");
    fs::write(&empty, "").unwrap();
    set_mtime(&empty, planned);
    // Opened before the rename, while the worker waits as its reader (so O_NONBLOCK
    // succeeds); closed after it.
    let writer = fs::OpenOptions::new()
        .write(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(stall)
        .unwrap();
    fs::rename(&empty, stall).unwrap();
    drop(writer);
}

/// The holder's process, killed if the test fails before it ends (it would wait on the
/// FIFO for ever).
struct Holder(Child);

impl std::ops::Deref for Holder {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl std::ops::DerefMut for Holder {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Holder {
    fn wait_with_output(mut self) -> Output {
        use std::io::Read;
        let mut err = Vec::new();
        self.0.stderr.take().unwrap().read_to_end(&mut err).unwrap();
        let status = self.0.wait().unwrap();
        Output {
            status,
            stdout: Vec::new(),
            stderr: err,
        }
    }
}

impl Drop for Holder {
    fn drop(&mut self) {
        if self.0.try_wait().ok().flatten().is_none() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// Runs a worker that must be refused at once; one still running after 30 s took the
/// rank over (and waits on the FIFO): killed, and the test fails saying so.
fn attempt(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            let o = child.wait_with_output().unwrap();
            panic!(
                "a worker on node-b was not refused: it took the rank over from the live \
                 holder\n{}",
                text(&o)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

#[test]
fn a_live_holder_on_another_host_is_never_taken_over() {
    if !unshare_permitted() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = out.to_str().unwrap();
    let stall = stalling_plan(dir.path(), &out);
    let lease = LEASE.to_string();
    let args = ["-o", o, "--threads", "1", "--shard-size", "1"];
    let mut holder = Holder(
        on_host("node-a", &args)
            .args(["--lock-lease", &lease, "--progress", "quiet"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let lock = out.join("locks/00000.lock");
    assert!(
        wait_for(&mut holder, || out
            .join("shapes/part-00000-000.parquet")
            .exists()),
        "the holder ended before its first shard was committed"
    );
    let held = fs::read_to_string(&lock).unwrap();
    let since = Instant::now();
    // Workers on node-b, every 3 s over more than three of the holder's leases: every one
    // is refused, each sees a heartbeat younger than the lease, and the lock is the
    // holder's throughout.
    let mut attempts = 0;
    while since.elapsed() < Duration::from_secs(3 * LEASE + LEASE / 2) {
        std::thread::sleep(Duration::from_secs(3));
        let o = attempt(on_host("node-b", &args));
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(&format!(
                "rank 0 is already being processed by pid {} on host node-a",
                holder.id()
            )),
            "{err}"
        );
        assert!(reported_age(&err) < LEASE, "{err}");
        assert_eq!(fs::read_to_string(&lock).unwrap(), held);
        assert!(holder.try_wait().unwrap().is_none(), "the holder is live");
        attempts += 1;
    }
    assert!(attempts >= 15, "{attempts} attempts");
    // The holder's stalled shape is released: the planned empty file (same size and time)
    // replaces the FIFO for later opens, and the FIFO's other end is opened and closed,
    // so the open that waits reads an empty file too. The holder ends normally, its lock
    // never lost.
    release(&stall);
    let done = holder.wait_with_output();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(!err.contains("lost the lock"), "{}", text(&done));
    assert!(matches!(done.status.code(), Some(0 | 1)), "{}", text(&done));
    assert!(out.join("completions/00000").is_file());
    assert!(names(&out.join("locks")).is_empty(), "the lock is released");
}

#[test]
fn a_lease_shorter_than_three_heartbeats_is_refused() {
    let o = bin()
        .args(["--lock-lease", "5", "-o", "never-written"])
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("--lock-lease")
            && err.contains("5 s is too short: at least 15 s, three heartbeats of 5 s"),
        "{err}"
    );
    assert!(!Path::new("never-written").exists());
}
