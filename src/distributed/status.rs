//! The progress of a (distributed) dataset: which ranks are done, running or not started, shapes done and failed, points so far.

use super::DistributedError;
use crate::dataset::manifest;
use crate::dataset::read;
use crate::dataset::write::Layout;
use crate::dataset::write::files::is_temp_name;
use crate::distributed::plan::Plan;
use crate::distributed::rank;
use crate::run::lock::{self, Holder, LockState};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::Path;

/// What a rank is doing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RankState {
    /// Its completion marker exists.
    Done,
    /// A live worker holds its lock.
    Running,
    /// It left output (shards, a stale lock, temporary files) but no worker runs it and it
    /// has no completion marker: rerun it to resume.
    Interrupted,
    /// Nothing of it exists.
    NotStarted,
}

impl RankState {
    /// True for ranks a (re)submission should start: interrupted or not started.
    pub fn needs_run(self) -> bool {
        matches!(self, RankState::Interrupted | RankState::NotStarted)
    }
}

/// One rank's status.
#[derive(Clone, Debug, Serialize)]
pub struct RankStatus {
    /// Rank.
    pub rank: u32,
    /// State.
    pub state: RankState,
    /// The lock holder, when running (or the stale holder, when interrupted).
    pub holder: Option<Holder>,
    /// Shapes in the rank's share of the plan, when there is a plan and a world size.
    pub shapes_planned: Option<u64>,
    /// Shapes in the rank's committed shards.
    pub shapes_done: u64,
    /// Shapes that failed (known once the rank is done).
    pub shapes_failed: u64,
    /// Rows in the committed shards.
    pub points: u64,
    /// Committed shard pairs.
    pub shards: u64,
}

/// A dataset's status.
#[derive(Clone, Debug, Serialize)]
pub struct Status {
    /// The world size, when known (plan, completion markers, locks or stats).
    pub world: Option<u32>,
    /// Shapes in the plan.
    pub shapes_planned: Option<u64>,
    /// Every rank of the world (or every rank seen, when the world is unknown).
    pub ranks: Vec<RankStatus>,
    /// Shapes in committed shards.
    pub shapes_done: u64,
    /// Failed shapes of done ranks.
    pub shapes_failed: u64,
    /// Rows in committed shards.
    pub points: u64,
    /// Whether a `manifest.json` that still describes the dataset exists (complete or
    /// partial).
    pub finalized: bool,
    /// What `manifest.json` is.
    pub manifest: ManifestState,
    /// Why the manifest is stale, when it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub manifest_stale: Option<String>,
}

/// What a dataset's `manifest.json` is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ManifestState {
    /// There is none.
    None,
    /// It lists every rank, and exactly what they committed.
    Complete,
    /// Written with `--allow-partial`: it lists exactly what the completed ranks committed,
    /// and names the missing ranks.
    Partial,
    /// It no longer matches the completion markers and their shards (written by an older
    /// gen-dataset, or files were changed by hand): run finalize again.
    Stale,
}

impl Status {
    /// Ranks in `state`.
    pub fn count(&self, state: RankState) -> usize {
        self.ranks.iter().filter(|r| r.state == state).count()
    }

    /// The ranks that need a run, as a Slurm array spec such as `0-3` or `1,4-6`.
    pub fn incomplete_spec(&self) -> String {
        let ranks: Vec<u32> = self
            .ranks
            .iter()
            .filter(|r| r.state.needs_run())
            .map(|r| r.rank)
            .collect();
        ranges(&ranks)
    }

    /// The ranks that need a run or are done with failed shapes (a rerun retries them), as
    /// a Slurm array spec.
    pub fn retry_spec(&self) -> String {
        let ranks: Vec<u32> = self
            .ranks
            .iter()
            .filter(|r| r.state.needs_run() || (r.state == RankState::Done && r.shapes_failed > 0))
            .map(|r| r.rank)
            .collect();
        ranges(&ranks)
    }
}

/// `0,1,2,5,7,8` → `0-2,5,7-8`.
pub fn ranges(sorted: &[u32]) -> String {
    let mut out: Vec<String> = Vec::new();
    let mut i = 0;
    while i < sorted.len() {
        let mut j = i;
        while j + 1 < sorted.len() && sorted[j + 1] == sorted[j] + 1 {
            j += 1;
        }
        out.push(if i == j {
            sorted[i].to_string()
        } else {
            format!("{}-{}", sorted[i], sorted[j])
        });
        i = j + 1;
    }
    out.join(",")
}

/// Rank of a `RRRRR`-prefixed file name (`part-RRRRR-SSS.parquet`, `RRRRR.json`...).
fn rank_of(name: &str) -> Option<u32> {
    let n = name.trim_start_matches('.');
    let n = n.strip_prefix("part-").unwrap_or(n);
    n.get(..5)?.parse().ok()
}

