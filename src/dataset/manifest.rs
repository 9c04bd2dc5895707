//! The dataset-level record: completion markers of ranks and `manifest.json`.

use crate::dataset::params::Params;
use crate::dataset::read::{self, ReadError};
use crate::dataset::schema;
use crate::dataset::write::StageTimes;
use crate::dataset::write::hashing::hex;
use crate::dataset::write::tables::{TABLES, TableFile};
use crate::dataset::write::{Layout, ShardInfo, write_atomic};
use crate::dataset::write::{RankStats, ShapeFailure};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::collections::{BTreeMap, HashMap};
use std::fs;
use std::io::Read;
use std::path::{Path, PathBuf};

/// `completions/RRRRR`: written last by a rank, after its shards, failures and stats.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Completion {
    /// Rank.
    pub rank: u32,
    /// World size.
    pub world: u32,
    /// Hash of the parameters the rank ran with.
    pub params_hash: String,
    /// The rank's points shards.
    pub shards: Vec<String>,
    /// Shapes assigned to the rank.
    pub shapes_planned: u64,
    /// Shapes that failed.
    pub shapes_failed: u64,
}

/// Totals over a dataset.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Totals {
    /// Shapes written.
    pub shapes: u64,
    /// Shapes that failed.
    pub failed: u64,
    /// Rows.
    pub points: u64,
    /// Rows labelled inside.
    pub inside: u64,
    /// Rows labelled outside.
    pub outside: u64,
    /// Null rows.
    pub null: u64,
    /// Rows of each per-shape table (`surface`, `samples`); left out of the JSON when the
    /// dataset has none.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub tables: BTreeMap<String, u64>,
}

/// `manifest.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Schema version.
    pub schema_version: String,
    /// Label semantics version.
    pub label_semantics: String,
    /// Generator.
    pub generator: String,
    /// Parameters.
    pub params: Params,
    /// Their hash.
    pub params_hash: String,
    /// Number of ranks.
    pub world: u32,
    /// True when some rank had not completed (`--allow-partial`).
    pub partial: bool,
    /// Every shard pair.
    pub shards: Vec<ShardInfo>,
    /// Totals.
    pub totals: Totals,
    /// Every failure of every rank.
    pub failures: Vec<ShapeFailure>,
    /// Ranks without a completion marker (only with `--allow-partial`).
    #[serde(default)]
    pub missing_ranks: Vec<u32>,
    /// The ranks' counters merged.
    #[serde(default)]
    pub stats: MergedStats,
}

/// The counters of the completed ranks, merged (`manifest.json` `stats`).
///
/// Each rank's `stats/RRRRR.json` covers its last run only: a resumed rank counts the
/// shapes it skipped in `shapes_skipped`. The dataset's own totals are in
/// [`Manifest::totals`], counted from the shards.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MergedStats {
    /// Ranks whose stats were merged.
    pub ranks: u32,
    /// Seconds per stage, summed over ranks.
    pub stage_seconds: StageTimes,
    /// Seconds spent writing, summed over ranks.
    pub write_seconds: f64,
    /// The longest wall-clock time of a rank.
    pub wall_seconds_max: f64,
    /// Wall-clock seconds summed over ranks.
    pub wall_seconds_sum: f64,
    /// Every rank's stats, by rank.
    pub per_rank: Vec<RankStats>,
}

