//! One live worker per rank: the lock file `OUT/locks/RRRRR.lock` with the holder's host, pid and lease, stale-lock detection, and the holder's watch over its lock.
//!
//! A lock is created atomically with its content (written to a temporary file, then
//! hard-linked to the lock name, which fails if the lock exists). The holder keeps the file
//! open and rewrites its (unchanged) content every [`HEARTBEAT`]: the write sets the
//! file's modification time by the file system's clock (on NFS, the server's), never by
//! the holder's. It removes the file when done.
//!
//! A lock is stale, and is taken over, when:
//! - its host is this host and its pid is not running (or is a zombie, or is another
//!   process that reused the pid: the start time differs); or
//! - its host is another host and its heartbeat is older than the holder's lease (recorded
//!   in the lock; [`DEFAULT_LEASE`] unless `--lock-lease`, [`LEGACY_LEASE`] for a lock
//!   without one). The age is measured on the file system's clock too: the modification
//!   time of a probe file just created next to the lock, minus the lock's. Clock skew
//!   between nodes does not enter.
//!
//! The holder notices when the lock is no longer its own at every heartbeat and every
//! [`LockWatch::check`], which the run calls before each commit; it then stops. Not its own:
//! removed, replaced by another worker's (the path no longer names the file it created), or
//! expired: its last heartbeat that reached the file system started more than
//! [`holder_deadline`] (two thirds of the lease) ago. A holder thus stops committing a third
//! of the lease before another host may take the rank over (docs/DISTRIBUTED.md argues it).

use serde::{Deserialize, Serialize};
use std::fs;
use std::io::{self, Write};
use std::os::unix::fs::{FileExt, MetadataExt};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// How often a holder refreshes its lock.
pub const HEARTBEAT: Duration = Duration::from_secs(5);
/// The lease of a lock: a lock of another host whose heartbeat is older than its holder's
/// lease is stale. `--lock-lease` sets it per worker.
pub const DEFAULT_LEASE: Duration = Duration::from_secs(30);
/// The shortest lease, in seconds: three heartbeats, so that a holder whose deadline is two
/// thirds of the lease may miss one heartbeat without stopping.
pub const MIN_LEASE_SECS: u64 = 15;
/// The lease of a lock file that records none (written by a gen-dataset before leases,
/// whose holders neither beat every 5 s nor stop at a deadline).
pub const LEGACY_LEASE: Duration = Duration::from_secs(600);

/// How long after the start of its last heartbeat that reached the file system a holder
/// goes on committing: two thirds of `lease`. The last third is the margin for a check
/// before a commit and the commit it guards (a rename), so that a holder never commits
/// after another host may have taken the rank over.
pub fn holder_deadline(lease: Duration) -> Duration {
    lease * 2 / 3
}

/// What a lock file says about its holder.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Holder {
    /// Host name of the holder.
    pub host: String,
    /// Process id on that host.
    pub pid: u32,
    /// Start time of the process in clock ticks since boot (Linux), to tell pid reuse.
    pub start_ticks: Option<u64>,
    /// Rank held.
    pub rank: u32,
    /// World size of the holder.
    pub world: u32,
    /// Unix seconds when the lock was taken.
    pub since_unix: u64,
    /// The holder's lease in seconds: another host may take the lock over once its
    /// heartbeat is older. Absent in locks of older versions ([`LEGACY_LEASE`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lease_secs: Option<u64>,
}

impl Holder {
    /// The lease another host must wait out: the recorded one, else [`LEGACY_LEASE`].
    pub fn lease(&self) -> Duration {
        self.lease_secs.map_or(LEGACY_LEASE, Duration::from_secs)
    }
}

/// State of a rank's lock.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum LockState {
    /// No lock file.
    Free,
    /// Held by a live worker (or one on another host with a fresh heartbeat).
    Live(Holder),
    /// Left by a worker that is gone; the reason says how that was decided.
    Stale(Holder, String),
    /// The file exists but cannot be parsed.
    Unreadable(String),
}

