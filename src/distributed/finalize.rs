//! `gen-dataset finalize`: checks a (multi-rank) dataset against its plan and writes
//! `manifest.json`.

use super::DistributedError;
use crate::dataset::manifest::{
    Completion, Gathered, Manifest, ManifestError, completions, file_err, inconsistent,
    write_manifest,
};
use crate::dataset::params::Params;
use crate::dataset::read;
use crate::dataset::schema::keys;
use crate::dataset::write::Layout;
use crate::distributed::plan::Plan;
use crate::distributed::rank;
use crate::run::lock::{self, LockState};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

/// What [`finalize_dataset`] wrote.
#[derive(Clone, Debug)]
pub struct Finalized {
    /// `manifest.json`.
    pub path: PathBuf,
    /// Its content.
    pub manifest: Manifest,
}

/// `gen-dataset finalize`: checks a (multi-rank) dataset and writes `manifest.json`.
///
/// The world size and parameters come from `OUT/plan.json` when there is one (else from
/// the completion markers and the shards' metadata). Refused, naming what is wrong:
/// a rank without a completion marker (unless `allow_partial`), ranks that ran with
/// another world size or other parameters, a shape in two shards, a shape in a rank's
/// shards that is not in that rank's share of the plan, or a planned shape of a
/// completed rank that is neither in a shard nor in the failure list. Refused too while a
/// rank is running (a live lock), with or without `allow_partial`: its next commit would
/// make the manifest stale (and remove it).
pub fn finalize_dataset(root: &Path, allow_partial: bool) -> Result<Finalized, DistributedError> {
    let layout = Layout::new(root);
    if !root.is_dir() {
        return Err(file_err(root, "no such dataset folder").into());
    }
    let plan_path = Plan::path(root);
    let plan = if plan_path.exists() {
        Some(Plan::read(&plan_path)?)
    } else {
        None
    };
    refuse_running(root)?;
    let comps = completions(&layout)?;
    let worlds: std::collections::BTreeSet<u32> = comps.values().map(|c| c.world).collect();
    if worlds.len() > 1 {
        return Err(inconsistent(
            root,
            format!(
                "ranks completed with different world sizes {worlds:?}; rerun them with one world size"
            ),
        ).into());
    }
    let comp_world = worlds.iter().next().copied();
    let world = match (plan.as_ref().and_then(|p| p.world), comp_world) {
        (Some(p), Some(c)) if p != c => {
            return Err(inconsistent(
                &plan_path,
                format!("the plan is for {p} ranks but ranks completed with world size {c}"),
            )
            .into());
        }
        (Some(p), _) => p,
        (None, Some(c)) => c,
        (None, None) => {
            if allow_partial {
                1
            } else {
                return Err(ManifestError::Incomplete(vec![0]).into());
            }
        }
    };
    let params = match &plan {
        Some(p) => p.params.clone(),
        None => params_from_shards(&layout, &comps)?,
    };
    let hash = params.hash();
    for c in comps.values() {
        if c.params_hash != hash {
            return Err(inconsistent(
                &layout.completion(c.rank),
                format!(
                    "rank {} ran with parameters {}…, the dataset's are {}…",
                    c.rank,
                    c.params_hash.get(..12).unwrap_or(&c.params_hash),
                    &hash[..12]
                ),
            )
            .into());
        }
    }
    let (path, manifest) = write_manifest(
        &layout,
        &params,
        &[],
        &comps,
        world,
        allow_partial,
        |g| match &plan {
            Some(plan) => check_against_plan(&layout, plan, world, g),
            None => Ok(()),
        },
    )?;
    crate::dataset::card::write(&layout)?;
    Ok(Finalized { path, manifest })
}

/// Refuses while a live worker holds a rank's lock.
fn refuse_running(root: &Path) -> Result<(), DistributedError> {
    let mut ranks = Vec::new();
    let mut holders = Vec::new();
    let names = std::fs::read_dir(root.join("locks"))
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok());
    for e in names {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(r) = name
            .strip_suffix(".lock")
            .and_then(|n| n.parse::<u32>().ok())
        else {
            continue;
        };
        if let LockState::Live(h) = lock::inspect(&e.path()) {
            ranks.push(r);
            holders.push(format!("rank {r}: pid {} on {}", h.pid, h.host));
        }
    }
    if ranks.is_empty() {
        return Ok(());
    }
    ranks.sort_unstable();
    holders.sort();
    Err(DistributedError::Running {
        path: root.to_path_buf(),
        ranks: super::status::ranges(&ranks),
        holders: holders.join(", "),
    })
}

fn params_from_shards(
    layout: &Layout,
    comps: &BTreeMap<u32, Completion>,
) -> Result<Params, ManifestError> {
    let first = comps
        .values()
        .flat_map(|c| c.shards.first())
        .next()
        .ok_or_else(|| {
            inconsistent(
                &layout.root,
                "there is no plan.json and no shard to read the parameters from",
            )
        })?;
    let path = layout.root.join(first);
    let meta = read::file_meta(&path)?;
    let json = meta
        .kv
        .get(keys::PARAMS)
        .ok_or_else(|| file_err(&path, "has no gen_dataset.params metadata"))?;
    serde_json::from_str(json).map_err(|e| file_err(&path, format!("gen_dataset.params: {e}")))
}

/// Every shard's shapes belong to its rank's share; every planned shape of a completed
/// rank is in a shard or in the failure list.
fn check_against_plan(
    layout: &Layout,
    plan: &Plan,
    world: u32,
    g: &Gathered,
) -> Result<(), ManifestError> {
    let Gathered {
        shards,
        shard_rank,
        failures,
        failed_rank,
        completions: comps,
    } = *g;
    let owners = rank::owner_of_all(&plan.costs(), world);
    let owner: HashMap<&str, u32> = plan
        .shapes
        .iter()
        .zip(&owners)
        .map(|(s, &r)| (s.id.as_str(), r))
        .collect();
    let mut accounted: HashMap<&str, ()> = HashMap::new();
    for (s, &r) in shards.iter().zip(shard_rank) {
        for id in &s.shape_ids {
            match owner.get(id.as_str()) {
                Some(&o) if o == r => {}
                Some(&o) => {
                    return Err(inconsistent(
                        &layout.root.join(&s.points),
                        format!("holds shape {id} of rank {o}'s share, but it is rank {r}'s shard"),
                    ));
                }
                None => {
                    return Err(inconsistent(
                        &layout.root.join(&s.points),
                        format!("holds shape {id}, which is not in plan.json"),
                    ));
                }
            }
            accounted.insert(id.as_str(), ());
        }
    }
    for (f, &r) in failures.iter().zip(failed_rank) {
        if owner.get(f.shape_id.as_str()) != Some(&r) {
            return Err(inconsistent(
                &layout.failures(r),
                format!(
                    "lists shape {} which is not in rank {r}'s share",
                    f.shape_id
                ),
            ));
        }
        accounted.insert(f.shape_id.as_str(), ());
    }
    let lost: Vec<&str> = plan
        .shapes
        .iter()
        .zip(&owners)
        .filter(|(s, r)| comps.contains_key(r) && !accounted.contains_key(s.id.as_str()))
        .map(|(s, _)| s.id.as_str())
        .take(10)
        .collect();
    if !lost.is_empty() {
        return Err(inconsistent(
            &layout.root,
            format!(
                "planned shapes of completed ranks are neither in a shard nor in the failure list: {}; rerun their ranks",
                lost.join(", ")
            ),
        ));
    }
    Ok(())
}
