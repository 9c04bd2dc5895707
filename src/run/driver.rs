//! Drives a rank's run: shapes in parallel, a bounded number in flight, one writer thread.
//!
//! Shapes are processed on a rayon pool (which also parallelises inside each shape) and
//! sent to a writer thread through a crossbeam channel. The writer puts results back
//! in job order before writing, so shards are identical whatever the thread count. A
//! shape holds a token from the moment it is started until it is written; with
//! `in_flight` tokens, memory stays flat over any number of shapes.
//!
//! A rerun with the same parameters resumes: shapes of committed shard pairs are
//! skipped, leftovers of an interrupted run (temporary files, points shards without
//! their shapes file) are removed, and new shards continue the sequence.

use crate::dataset::manifest;
use crate::dataset::params::Params;
use crate::dataset::read;
use crate::dataset::schema::{self, keys};
use crate::dataset::write::files::is_temp_name;
use crate::dataset::write::points::{PointsEncoding, points_descriptor};
use crate::dataset::write::tables::{self, TABLES};
use crate::dataset::write::{
    Guard, Layout, RankStats, RankWriter, ShapeFailure, ShapeOutput, ShardInfo, Stage, WriteError,
    WriterOptions, remove_manifest, write_atomic,
};
use crate::dataset::write::{MemoryShare, Rows};
use crate::run::lock::{self, LockWatch, RankLock};
use crate::run::memory;
use crate::run::process;
use crate::run::progress::{Progress, ProgressMode};
use crate::run::source::ShapeJob;
use crate::run::stamp::{self, Stamp};
use std::collections::{BTreeMap, HashMap, HashSet};
use std::fs;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub use crate::run::defaults::{DEFAULT_SHARD_SIZE, DEFAULT_ZSTD_LEVEL};

/// How a rank runs.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Row-affecting parameters.
    pub params: Params,
    /// Dataset directory.
    pub output: PathBuf,
    /// This worker's rank.
    pub rank: u32,
    /// Number of ranks.
    pub world: u32,
    /// Worker threads (0: all cores).
    pub threads: usize,
    /// zstd level of the shards.
    pub zstd_level: i32,
    /// Points shard size bound in bytes.
    pub shard_size: u64,
    /// Shapes in flight at once (0: threads + 1).
    pub in_flight: usize,
    /// Bound on the memory of the shapes in flight, in bytes, divided among them (0: the
    /// default from the machine, [`memory::default_max_memory`]).
    pub max_memory: u64,
    /// Progress display.
    pub progress: ProgressMode,
    /// Delete this rank's earlier output instead of resuming or refusing.
    pub overwrite: bool,
    /// The lease of this worker's rank lock ([`lock::DEFAULT_LEASE`]; `--lock-lease`).
    pub lock_lease: std::time::Duration,
    /// What each planned shape's files were at planning, by shape id (from `plan.json`): a
    /// shape whose files changed since fails ([`stamp::check`]). None without a plan.
    pub planned: Option<Arc<HashMap<String, Stamp>>>,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            params: Params::default(),
            output: PathBuf::from("dataset"),
            rank: 0,
            world: 1,
            threads: 0,
            zstd_level: DEFAULT_ZSTD_LEVEL,
            shard_size: DEFAULT_SHARD_SIZE,
            in_flight: 0,
            max_memory: 0,
            progress: ProgressMode::Auto,
            overwrite: false,
            lock_lease: lock::DEFAULT_LEASE,
            planned: None,
        }
    }
}