/// Errors of locking.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live worker holds the rank.
    #[error(
        "{path}: rank {rank} is already being processed by pid {pid} on host {host} (since unix time {since}){detail}; \
         two workers must not write one rank. If that worker is really gone, remove the lock file"
    )]
    Held {
        /// The lock file.
        path: PathBuf,
        /// Rank.
        rank: u32,
        /// Holder's pid.
        pid: u32,
        /// Holder's host.
        host: String,
        /// When it took the lock.
        since: u64,
        /// For a holder on another host: its heartbeat's age and lease.
        detail: String,
    },
    /// The lock file could not be created, read or removed.
    #[error("{path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        message: String,
    },
    /// This worker's lock is no longer its own.
    #[error(
        "{path}: this worker lost the lock of rank {rank} ({why}); it stops without committing \
         anything more, since another worker may be writing the rank now. See `gen-dataset status` \
         and rerun the rank if no worker runs it"
    )]
    Lost {
        /// The lock file.
        path: PathBuf,
        /// Rank.
        rank: u32,
        /// What happened to the lock.
        why: String,
    },
}

/// A held rank lock; released (the file removed) when dropped.
#[derive(Debug)]
pub struct RankLock {
    path: PathBuf,
    holder: Holder,
    /// A stale lock that was replaced, with the reason.
    pub replaced: Option<(Holder, String)>,
    watch: LockWatch,
    stop: Option<mpsc::Sender<()>>,
    heartbeat: Option<JoinHandle<()>>,
}

/// The holder's view of its lock: the file it created (kept open), and whether the lock is
/// still that file. Cheap to clone; shared with the heartbeat thread and the writer.
#[derive(Clone, Debug)]
pub struct LockWatch(Arc<Watched>);

#[derive(Debug)]
struct Watched {
    path: PathBuf,
    rank: u32,
    file: fs::File,
    content: Vec<u8>,
    /// (device, inode) of the file this worker created.
    id: (u64, u64),
    /// This worker's lease.
    lease: Duration,
    /// When the last heartbeat that reached the file system started (the lock's creation
    /// at first): the file system set the lock's time at or after this instant.
    last_beat: Mutex<Instant>,
    /// Why the lock was lost, once it was noticed.
    lost: Mutex<Option<String>>,
}

impl LockWatch {
    /// Ok while the lock file is still the one this worker created and its last heartbeat
    /// that reached the file system started less than [`holder_deadline`] ago; otherwise
    /// (or once the heartbeat noticed it) [`LockError::Lost`], for good. A file system
    /// error that leaves the question open (a transient NFS error) is not a loss, but
    /// while errors last no heartbeat reaches the file system and the deadline passes.
    pub fn check(&self) -> Result<(), LockError> {
        let w = &self.0;
        let mut lost = w.lost.lock().expect("not poisoned");
        if lost.is_none() {
            *lost = self.why_lost().or_else(|| self.expired());
        }
        match &*lost {
            None => Ok(()),
            Some(why) => Err(LockError::Lost {
                path: w.path.clone(),
                rank: w.rank,
                why: why.clone(),
            }),
        }
    }

    fn why_lost(&self) -> Option<String> {
        let w = &self.0;
        match fs::metadata(&w.path) {
            Ok(m) if (m.dev(), m.ino()) == w.id => None,
            Ok(_) => Some(match inspect(&w.path) {
                LockState::Live(h) | LockState::Stale(h, _) => {
                    format!("it was taken over by pid {} on host {}", h.pid, h.host)
                }
                _ => "the lock file was replaced".to_string(),
            }),
            Err(e) if e.kind() == io::ErrorKind::NotFound => {
                Some("the lock file was removed".to_string())
            }
            Err(_) => None,
        }
    }

    /// Why the lock is no longer this worker's to commit under, by its own clock: its last
    /// heartbeat that reached the file system is too old (measured last, after the file
    /// system calls of the check, so that the time they took counts).
    fn expired(&self) -> Option<String> {
        let w = &self.0;
        let since = w.last_beat.lock().expect("not poisoned").elapsed();
        let deadline = holder_deadline(w.lease);
        (since > deadline).then(|| {
            format!(
                "no heartbeat reached the file system for {:.1} s, more than {} s (two thirds of \
                 its {} s lease): another host may take the rank over once the lease lapses",
                since.as_secs_f64(),
                deadline.as_secs(),
                w.lease.as_secs()
            )
        })
    }

    /// One heartbeat: unless the lock was lost, rewrites the file's unchanged content so
    /// that the file system sets its modification time. Only a write and sync that both
    /// succeed renew the holder's deadline.
    fn beat(&self) -> Result<(), LockError> {
        self.check()?;
        let w = &self.0;
        let started = Instant::now();
        let written = w
            .file
            .write_all_at(&w.content, 0)
            .and_then(|_| w.file.sync_data());
        if written.is_ok() {
            *w.last_beat.lock().expect("not poisoned") = started;
        }
        Ok(())
    }
}