/// Errors of building the manifest.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    /// A file could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A shard is unreadable.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// Ranks are missing.
    #[error("ranks not complete: {0:?} (rerun them, or finalize with --allow-partial)")]
    Incomplete(Vec<u32>),
    /// The dataset contradicts itself or its plan.
    #[error("{path}: {message}")]
    Inconsistent {
        /// The dataset directory or the file at fault.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// A [`ManifestError::Inconsistent`] at `path`.
pub fn inconsistent(path: &Path, message: impl Into<String>) -> ManifestError {
    ManifestError::Inconsistent {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// A [`ManifestError::File`] at `path`.
pub fn file_err(path: &Path, message: impl ToString) -> ManifestError {
    ManifestError::File {
        path: path.to_path_buf(),
        message: message.to_string(),
    }
}

/// SHA-256 (hex) and size of a file.
pub fn hash_file(path: &Path) -> Result<(String, u64), ManifestError> {
    let mut f = fs::File::open(path).map_err(|e| file_err(path, e))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let r = f.read(&mut buf).map_err(|e| file_err(path, e))?;
        if r == 0 {
            break;
        }
        h.update(&buf[..r]);
        n += r as u64;
    }
    Ok((hex(&h.finalize()), n))
}

/// Reconstructs the [`ShardInfo`] of a committed shard pair from its files.
pub fn shard_info(root: &Path, rank: u32, seq: u32) -> Result<ShardInfo, ManifestError> {
    let layout = Layout::new(root);
    let name = Layout::shard_name(rank, seq);
    let points = layout.points(rank, seq);
    let shapes = layout.shapes(rank, seq);
    let meta = read::file_meta(&points)?;
    let rows = read::read_shapes(&shapes)?;
    let (points_sha256, points_bytes) = hash_file(&points)?;
    let (shapes_sha256, shapes_bytes) = hash_file(&shapes)?;
    Ok(ShardInfo {
        points: format!("points/{name}"),
        shapes: format!("shapes/{name}"),
        rows: meta.rows,
        shapes_count: rows.len() as u64,
        points_bytes,
        points_sha256,
        shapes_bytes,
        shapes_sha256,
        shape_ids: rows.into_iter().map(|r| r.shape_id).collect(),
        tables: table_files(root, rank, seq)?,
    })
}

/// The per-shape table files of shard set `seq` of `rank` that exist, in table order.
pub fn table_files(root: &Path, rank: u32, seq: u32) -> Result<Vec<TableFile>, ManifestError> {
    let layout = Layout::new(root);
    let mut out = Vec::new();
    for table in TABLES {
        let path = layout.table(table, rank, seq);
        if !path.exists() {
            continue;
        }
        let meta = read::file_meta(&path)?;
        let (sha256, bytes) = hash_file(&path)?;
        out.push(TableFile {
            table: table.to_string(),
            file: format!("{table}/{}", Layout::shard_name(rank, seq)),
            rows: meta.rows,
            bytes,
            sha256,
        });
    }
    Ok(out)
}

/// Reads `completions/*` of a dataset.
pub fn completions(layout: &Layout) -> Result<BTreeMap<u32, Completion>, ManifestError> {
    let dir = layout.root.join("completions");
    let mut out = BTreeMap::new();
    let Ok(rd) = fs::read_dir(&dir) else {
        return Ok(out);
    };
    for e in rd.filter_map(|e| e.ok()) {
        let name = e.file_name().to_string_lossy().into_owned();
        let Ok(rank) = name.parse::<u32>() else {
            continue;
        };
        let text = fs::read_to_string(e.path()).map_err(|err| file_err(&e.path(), err))?;
        let c: Completion = serde_json::from_str(&text).map_err(|err| file_err(&e.path(), err))?;
        out.insert(rank, c);
    }
    Ok(out)
}

/// Reads `failures/*.jsonl` of a dataset, in rank order.
pub fn failures(layout: &Layout) -> Result<Vec<ShapeFailure>, ManifestError> {
    let dir = layout.root.join("failures");
    let mut names: Vec<PathBuf> = fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "jsonl"))
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    let mut out = Vec::new();
    for p in names {
        let text = fs::read_to_string(&p).map_err(|e| file_err(&p, e))?;
        for (n, line) in text.lines().enumerate() {
            if line.trim().is_empty() {
                continue;
            }
            out.push(
                serde_json::from_str(line)
                    .map_err(|e| file_err(&p, format!("line {}: {e}", n + 1)))?,
            );
        }
    }
    Ok(out)
}

/// Reads `failures/RRRRR.jsonl` of one rank (empty when the file does not exist).
pub fn rank_failures(layout: &Layout, rank: u32) -> Result<Vec<ShapeFailure>, ManifestError> {
    let p = layout.failures(rank);
    let text = match fs::read_to_string(&p) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(file_err(&p, e)),
    };
    let mut out = Vec::new();
    for (n, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        out.push(
            serde_json::from_str(line).map_err(|e| file_err(&p, format!("line {}: {e}", n + 1)))?,
        );
    }
    Ok(out)
}