/// Errors that stop a run (a bad shape never does).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The output directory cannot be used.
    #[error("{path}: {message}")]
    Output {
        /// The directory or file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Writing failed (disk full, permissions...).
    #[error("writing the dataset failed: {0}")]
    Write(#[from] WriteError),
    /// The thread pool could not be built.
    #[error("cannot start {threads} worker threads: {message}")]
    Pool {
        /// Threads asked for.
        threads: usize,
        /// Why.
        message: String,
    },
    /// The manifest could not be written.
    #[error(transparent)]
    Manifest(#[from] manifest::ManifestError),
    /// Another live worker holds this rank, the lock cannot be taken, or it was lost.
    #[error(transparent)]
    Lock(#[from] lock::LockError),
    /// A bug (a panic outside a shape's processing).
    #[error("internal error: {0}")]
    Internal(String),
}

impl RunError {
    /// True when the run stopped because this worker lost the rank's lock.
    pub fn lost_lock(&self) -> bool {
        matches!(
            self,
            RunError::Lock(lock::LockError::Lost { .. }) | RunError::Write(WriteError::Stopped(_))
        )
    }
}

fn out_err(path: &Path, message: impl Into<String>) -> RunError {
    RunError::Output {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// What a run did.
#[derive(Clone, Debug, Default)]
pub struct RunSummary {
    /// The rank's counters.
    pub stats: RankStats,
    /// Shapes that failed, in job order.
    pub failures: Vec<ShapeFailure>,
    /// Every committed shard pair of the rank (earlier runs' included).
    pub shards: Vec<ShardInfo>,
    /// Whether `manifest.json` was written (single-rank runs).
    pub manifest: Option<PathBuf>,
}

enum Outcome {
    Done(Box<ShapeOutput>),
    Failed(ShapeFailure),
    Aborted,
}

/// What an earlier run of this rank left.
struct Existing {
    committed: HashSet<String>,
    shards: Vec<ShardInfo>,
    next_seq: u32,
    /// This worker's lock on the rank, held until the run returns.
    lock: RankLock,
}

fn rank_prefix(rank: u32) -> String {
    format!("part-{rank:05}-")
}

fn seq_of(name: &str, rank: u32) -> Option<u32> {
    name.strip_prefix(&rank_prefix(rank))?
        .strip_suffix(".parquet")?
        .parse()
        .ok()
}

const OUR_ENTRIES: [&str; 8] = [
    "locks",
    "points",
    "shapes",
    "failures",
    "stats",
    "completions",
    "manifest.json",
    "plan.json",
];

/// Checks the output directory and collects what an earlier run of the rank committed.
fn prepare(layout: &Layout, opts: &RunOptions, params_hash: &str) -> Result<Existing, RunError> {
    let root = &layout.root;
    if root.exists() {
        if !root.is_dir() {
            return Err(out_err(root, "exists and is not a folder"));
        }
        let entries: Vec<String> = fs::read_dir(root)
            .map_err(|e| out_err(root, format!("cannot read: {e}")))?
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .collect();
        if !entries.is_empty() && !entries.iter().any(|e| OUR_ENTRIES.contains(&e.as_str())) {
            return Err(out_err(
                root,
                "is not empty and does not look like a gen-dataset output; choose another --output",
            ));
        }
    }
    layout
        .create_dirs()
        .map_err(|e| out_err(root, format!("cannot create the output folders: {e}")))?;
    let rank = opts.rank;
    // One live worker per rank: taken before anything of the rank is removed.
    let lock = lock::acquire(root, rank, opts.world, opts.lock_lease)?;
    let mut shapes_seqs: Vec<u32> = list_dir(&root.join("shapes"))?
        .iter()
        .filter_map(|n| seq_of(n, rank))
        .collect();
    shapes_seqs.sort_unstable();
    // Other parameters or another world size are refused before anything is touched
    // (with --overwrite the rank's output is replaced instead).
    if !opts.overwrite {
        refuse_other_work(layout, opts, params_hash, &shapes_seqs)?;
    }
    let remove = |p: PathBuf| -> Result<(), RunError> {
        fs::remove_file(&p).map_err(|e| out_err(&p, format!("cannot remove: {e}")))
    };
    // Leftovers of an interrupted run: temporary files of this rank.
    for dir in ["points", "shapes", "failures", "stats", "completions"]
        .into_iter()
        .chain(TABLES)
    {
        for name in list_dir(&root.join(dir))? {
            if is_temp_name(&name) && name.contains(&format!("{rank:05}")) {
                remove(root.join(dir).join(&name))?;
            }
        }
    }
    // The rank is no longer complete, and no manifest may describe the dataset as it was.
    let _ = fs::remove_file(layout.completion(rank));
    remove_manifest(layout)?;
    if opts.overwrite {
        for dir in Layout::data_dirs().into_iter().chain(["shapes"]) {
            for name in list_dir(&root.join(dir))? {
                if seq_of(&name, rank).is_some() {
                    remove(root.join(dir).join(&name))?;
                }
            }
        }
        for p in [layout.failures(rank), layout.stats(rank)] {
            if p.exists() {
                remove(p)?;
            }
        }
        return Ok(Existing {
            committed: HashSet::new(),
            shards: Vec::new(),
            next_seq: 0,
            lock,
        });
    }
    // Data files (points, per-shape tables) without their shapes file were never committed.
    let committed_seqs: HashSet<u32> = shapes_seqs.iter().copied().collect();
    for dir in Layout::data_dirs() {
        for name in list_dir(&root.join(dir))? {
            if let Some(seq) = seq_of(&name, rank)
                && !committed_seqs.contains(&seq)
            {
                remove(root.join(dir).join(&name))?;
            }
        }
    }
    let mut committed = HashSet::new();
    let mut shards = Vec::new();
    for &seq in &shapes_seqs {
        let info = manifest::shard_info(root, rank, seq)?;
        committed.extend(info.shape_ids.iter().cloned());
        shards.push(info);
    }
    Ok(Existing {
        committed,
        shards,
        next_seq: shapes_seqs.last().map_or(0, |s| s + 1),
        lock,
    })
}

/// Sorted file names of `dir` (none when it does not exist: a per-shape table this dataset
/// does not have).
fn list_dir(dir: &Path) -> Result<Vec<String>, RunError> {
    if !dir.exists() {
        return Ok(Vec::new());
    }
    let mut v: Vec<String> = fs::read_dir(dir)
        .map_err(|e| out_err(dir, format!("cannot read: {e}")))?
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    Ok(v)
}

/// Refuses a run whose parameters or world size differ from those the rank's committed
/// shards were written with: resuming would mix two datasets (other rows, or another share
/// of the plan, so shapes twice or never).
fn refuse_other_work(
    layout: &Layout,
    opts: &RunOptions,
    params_hash: &str,
    shapes_seqs: &[u32],
) -> Result<(), RunError> {
    let rank = opts.rank;
    for &seq in shapes_seqs {
        let path = layout.shapes(rank, seq);
        let kv = read::file_meta(&path).map(|m| m.kv).unwrap_or_default();
        let found = kv.get(keys::PARAMS_HASH).cloned().unwrap_or_default();
        if found != params_hash {
            return Err(out_err(
                &path,
                format!(
                    "was written with other parameters (hash {}…, this run {}…); \
                     use --overwrite to replace rank {rank}'s output, or another --output",
                    &found.get(..12).unwrap_or(&found),
                    &params_hash[..12]
                ),
            ));
        }
        let world: u32 = kv
            .get(keys::WORLD)
            .and_then(|w| w.parse().ok())
            .unwrap_or(1);
        if world != opts.world {
            return Err(out_err(
                &path,
                format!(
                    "was written by rank {rank} of {world}, this worker is rank {rank} of {}; \
                     a rank's share depends on the world size, so its committed shapes belong to \
                     another share: rerun it with --world {world}, or use --overwrite to replace \
                     rank {rank}'s output",
                    opts.world
                ),
            ));
        }
    }
    Ok(())
}

/// Best-effort removal of what a failed write leaves: this rank's temporary files and its
/// points shards that have no shapes file (never committed).
fn discard_uncommitted(layout: &Layout, rank: u32) {
    let root = &layout.root;
    for dir in ["points", "shapes", "failures", "stats", "completions"]
        .into_iter()
        .chain(TABLES)
    {
        let Ok(rd) = fs::read_dir(root.join(dir)) else {
            continue;
        };
        for e in rd.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            let temp = is_temp_name(&name) && name.contains(&format!("{rank:05}"));
            let orphan = Layout::data_dirs().contains(&dir)
                && seq_of(&name, rank).is_some_and(|seq| !layout.shapes(rank, seq).exists());
            if temp || orphan {
                let _ = fs::remove_file(e.path());
            }
        }
    }
}

/// The key-value metadata written into every shard; `world` (the number of ranks) only
/// when it is more than 1, so a single-process dataset's bytes do not depend on it; the
/// run's working folder as `source_root`, which relative sources are relative to.
pub fn shard_metadata(params: &Params, world: u32) -> Vec<(String, String)> {
    let mut kv = vec![
        (keys::SCHEMA_VERSION.into(), schema::SCHEMA_VERSION.into()),
        (keys::LABEL_SEMANTICS.into(), params.label_semantics.clone()),
        (keys::DEPTH.into(), params.depth.to_string()),
        (
            keys::CUBE.into(),
            r#"{"min":[-0.5,-0.5,-0.5],"max":[0.5,0.5,0.5]}"#.into(),
        ),
        (
            keys::NORMALISATION.into(),
            serde_json::to_string(&params.normalisation).expect("serialises"),
        ),
        (keys::PARAMS.into(), params.to_json()),
        (keys::PARAMS_HASH.into(), params.hash()),
        (keys::GENERATOR.into(), schema::GENERATOR.into()),
    ];
    if world > 1 {
        kv.push((keys::WORLD.into(), world.to_string()));
    }
    if let Ok(cwd) = std::env::current_dir() {
        kv.push((keys::SOURCE_ROOT.into(), cwd.display().to_string()));
    }
    kv
}

/// Runs `jobs` (this rank's share, in order) into `opts.output`. The jobs are pulled
/// lazily, as tokens free up, so a long listing starts processing at once; when the
/// iterator knows its length the progress bar shows it.
///
/// Steps: `prepare` the output (lock, resume or refuse), `feed` the jobs to the pool
/// and the writer, then `commit` the rank (failures, stats, completion, manifest).
pub fn run(
    jobs: impl IntoIterator<Item = ShapeJob>,
    opts: &RunOptions,
) -> Result<RunSummary, RunError> {
    let start = Instant::now();
    let layout = Layout::new(&opts.output);
    let params_hash = opts.params.hash();
    let existing = prepare(&layout, opts, &params_hash)?;
    let jobs = jobs.into_iter();
    let known_total = match jobs.size_hint() {
        (lo, Some(hi)) if lo == hi => Some(lo as u64),
        _ => None,
    };
    let threads = if opts.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        opts.threads
    };
    let progress = Progress::new(
        opts.progress,
        known_total.map(|t| t.saturating_sub(existing.committed.len() as u64)),
    );
    announce(&progress, &existing, opts);
    let mut writer = RankWriter::new(
        layout.clone(),
        WriterOptions {
            rank: opts.rank,
            xyz: opts.params.xyz,
            zstd_level: opts.zstd_level,
            shard_size: opts.shard_size,
            metadata: shard_metadata(&opts.params, opts.world),
            first_seq: existing.next_seq,
            threads,
            tables: tables::for_params(&opts.params),
        },
    )?;
    let watch = existing.lock.watch();
    let guard = watch.clone();
    writer.set_guard(Guard::new(move || guard.check().map_err(|e| e.to_string())));
    let fed = feed(jobs, &existing.committed, opts, threads, writer, progress)?;
    let written = match fed.written {
        Ok(r) => r,
        Err(e) => {
            // Disk full or similar: nothing half-written may stay behind looking whole.
            // A worker that lost its lock touches nothing more: the rank's files may be
            // another worker's now.
            if !e.lost_lock() {
                discard_uncommitted(&layout, opts.rank);
            }
            return Err(e);
        }
    };
    let counts = JobCounts {
        planned: fed.planned,
        skipped: fed.planned.saturating_sub(fed.started),
        threads,
        wall_seconds: start.elapsed().as_secs_f64(),
    };
    commit(
        &layout,
        opts,
        &params_hash,
        existing.shards,
        written,
        counts,
        &watch,
    )
}

/// Tells the user about a replaced stale lock and about resuming.
fn announce(progress: &Progress, existing: &Existing, opts: &RunOptions) {
    if let Some((old, why)) = &existing.lock.replaced {
        progress.println(&format!(
            "replaced the stale lock of rank {} ({why}; it was taken by pid {} on {})",
            opts.rank, old.pid, old.host
        ));
    }
    if !existing.committed.is_empty() {
        progress.println(&format!(
            "resuming: {} shapes already committed in {}",
            existing.committed.len(),
            opts.output.display()
        ));
    }
}

/// What [`feed`] did: jobs seen and started, and what the writer thread wrote.
struct Fed {
    planned: u64,
    started: u64,
    written: Result<WriterResult, RunError>,
}

/// Processes the jobs not yet committed on a pool of `threads`, at most `in_flight` at a
/// time, while one writer thread writes their outcomes in job order.
fn feed(
    jobs: impl Iterator<Item = ShapeJob>,
    committed: &HashSet<String>,
    opts: &RunOptions,
    threads: usize,
    writer: RankWriter,
    progress: Progress,
) -> Result<Fed, RunError> {
    let in_flight = if opts.in_flight == 0 {
        threads + 1
    } else {
        opts.in_flight
    };
    let planned = std::cell::Cell::new(0u64);
    let mut todo = jobs
        .inspect(|_| planned.set(planned.get() + 1))
        .filter(|j| !committed.contains(&j.id));
    // The bound is divided among the shapes that can be in flight at once. A lazy listing
    // does not say how many there are, so the first `in_flight` are listed before any
    // starts: a run of fewer shapes (one mesh, say) divides it among those alone.
    let first: Vec<ShapeJob> = todo.by_ref().take(in_flight).collect();
    let limit = MemoryShare {
        max_memory: if opts.max_memory == 0 {
            memory::default_max_memory()
        } else {
            opts.max_memory
        },
        in_flight: first.len().max(1),
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .thread_name(|i| format!("gen-dataset-{i}"))
        .build()
        .map_err(|e| RunError::Pool {
            threads,
            message: e.to_string(),
        })?;
    let (res_tx, res_rx) = crossbeam_channel::unbounded::<(usize, Outcome)>();
    let (tok_tx, tok_rx) = crossbeam_channel::bounded::<()>(in_flight);
    for _ in 0..in_flight {
        tok_tx.send(()).expect("receiver alive");
    }
    let abort = Arc::new(AtomicBool::new(false));
    let writer_thread = spawn_writer(writer, progress, res_rx, tok_tx, abort.clone())?;

    let params = Arc::new(opts.params.clone());
    // Workers encode their shapes' points rows as they label them; the writer copies them.
    let encode =
        Arc::new(PointsEncoding {
            schema: Arc::new(points_descriptor(opts.params.xyz).map_err(|e| {
                RunError::Internal(format!("the points schema (please report): {e}"))
            })?),
            zstd_level: opts.zstd_level,
        });
    let mut started = 0u64;
    for (idx, job) in first.into_iter().chain(todo).enumerate() {
        // A closed token channel means the writer failed: stop feeding.
        if abort.load(Ordering::SeqCst) || tok_rx.recv().is_err() || abort.load(Ordering::SeqCst) {
            break;
        }
        started += 1;
        let tx = res_tx.clone();
        let params = params.clone();
        let encode = encode.clone();
        let abort = abort.clone();
        let planned = opts.planned.as_ref().and_then(|m| m.get(&job.id)).copied();
        pool.spawn(move || {
            let outcome = if abort.load(Ordering::SeqCst) {
                Outcome::Aborted
            } else {
                run_one(&job, (&params, &encode), planned.as_ref(), &limit)
            };
            let _ = tx.send((idx, outcome));
        });
    }
    drop(res_tx);
    let written = match writer_thread.join() {
        Ok(w) => w.map_err(RunError::from),
        Err(panic) => Err(RunError::Internal(format!(
            "the writer thread panicked (please report): {}",
            panic_message(&*panic)
        ))),
    };
    Ok(Fed {
        planned: planned.get(),
        started,
        written,
    })
}

/// The writer thread: puts outcomes back in job order, writes them, and hands a token
/// back for each one written. After an error it sets `abort` and drains.
fn spawn_writer(
    writer: RankWriter,
    progress: Progress,
    results: crossbeam_channel::Receiver<(usize, Outcome)>,
    tokens: crossbeam_channel::Sender<()>,
    abort: Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<Result<WriterResult, WriteError>>, RunError> {
    std::thread::Builder::new()
        .name("gen-dataset-writer".into())
        .spawn(move || -> Result<WriterResult, WriteError> {
            let mut w = WriterState {
                writer,
                failures: Vec::new(),
                stats: RankStats::default(),
                progress,
            };
            let mut pending: BTreeMap<usize, Outcome> = BTreeMap::new();
            let mut next = 0usize;
            let mut result = Ok(());
            // Dropped at the first error: the feeder, waiting for a token, then stops at
            // once instead of waiting for one that never comes.
            let mut tokens = Some(tokens);
            for (idx, outcome) in results {
                if result.is_err() {
                    continue; // drain what is in flight
                }
                pending.insert(idx, outcome);
                while let Some(o) = pending.remove(&next) {
                    next += 1;
                    if let Err(e) = w.consume(o) {
                        abort.store(true, Ordering::SeqCst);
                        tokens = None;
                        pending.clear();
                        result = Err(e);
                        break;
                    }
                    if let Some(t) = &tokens {
                        let _ = t.send(());
                    }
                }
            }
            drop(tokens);
            w.progress.finish();
            result?;
            let shards = w.writer.finish()?;
            Ok(WriterResult {
                shards,
                failures: w.failures,
                stats: w.stats,
            })
        })
        .map_err(|e| RunError::Pool {
            threads: 1,
            message: e.to_string(),
        })
}

/// Counts of a run that go into the rank's stats.
struct JobCounts {
    planned: u64,
    skipped: u64,
    threads: usize,
    wall_seconds: f64,
}

/// Writes the failure list, the stats and the completion marker, in that order, and for a
/// single-rank run the manifest.
fn commit(
    layout: &Layout,
    opts: &RunOptions,
    params_hash: &str,
    mut shards: Vec<ShardInfo>,
    written: WriterResult,
    counts: JobCounts,
    watch: &LockWatch,
) -> Result<RunSummary, RunError> {
    // Nothing more is written once the lock is no longer this worker's.
    let guarded_write = |path: &Path, bytes: &[u8]| -> Result<(), RunError> {
        watch.check()?;
        write_file(path, bytes).map_err(RunError::from)
    };
    let mut failures_text = String::new();
    for f in &written.failures {
        failures_text.push_str(&serde_json::to_string(f).expect("serialises"));
        failures_text.push('\n');
    }
    guarded_write(&layout.failures(opts.rank), failures_text.as_bytes())?;
    let mut stats = written.stats;
    stats.rank = opts.rank;
    stats.world = opts.world;
    stats.generator = schema::GENERATOR.into();
    stats.params_hash = params_hash.to_string();
    stats.shapes_planned = counts.planned;
    stats.shapes_skipped = counts.skipped;
    stats.threads = counts.threads;
    stats.wall_seconds = counts.wall_seconds;
    stats.points_per_second = if stats.wall_seconds > 0.0 {
        stats.points as f64 / stats.wall_seconds
    } else {
        0.0
    };
    guarded_write(&layout.stats(opts.rank), pretty_json(&stats).as_bytes())?;
    shards.extend(written.shards);
    let completion = manifest::Completion {
        rank: opts.rank,
        world: opts.world,
        params_hash: params_hash.to_string(),
        shards: shards.iter().map(|s| s.points.clone()).collect(),
        shapes_planned: counts.planned,
        shapes_failed: stats.shapes_failed,
    };
    guarded_write(
        &layout.completion(opts.rank),
        pretty_json(&completion).as_bytes(),
    )?;
    // A manifest written while this rank ran (finalize) does not know its completion.
    remove_manifest(layout)?;
    let manifest = if opts.world == 1 {
        let path = manifest::finalize(layout, &opts.params, &shards, false)?;
        crate::dataset::card::write(layout)?;
        Some(path)
    } else {
        None
    };
    Ok(RunSummary {
        stats,
        failures: written.failures,
        shards,
        manifest,
    })
}

fn pretty_json(value: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(value).expect("serialises") + "\n"
}

fn write_file(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic(path, bytes).map_err(|source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    })
}

struct WriterResult {
    shards: Vec<ShardInfo>,
    failures: Vec<ShapeFailure>,
    stats: RankStats,
}

struct WriterState {
    writer: RankWriter,
    failures: Vec<ShapeFailure>,
    stats: RankStats,
    progress: Progress,
}

impl WriterState {
    fn consume(&mut self, o: Outcome) -> Result<(), WriteError> {
        match o {
            Outcome::Done(s) => {
                let t = Instant::now();
                let (shape_id, source) = (s.record.shape_id.clone(), s.record.source.clone());
                let deferred = matches!(s.labels, Rows::Deferred(_));
                let mut table_stats = RankStats::default();
                table_stats.count_tables(&s.tables);
                // A shape labelled plane by plane by the writer may not fit after all.
                let record = match self.writer.write_shape(*s) {
                    Ok(r) => r,
                    Err(WriteError::OverLimit { message, .. }) => {
                        self.failed(ShapeFailure {
                            shape_id,
                            source,
                            stage: Stage::Label,
                            error: message,
                        });
                        return Ok(());
                    }
                    Err(e) => return Err(e),
                };
                self.stats.shapes_done += 1;
                self.stats.shapes_plane_by_plane += deferred as u64;
                self.stats.points += record.counts.iter().sum::<u64>();
                for (a, b) in self.stats.counts.iter_mut().zip(record.counts) {
                    *a += b;
                }
                self.stats.stage_seconds.add(&record.times);
                self.stats.count_box(&record);
                for (table, rows) in table_stats.table_rows {
                    *self.stats.table_rows.entry(table).or_default() += rows;
                }
                self.stats.write_seconds += t.elapsed().as_secs_f64();
                self.progress
                    .shape_done(false, record.counts.iter().sum::<u64>());
            }
            Outcome::Failed(f) => self.failed(f),
            Outcome::Aborted => {}
        }
        Ok(())
    }

    fn failed(&mut self, f: ShapeFailure) {
        self.stats.shapes_failed += 1;
        self.progress.shape_done(true, 0);
        self.progress.println(&format!("failed: {f}"));
        self.failures.push(f);
    }
}

/// Processes one job; a planned job whose files changed since planning (checked before and
/// after, so a file rewritten while it is read is caught too) fails at stage load.
fn run_one(
    job: &ShapeJob,
    (params, encode): (&Params, &PointsEncoding),
    planned: Option<&Stamp>,
    limit: &MemoryShare,
) -> Outcome {
    let source = job.origin.describe();
    let changed = |error: String| {
        Outcome::Failed(ShapeFailure {
            shape_id: job.id.clone(),
            source: source.clone(),
            stage: Stage::Load,
            error,
        })
    };
    let check = || planned.map_or(Ok(()), |p| stamp::check(job, p));
    if let Err(e) = check() {
        return changed(e);
    }
    let result = catch_unwind(AssertUnwindSafe(|| {
        process::process_within(job, params, Some(limit), Some(encode))
    }));
    if let Err(e) = check() {
        return changed(e);
    }
    match result {
        Ok(Ok(out)) => Outcome::Done(Box::new(out)),
        Ok(Err(e)) => Outcome::Failed(ShapeFailure {
            shape_id: job.id.clone(),
            source,
            stage: e.stage(),
            error: e.to_string(),
        }),
        Err(panic) => Outcome::Failed(ShapeFailure {
            shape_id: job.id.clone(),
            source,
            stage: Stage::Internal,
            error: format!("internal error (please report): {}", panic_message(&*panic)),
        }),
    }
}

/// The text of a caught panic.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<String>()
        .cloned()
        .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
        .unwrap_or_else(|| "unknown panic".into())
}