/// The lock file of `rank` in dataset `root`.
pub fn lock_path(root: &Path, rank: u32) -> PathBuf {
    root.join("locks").join(format!("{rank:05}.lock"))
}

/// This machine's host name.
pub fn host_name() -> String {
    fs::read_to_string("/proc/sys/kernel/hostname")
        .ok()
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok().filter(|s| !s.is_empty()))
        .unwrap_or_else(|| "unknown-host".into())
}

/// Start time (clock ticks since boot) of a running, non-zombie process; `None` when it is
/// not running. `Some(None)` when it runs but the start time is unknown.
fn process_start(pid: u32) -> Option<Option<u64>> {
    let stat = match fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => s,
        Err(_) => {
            // Without /proc (not Linux) liveness cannot be checked: assume alive.
            return if Path::new("/proc/self/stat").exists() {
                None
            } else {
                Some(None)
            };
        }
    };
    let after = stat.rsplit_once(')').map(|(_, r)| r)?;
    let fields: Vec<&str> = after.split_whitespace().collect();
    if fields.first() == Some(&"Z") || fields.first() == Some(&"X") {
        return None;
    }
    Some(fields.get(19).and_then(|s| s.parse().ok()))
}

fn now_unix() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}

fn io_err(path: &Path, what: &str, e: io::Error) -> LockError {
    LockError::Io {
        path: path.to_path_buf(),
        message: format!("{what}: {e}"),
    }
}

/// The file system's current time where `lock` lives: the modification time of a probe
/// file created next to it (then removed). Falls back to this machine's clock when the
/// probe cannot be made (a read-only folder).
fn fs_now(lock: &Path) -> SystemTime {
    let dir = lock.parent().unwrap_or(Path::new("."));
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    let probe = dir.join(format!(".clock.{}.{nanos}.tmp", std::process::id()));
    let t = fs::File::create(&probe)
        .and_then(|f| f.write_all_at(b"t", 0).and_then(|_| f.metadata()))
        .and_then(|m| m.modified());
    let _ = fs::remove_file(&probe);
    t.unwrap_or_else(|_| SystemTime::now())
}

/// Reads a lock file: its text and modification time from one open file (on NFS, the
/// open revalidates the cached attributes: close-to-open consistency).
fn read_lock(path: &Path) -> io::Result<(String, Option<SystemTime>)> {
    let mut file = fs::File::open(path)?;
    let mut text = String::new();
    io::Read::read_to_string(&mut file, &mut text)?;
    let modified = file.metadata().and_then(|m| m.modified()).ok();
    Ok((text, modified))
}

/// Age of a lock's heartbeat on the file system's clock (zero when it cannot be told).
fn heartbeat_age(path: &Path, modified: Option<SystemTime>) -> Duration {
    modified
        .and_then(|t| fs_now(path).duration_since(t).ok())
        .unwrap_or_default()
}

/// Reads a lock file and judges it.
pub fn inspect(path: &Path) -> LockState {
    let (text, modified) = match read_lock(path) {
        Ok(t) => t,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return LockState::Free,
        Err(e) => return LockState::Unreadable(e.to_string()),
    };
    let holder: Holder = match serde_json::from_str(&text) {
        Ok(h) => h,
        Err(e) => return LockState::Unreadable(e.to_string()),
    };
    if holder.host == host_name() {
        match process_start(holder.pid) {
            None => {
                let why = format!("pid {} is not running on {}", holder.pid, holder.host);
                LockState::Stale(holder, why)
            }
            Some(Some(t)) if holder.start_ticks.is_some_and(|s| s != t) => {
                let why = format!(
                    "pid {} on {} is another process now (its start time differs)",
                    holder.pid, holder.host
                );
                LockState::Stale(holder, why)
            }
            Some(_) => LockState::Live(holder),
        }
    } else {
        let age = heartbeat_age(path, modified);
        if age > holder.lease() {
            let why = format!(
                "no heartbeat from host {} for {} s, more than its {} s lease",
                holder.host,
                age.as_secs(),
                holder.lease().as_secs()
            );
            LockState::Stale(holder, why)
        } else {
            LockState::Live(holder)
        }
    }
}

/// What a refusal says about a live holder on another host: how old its heartbeat is and
/// when another host may take over (empty for a holder on this host).
fn lease_detail(path: &Path, h: &Holder) -> String {
    if h.host == host_name() {
        return String::new();
    }
    let age = read_lock(path).map_or_else(|_| Duration::ZERO, |(_, m)| heartbeat_age(path, m));
    format!(
        "; its heartbeat is {} s old, and a worker on another host may take the rank over once \
         it is older than the holder's lease of {} s",
        age.as_secs(),
        h.lease().as_secs()
    )
}