/// Reads `stats/RRRRR.json` of one rank, if it exists.
pub fn rank_stats(layout: &Layout, rank: u32) -> Result<Option<RankStats>, ManifestError> {
    let p = layout.stats(rank);
    match fs::read_to_string(&p) {
        Ok(t) => Ok(Some(serde_json::from_str(&t).map_err(|e| file_err(&p, e))?)),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(file_err(&p, e)),
    }
}

/// Writes `manifest.json` for the dataset in `layout`: every committed shard pair of
/// every completed rank (shards in `known` are not hashed again), totals and failures.
/// Refuses when a rank of the world has no completion marker, unless `allow_partial`.
pub fn finalize(
    layout: &Layout,
    params: &Params,
    known: &[ShardInfo],
    allow_partial: bool,
) -> Result<PathBuf, ManifestError> {
    let comps = completions(layout)?;
    let world = comps.values().map(|c| c.world).max().unwrap_or(1);
    write_manifest(layout, params, known, &comps, world, allow_partial, |_| {
        Ok(())
    })
    .map(|(path, _)| path)
}

/// What [`write_manifest`] gathered from the completed ranks, for a caller's own checks
/// (a distributed run checks it against its plan) before the manifest is written.
pub struct Gathered<'a> {
    /// Every committed shard pair of the completed ranks.
    pub shards: &'a [ShardInfo],
    /// The rank of each of `shards`.
    pub shard_rank: &'a [u32],
    /// Every failed shape of the completed ranks.
    pub failures: &'a [ShapeFailure],
    /// The rank of each of `failures`.
    pub failed_rank: &'a [u32],
    /// The completion markers, by rank.
    pub completions: &'a BTreeMap<u32, Completion>,
}

/// What is committed in a dataset: the shapes files (name and size) and the completion
/// markers (name and content). A manifest is only valid for the state it was made from.
fn committed_state(layout: &Layout) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for dir in ["shapes", "completions"] {
        let Ok(rd) = fs::read_dir(layout.root.join(dir)) else {
            continue;
        };
        for e in rd.filter_map(|e| e.ok()) {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') {
                continue;
            }
            let value = if dir == "shapes" {
                e.metadata()
                    .map(|m| m.len().to_le_bytes().to_vec())
                    .unwrap_or_default()
            } else {
                fs::read(e.path()).unwrap_or_default()
            };
            out.push((format!("{dir}/{name}"), value));
        }
    }
    out.sort();
    out
}