fn names(dir: &Path) -> Vec<String> {
    fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// Reads the status of dataset `root`; `world` overrides what the dataset says.
pub fn status(root: &Path, world: Option<u32>) -> Result<Status, DistributedError> {
    if !root.is_dir() {
        return Err(manifest::file_err(root, "no such dataset folder").into());
    }
    let layout = Layout::new(root);
    let plan_path = Plan::path(root);
    let plan = if plan_path.exists() {
        Some(Plan::read(&plan_path)?)
    } else {
        None
    };
    let comps = manifest::completions(&layout)?;
    // Ranks seen anywhere, and the world size they claim.
    let mut seen: BTreeSet<u32> = comps.keys().copied().collect();
    let mut claimed: Option<u32> = comps.values().map(|c| c.world).max();
    let mut locks: BTreeMap<u32, LockState> = BTreeMap::new();
    for name in names(&root.join("locks")) {
        if let Some(r) = name
            .strip_suffix(".lock")
            .and_then(|n| n.parse::<u32>().ok())
        {
            let st = lock::inspect(&lock::lock_path(root, r));
            if let LockState::Live(h) | LockState::Stale(h, _) = &st {
                claimed = claimed.max(Some(h.world));
            }
            seen.insert(r);
            locks.insert(r, st);
        }
    }
    let mut temps: BTreeSet<u32> = BTreeSet::new();
    let mut committed: BTreeMap<u32, Vec<String>> = BTreeMap::new();
    for dir in ["points", "shapes", "stats", "failures"] {
        for name in names(&root.join(dir)) {
            if let Some(r) = rank_of(&name) {
                seen.insert(r);
                if is_temp_name(&name) {
                    temps.insert(r);
                } else if dir == "shapes" && name.ends_with(".parquet") {
                    committed.entry(r).or_default().push(name);
                }
            }
        }
    }
    for r in seen.iter() {
        if let Ok(Some(st)) = manifest::rank_stats(&layout, *r) {
            claimed = claimed.max(Some(st.world));
        }
    }
    let world = world.or(plan.as_ref().and_then(|p| p.world)).or(claimed);
    let rank_list: Vec<u32> = match world {
        Some(w) => (0..w).collect(),
        None => seen.iter().copied().collect(),
    };
    let owners = match (&plan, world) {
        (Some(p), Some(w)) => Some(rank::owner_of_all(&p.costs(), w)),
        _ => None,
    };
    let mut out = Vec::new();
    for r in rank_list {
        let mut shapes_done = 0;
        let mut points = 0;
        let files = committed.remove(&r).unwrap_or_default();
        for name in &files {
            let rows = read::read_shapes(&root.join("shapes").join(name))
                .map_err(manifest::ManifestError::from)?;
            shapes_done += rows.len() as u64;
            points += rows.iter().map(|x| x.points).sum::<u64>();
        }
        let lock = locks.remove(&r);
        let (state, holder) = match (&lock, comps.contains_key(&r)) {
            (Some(LockState::Live(h)), _) => (RankState::Running, Some(h.clone())),
            (_, true) => (RankState::Done, None),
            (Some(LockState::Stale(h, _)), false) => (RankState::Interrupted, Some(h.clone())),
            (Some(_), false) => (RankState::Interrupted, None),
            (None, false) if !files.is_empty() || temps.contains(&r) => {
                (RankState::Interrupted, None)
            }
            (None, false) => (RankState::NotStarted, None),
        };
        let shapes_failed = if state == RankState::Done {
            manifest::rank_failures(&layout, r)?.len() as u64
        } else {
            0
        };
        out.push(RankStatus {
            rank: r,
            state,
            holder,
            shapes_planned: owners
                .as_ref()
                .map(|o| o.iter().filter(|&&x| x == r).count() as u64),
            shapes_done,
            shapes_failed,
            points,
            shards: files.len() as u64,
        });
    }
    let (manifest, manifest_stale) = manifest_state(&layout);
    Ok(Status {
        world,
        shapes_planned: plan.as_ref().map(|p| p.shapes.len() as u64),
        shapes_done: out.iter().map(|r| r.shapes_done).sum(),
        shapes_failed: out.iter().map(|r| r.shapes_failed).sum(),
        points: out.iter().map(|r| r.points).sum(),
        ranks: out,
        finalized: matches!(manifest, ManifestState::Complete | ManifestState::Partial),
        manifest,
        manifest_stale,
    })
}

/// Reads `manifest.json` and tells whether it still describes the dataset.
fn manifest_state(layout: &Layout) -> (ManifestState, Option<String>) {
    let path = layout.manifest();
    let text = match fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return (ManifestState::None, None),
        Err(e) => return (ManifestState::Stale, Some(format!("cannot be read: {e}"))),
    };
    let m: manifest::Manifest = match serde_json::from_str(&text) {
        Ok(m) => m,
        Err(e) => return (ManifestState::Stale, Some(format!("cannot be read: {e}"))),
    };
    match manifest::manifest_is_current(layout, &m) {
        Ok(()) if m.partial => (ManifestState::Partial, None),
        Ok(()) => (ManifestState::Complete, None),
        Err(why) => (ManifestState::Stale, Some(why)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rank_ranges() {
        assert_eq!(ranges(&[0, 1, 2, 3]), "0-3");
        assert_eq!(ranges(&[1, 3, 4, 5, 9]), "1,3-5,9");
        assert_eq!(ranges(&[]), "");
        assert_eq!(rank_of("part-00012-003.parquet"), Some(12));
        assert_eq!(rank_of(".part-00002-000.parquet.tmp"), Some(2));
        assert_eq!(rank_of("00007.jsonl"), Some(7));
    }

    #[test]
    fn empty_dataset_folder_has_no_ranks() {
        let dir = tempfile::tempdir().unwrap();
        let s = status(dir.path(), None).unwrap();
        assert!(s.ranks.is_empty());
        let s = status(dir.path(), Some(3)).unwrap();
        assert_eq!(s.count(RankState::NotStarted), 3);
        assert_eq!(s.incomplete_spec(), "0-2");
        assert!(status(&dir.path().join("nope"), None).is_err());
    }
}