/// Takes the lock of `rank` in dataset `root` for this process with `lease` (at least
/// [`MIN_LEASE_SECS`]), replacing a stale one; refuses when a live worker holds it.
pub fn acquire(root: &Path, rank: u32, world: u32, lease: Duration) -> Result<RankLock, LockError> {
    let lease = lease.max(Duration::from_secs(MIN_LEASE_SECS));
    let path = lock_path(root, rank);
    let dir = path.parent().expect("lock has a folder").to_path_buf();
    fs::create_dir_all(&dir).map_err(|e| io_err(&dir, "cannot create the locks folder", e))?;
    let pid = std::process::id();
    let holder = Holder {
        host: host_name(),
        pid,
        start_ticks: process_start(pid).flatten(),
        rank,
        world,
        since_unix: now_unix(),
        lease_secs: Some(lease.as_secs()),
    };
    let tmp = dir.join(format!(".{rank:05}.lock.{pid}.tmp"));
    let content = (serde_json::to_string_pretty(&holder).expect("serialises") + "\n").into_bytes();
    // Kept open: after the link below it is the lock file, and the heartbeat writes to it.
    let mut file = fs::File::create(&tmp).map_err(|e| io_err(&tmp, "cannot create", e))?;
    let first_beat = Instant::now();
    file.write_all(&content)
        .and_then(|_| file.sync_all())
        .map_err(|e| io_err(&tmp, "cannot write", e))?;
    let meta = file
        .metadata()
        .map_err(|e| io_err(&tmp, "cannot read back", e))?;
    let mut replaced = None;
    let result = (|| {
        for _ in 0..5 {
            match fs::hard_link(&tmp, &path) {
                Ok(()) => return Ok(()),
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io_err(&path, "cannot create the lock", e)),
            }
            let before = fs::read(&path).unwrap_or_default();
            match inspect(&path) {
                LockState::Free => continue,
                LockState::Live(h) => {
                    return Err(LockError::Held {
                        path: path.clone(),
                        rank,
                        detail: lease_detail(&path, &h),
                        pid: h.pid,
                        host: h.host,
                        since: h.since_unix,
                    });
                }
                LockState::Unreadable(why) => {
                    // A lock being written right now is never unreadable (it is linked
                    // complete); an unreadable one is a damaged file.
                    return Err(LockError::Io {
                        path: path.clone(),
                        message: format!(
                            "the lock file is damaged ({why}); remove it if no worker runs rank {rank}"
                        ),
                    });
                }
                LockState::Stale(h, why) => {
                    // Remove it only if it is still the file we judged.
                    if fs::read(&path).unwrap_or_default() != before {
                        continue;
                    }
                    match fs::remove_file(&path) {
                        Ok(()) => {}
                        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                        Err(e) => return Err(io_err(&path, "cannot remove the stale lock", e)),
                    }
                    replaced = Some((h, why));
                }
            }
        }
        Err(LockError::Io {
            path: path.clone(),
            message: "the lock keeps changing hands; is another worker starting on this rank?"
                .into(),
        })
    })();
    let _ = fs::remove_file(&tmp);
    result?;
    let watch = LockWatch(Arc::new(Watched {
        path: path.clone(),
        rank,
        file,
        content,
        id: (meta.dev(), meta.ino()),
        lease,
        last_beat: Mutex::new(first_beat),
        lost: Mutex::new(None),
    }));
    let (tx, rx) = mpsc::channel::<()>();
    let beating = watch.clone();
    let heartbeat = std::thread::Builder::new()
        .name("gen-dataset-lock".into())
        .spawn(move || {
            while let Err(mpsc::RecvTimeoutError::Timeout) = rx.recv_timeout(HEARTBEAT) {
                if beating.beat().is_err() {
                    break; // lost: the run finds out at its next check
                }
            }
        })
        .ok();
    Ok(RankLock {
        path,
        holder,
        replaced,
        watch,
        stop: Some(tx),
        heartbeat,
    })
}

impl RankLock {
    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// What the lock file says.
    pub fn holder(&self) -> &Holder {
        &self.holder
    }

    /// The watch over this lock, for checks before commits ([`LockWatch::check`]).
    pub fn watch(&self) -> LockWatch {
        self.watch.clone()
    }
}