/// Shard infos of the completed ranks, totals, each shape once, the caller's `check`, then
/// `manifest.json`.
///
/// A rank that commits or completes while this runs would make the manifest stale: the
/// committed state is compared before and after, and if it changed the new manifest is
/// removed again and the call fails (ranks remove the manifest after each commit too, so
/// whichever comes last, no stale manifest stays).
pub fn write_manifest(
    layout: &Layout,
    params: &Params,
    known: &[ShardInfo],
    comps: &BTreeMap<u32, Completion>,
    world: u32,
    allow_partial: bool,
    check: impl FnOnce(&Gathered) -> Result<(), ManifestError>,
) -> Result<(PathBuf, Manifest), ManifestError> {
    let before = committed_state(layout);
    let missing: Vec<u32> = (0..world).filter(|r| !comps.contains_key(r)).collect();
    if !missing.is_empty() && !allow_partial {
        return Err(ManifestError::Incomplete(missing));
    }
    if let Some(c) = comps.values().find(|c| c.rank >= world) {
        return Err(inconsistent(
            &layout.completion(c.rank),
            format!("rank {} is not a rank of a world of {world}", c.rank),
        ));
    }
    let known: BTreeMap<&str, &ShardInfo> = known.iter().map(|s| (s.points.as_str(), s)).collect();
    let mut shards = Vec::new();
    let mut shard_rank = Vec::new();
    for c in comps.values() {
        for p in &c.shards {
            shard_rank.push(c.rank);
            if let Some(s) = known.get(p.as_str()) {
                shards.push((*s).clone());
                continue;
            }
            let name = p
                .trim_start_matches("points/part-")
                .trim_end_matches(".parquet");
            let seq = name
                .split('-')
                .nth(1)
                .and_then(|s| s.parse().ok())
                .ok_or_else(|| file_err(&layout.root.join(p), "not a shard name"))?;
            shards.push(shard_info(&layout.root, c.rank, seq)?);
        }
    }
    let mut totals = Totals::default();
    for t in shards.iter().flat_map(|s| &s.tables) {
        *totals.tables.entry(t.table.clone()).or_default() += t.rows;
    }
    for s in &shards {
        let rows = read::read_shapes(&layout.root.join(&s.shapes))?;
        totals.shapes += rows.len() as u64;
        for r in rows {
            totals.points += r.points;
            totals.inside += r.counts[0];
            totals.outside += r.counts[1];
            totals.null += r.counts[2];
        }
    }
    let mut failures = Vec::new();
    let mut failed_rank = Vec::new();
    for &r in comps.keys() {
        let f = rank_failures(layout, r)?;
        failed_rank.extend(std::iter::repeat_n(r, f.len()));
        failures.extend(f);
    }
    totals.failed = failures.len() as u64;
    // Each shape exactly once.
    let mut seen: HashMap<&str, &str> = HashMap::new();
    for s in &shards {
        for id in &s.shape_ids {
            if let Some(other) = seen.insert(id.as_str(), s.points.as_str()) {
                return Err(inconsistent(
                    &layout.root,
                    format!("shape {id} is in two shards: {other} and {}", s.points),
                ));
            }
        }
    }
    check(&Gathered {
        shards: &shards,
        shard_rank: &shard_rank,
        failures: &failures,
        failed_rank: &failed_rank,
        completions: comps,
    })?;
    let mut stats = MergedStats::default();
    for &r in comps.keys() {
        if let Some(st) = rank_stats(layout, r)? {
            stats.ranks += 1;
            stats.stage_seconds.add(&st.stage_seconds);
            stats.write_seconds += st.write_seconds;
            stats.wall_seconds_max = stats.wall_seconds_max.max(st.wall_seconds);
            stats.wall_seconds_sum += st.wall_seconds;
            stats.per_rank.push(st);
        }
    }
    let m = Manifest {
        schema_version: schema::SCHEMA_VERSION.into(),
        label_semantics: params.label_semantics.clone(),
        generator: schema::GENERATOR.into(),
        params: params.clone(),
        params_hash: params.hash(),
        world,
        partial: !missing.is_empty(),
        shards,
        totals,
        failures,
        missing_ranks: missing,
        stats,
    };
    let path = layout.manifest();
    write_atomic(
        &path,
        (serde_json::to_string_pretty(&m).expect("serialises") + "\n").as_bytes(),
    )
    .map_err(|e| file_err(&path, e))?;
    if committed_state(layout) != before {
        let _ = fs::remove_file(&path);
        return Err(inconsistent(
            &layout.root,
            "a rank committed shards or completed while the manifest was being written, so it \
             would be stale and was removed; run finalize again once the ranks have ended",
        ));
    }
    Ok((path, m))
}

/// Whether `manifest.json` still describes dataset `layout`: `Ok(())`, or what it
/// contradicts. It must list exactly the completion markers there are (its world minus its
/// missing ranks) and exactly their shards.
pub fn manifest_is_current(layout: &Layout, m: &Manifest) -> Result<(), String> {
    let comps = completions(layout).map_err(|e| e.to_string())?;
    let listed: std::collections::BTreeSet<u32> = (0..m.world)
        .filter(|r| !m.missing_ranks.contains(r))
        .collect();
    let done: std::collections::BTreeSet<u32> = comps.keys().copied().collect();
    if listed != done {
        return Err(format!(
            "it lists ranks {listed:?} as complete, but ranks {done:?} are"
        ));
    }
    let want: std::collections::BTreeSet<&str> = comps
        .values()
        .flat_map(|c| c.shards.iter().map(String::as_str))
        .collect();
    let have: std::collections::BTreeSet<&str> =
        m.shards.iter().map(|s| s.points.as_str()).collect();
    if let Some(p) = want.difference(&have).next() {
        return Err(format!("it does not list the committed shard pair {p}"));
    }
    if let Some(p) = have.difference(&want).next() {
        return Err(format!("it lists {p}, which no completed rank has"));
    }
    Ok(())
}