impl Drop for RankLock {
    fn drop(&mut self) {
        drop(self.stop.take());
        if let Some(h) = self.heartbeat.take() {
            let _ = h.join();
        }
        // Remove the file only while it is still ours (also once this worker's deadline
        // passed: until another worker replaces the file, it is ours).
        if self.watch.why_lost().is_none()
            && let Ok(text) = fs::read_to_string(&self.path)
            && serde_json::from_str::<Holder>(&text).is_ok_and(|h| h == self.holder)
        {
            let _ = fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_lock_is_refused_and_released_lock_is_free() {
        let dir = tempfile::tempdir().unwrap();
        let a = acquire(dir.path(), 3, 4, DEFAULT_LEASE).unwrap();
        assert!(a.replaced.is_none());
        assert!(matches!(
            inspect(&lock_path(dir.path(), 3)),
            LockState::Live(_)
        ));
        let e = acquire(dir.path(), 3, 4, DEFAULT_LEASE)
            .unwrap_err()
            .to_string();
        assert!(e.contains("rank 3 is already being processed"), "{e}");
        assert!(e.contains(&format!("pid {}", std::process::id())), "{e}");
        // Other ranks are independent.
        let b = acquire(dir.path(), 2, 4, DEFAULT_LEASE).unwrap();
        drop(a);
        assert_eq!(inspect(&lock_path(dir.path(), 3)), LockState::Free);
        drop(b);
        assert!(acquire(dir.path(), 3, 4, DEFAULT_LEASE).is_ok());
    }

    #[test]
    fn dead_and_reused_pids_are_stale() {
        let dir = tempfile::tempdir().unwrap();
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let path = lock_path(dir.path(), 0);
        fs::create_dir_all(path.parent().unwrap()).unwrap();
        let holder = Holder {
            host: host_name(),
            pid: dead,
            start_ticks: Some(1),
            rank: 0,
            world: 1,
            since_unix: 0,
            lease_secs: None,
        };
        fs::write(&path, serde_json::to_string(&holder).unwrap()).unwrap();
        assert!(matches!(inspect(&path), LockState::Stale(..)));
        // Our own pid with another start time: reused pid, stale.
        let reused = Holder {
            pid: std::process::id(),
            start_ticks: Some(u64::MAX),
            ..holder.clone()
        };
        fs::write(&path, serde_json::to_string(&reused).unwrap()).unwrap();
        assert!(matches!(inspect(&path), LockState::Stale(..)));
        let l = acquire(dir.path(), 0, 1, DEFAULT_LEASE).unwrap();
        let (old, why) = l.replaced.clone().unwrap();
        assert_eq!(old, reused);
        assert!(why.contains("another process"), "{why}");
        // Another host: live while its heartbeat is younger than its lease (the lease in
        // the file, 600 s for a file without one), stale after.
        drop(l);
        let age = |secs: u64| {
            let t = SystemTime::now() - Duration::from_secs(secs);
            let f = fs::File::options().append(true).open(&path).unwrap();
            f.set_modified(t).unwrap();
        };
        let remote = Holder {
            host: "some-other-node".into(),
            lease_secs: Some(20),
            ..holder
        };
        fs::write(&path, serde_json::to_string(&remote).unwrap()).unwrap();
        assert!(matches!(inspect(&path), LockState::Live(_)));
        age(15);
        assert!(matches!(inspect(&path), LockState::Live(_)));
        let e = acquire(dir.path(), 0, 1, DEFAULT_LEASE)
            .unwrap_err()
            .to_string();
        // (Probe times come from the kernel's coarse clock: 14 or 15 s.)
        assert!(
            e.contains("its heartbeat is 15 s old") || e.contains("its heartbeat is 14 s old"),
            "{e}"
        );
        assert!(e.contains("older than the holder's lease of 20 s"), "{e}");
        age(25);
        let LockState::Stale(_, why) = inspect(&path) else {
            panic!("a heartbeat older than the lease is stale")
        };
        assert!(
            why.contains("some-other-node for 2") && why.contains(" s, more than its 20 s lease"),
            "{why}"
        );
        let legacy = Holder {
            lease_secs: None,
            ..remote
        };
        fs::write(&path, serde_json::to_string(&legacy).unwrap()).unwrap();
        age(25);
        assert!(matches!(inspect(&path), LockState::Live(_)));
        age(LEGACY_LEASE.as_secs() + 5);
        assert!(matches!(inspect(&path), LockState::Stale(..)));
        fs::write(&path, "{not json").unwrap();
        assert!(acquire(dir.path(), 0, 1, DEFAULT_LEASE).is_err());
    }

    #[test]
    fn the_holder_notices_a_removed_or_replaced_lock() {
        let dir = tempfile::tempdir().unwrap();
        let l = acquire(dir.path(), 1, 2, DEFAULT_LEASE).unwrap();
        let watch = l.watch();
        assert!(watch.check().is_ok());
        let path = lock_path(dir.path(), 1);
        // Taken over: removed and created again by another worker.
        fs::remove_file(&path).unwrap();
        let other = Holder {
            host: "some-other-node".into(),
            pid: 4242,
            ..l.holder().clone()
        };
        let text = serde_json::to_string(&other).unwrap();
        fs::write(&path, &text).unwrap();
        let e = watch.check().unwrap_err().to_string();
        assert!(e.contains("lost the lock of rank 1"), "{e}");
        assert!(
            e.contains("taken over by pid 4242 on host some-other-node"),
            "{e}"
        );
        // The heartbeat stops and leaves the other worker's file alone, and so does the
        // release.
        assert!(watch.beat().is_err());
        drop(l);
        assert_eq!(fs::read_to_string(&path).unwrap(), text);
        // Removed: lost too.
        let dir = tempfile::tempdir().unwrap();
        let l = acquire(dir.path(), 0, 1, DEFAULT_LEASE).unwrap();
        fs::remove_file(lock_path(dir.path(), 0)).unwrap();
        let e = l.watch().check().unwrap_err().to_string();
        assert!(e.contains("the lock file was removed"), "{e}");
    }

    #[test]
    fn the_heartbeat_takes_the_file_systems_time_and_keeps_the_content() {
        let dir = tempfile::tempdir().unwrap();
        let l = acquire(dir.path(), 0, 1, DEFAULT_LEASE).unwrap();
        let path = lock_path(dir.path(), 0);
        let before = fs::read(&path).unwrap();
        let long_ago = UNIX_EPOCH + Duration::from_secs(1_000_000_000);
        fs::File::options()
            .append(true)
            .open(&path)
            .unwrap()
            .set_modified(long_ago)
            .unwrap();
        l.watch().beat().unwrap();
        let beat = fs::metadata(&path).unwrap().modified().unwrap();
        let now = fs_now(&path);
        assert!(beat > long_ago);
        let lag = now.duration_since(beat).unwrap_or_default();
        assert!(lag < Duration::from_secs(60), "{lag:?}");
        assert_eq!(fs::read(&path).unwrap(), before);
        // No probe file is left in the locks folder.
        let names: Vec<_> = fs::read_dir(path.parent().unwrap()).unwrap().collect();
        assert_eq!(names.len(), 1);
    }

    #[test]
    fn a_holder_without_a_recent_heartbeat_stops_before_its_lease_lapses() {
        assert_eq!(holder_deadline(DEFAULT_LEASE), Duration::from_secs(20));
        let dir = tempfile::tempdir().unwrap();
        // The lease is at least MIN_LEASE_SECS and is written into the lock.
        let l = acquire(dir.path(), 0, 1, Duration::from_secs(2)).unwrap();
        assert_eq!(l.holder().lease_secs, Some(MIN_LEASE_SECS));
        let path = lock_path(dir.path(), 0);
        let on_disk: Holder = serde_json::from_str(&fs::read_to_string(&path).unwrap()).unwrap();
        assert_eq!(on_disk.lease(), Duration::from_secs(MIN_LEASE_SECS));
        let watch = l.watch();
        watch.beat().unwrap();
        assert!(watch.check().is_ok());
        // The last heartbeat that reached the file system started longer ago than the
        // deadline (10 s of a 15 s lease): the holder stops, for good.
        let deadline = holder_deadline(Duration::from_secs(MIN_LEASE_SECS));
        let Some(long_ago) = Instant::now().checked_sub(deadline + Duration::from_secs(1)) else {
            return; // a machine up for less than 11 s
        };
        *watch.0.last_beat.lock().unwrap() = long_ago;
        let e = watch.check().unwrap_err().to_string();
        assert!(e.contains("lost the lock of rank 0"), "{e}");
        assert!(
            e.contains("no heartbeat reached the file system for 11.")
                && e.contains("more than 10 s (two thirds of its 15 s lease)"),
            "{e}"
        );
        assert!(watch.beat().is_err(), "no heartbeat after the deadline");
        assert!(watch.check().is_err());
        // The file is still this worker's: the release removes it.
        drop(l);
        assert_eq!(inspect(&path), LockState::Free);
    }
}
