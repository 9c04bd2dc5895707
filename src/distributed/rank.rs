//! Which rank of how many this worker is (flags or the engine's environment), and which planned shapes are its share.
//!
//! Precedence, first match wins, separately for the rank and the world size:
//! 1. `--rank` / `--world` flags;
//! 2. Slurm job arrays: rank = `SLURM_ARRAY_TASK_ID` − base, where base is
//!    `GEN_DATASET_ARRAY_BASE` if set (the project's submit script sets 0, so that a
//!    resubmitted subset `--array=1,3` keeps its ranks) else `SLURM_ARRAY_TASK_MIN`;
//!    world = `SLURM_ARRAY_TASK_COUNT`;
//! 3. Slurm steps with several tasks (`srun -n N`): `SLURM_PROCID`, `SLURM_NTASKS`;
//! 4. Kubernetes Indexed Jobs: rank = `JOB_COMPLETION_INDEX` (the world size must come
//!    from `--world`: Kubernetes does not export the completion count);
//! 5. `RANK` / `WORLD_SIZE` (torchrun and most launchers);
//! 6. rank 0 of 1.

use std::fmt;

/// Errors of rank detection.
#[derive(Debug, thiserror::Error)]
pub enum RankError {
    /// An environment variable is not a number.
    #[error("environment variable {name}={value:?} is not a non-negative integer")]
    NotANumber {
        /// The variable.
        name: String,
        /// Its value.
        value: String,
    },
    /// The rank is outside `0..world`.
    #[error(
        "rank {rank} (from {rank_from}) is not below the world size {world} (from {world_from})"
    )]
    OutOfRange {
        /// Rank.
        rank: u32,
        /// Where it came from.
        rank_from: String,
        /// World size.
        world: u32,
        /// Where it came from.
        world_from: String,
    },
    /// The world size is zero.
    #[error("the world size (from {0}) must be at least 1")]
    ZeroWorld(String),
    /// A Kubernetes index without a world size.
    #[error(
        "JOB_COMPLETION_INDEX is set (a Kubernetes Indexed Job) but the world size is not: pass --world N (the Job's completions)"
    )]
    NoWorld,
    /// The Slurm array index is below the base.
    #[error("SLURM_ARRAY_TASK_ID {id} is below the array base {base} (from {from})")]
    BelowBase {
        /// Task id.
        id: u32,
        /// Base.
        base: u32,
        /// The variable the base came from.
        from: String,
    },
}

/// A worker's place in the world, and where each number came from (for messages).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RankWorld {
    /// This worker's rank, `0..world`.
    pub rank: u32,
    /// Number of ranks.
    pub world: u32,
    /// Where the rank came from, e.g. `SLURM_ARRAY_TASK_ID`.
    pub rank_from: String,
    /// Where the world size came from.
    pub world_from: String,
}

impl fmt::Display for RankWorld {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "rank {} of {} (rank from {}, world from {})",
            self.rank, self.world, self.rank_from, self.world_from
        )
    }
}

impl RankWorld {
    /// True when either number came from a flag or the environment (not the default).
    pub fn is_explicit(&self) -> bool {
        self.rank_from != DEFAULT_FROM || self.world_from != DEFAULT_FROM
    }

    /// True when the rank came from a flag or the environment (not the default 0).
    pub fn rank_given(&self) -> bool {
        self.rank_from != DEFAULT_FROM
    }
}

const DEFAULT_FROM: &str = "the default";

/// Detects rank and world from flags and the environment `env` (a lookup such as
/// `|k| std::env::var(k).ok()`); see the module documentation for the precedence.
/// `plan_world` (the plan's world size) is used when neither a flag nor the
/// environment gives one.
pub fn detect(
    flag_rank: Option<u32>,
    flag_world: Option<u32>,
    plan_world: Option<u32>,
    env: impl Fn(&str) -> Option<String>,
) -> Result<RankWorld, RankError> {
    let num = |name: &str| -> Result<Option<u32>, RankError> {
        match env(name) {
            None => Ok(None),
            Some(v) if v.trim().is_empty() => Ok(None),
            Some(v) => v
                .trim()
                .parse::<u32>()
                .map(Some)
                .map_err(|_| RankError::NotANumber {
                    name: name.into(),
                    value: v,
                }),
        }
    };
    // Candidates from the environment: (rank, rank source, world, world source).
    let mut env_rank: Option<(u32, String)> = None;
    let mut env_world: Option<(u32, String)> = None;
    if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
        let (base, from) = match num("GEN_DATASET_ARRAY_BASE")? {
            Some(b) => (b, "GEN_DATASET_ARRAY_BASE"),
            None => (
                num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0),
                "SLURM_ARRAY_TASK_MIN",
            ),
        };
        if id < base {
            return Err(RankError::BelowBase {
                id,
                base,
                from: from.into(),
            });
        }
        env_rank = Some((
            id - base,
            format!("SLURM_ARRAY_TASK_ID={id} minus {from}={base}"),
        ));
        env_world =
            num("SLURM_ARRAY_TASK_COUNT")?.map(|n| (n, format!("SLURM_ARRAY_TASK_COUNT={n}")));
    } else if let (Some(n), Some(id)) = (num("SLURM_NTASKS")?, num("SLURM_PROCID")?)
        && n > 1
    {
        env_rank = Some((id, format!("SLURM_PROCID={id}")));
        env_world = Some((n, format!("SLURM_NTASKS={n}")));
    } else if let Some(idx) = num("JOB_COMPLETION_INDEX")? {
        env_rank = Some((idx, format!("JOB_COMPLETION_INDEX={idx}")));
        if flag_world.is_none() && plan_world.is_none() {
            return Err(RankError::NoWorld);
        }
    } else if let Some(r) = num("RANK")? {
        env_rank = Some((r, format!("RANK={r}")));
        env_world = num("WORLD_SIZE")?.map(|n| (n, format!("WORLD_SIZE={n}")));
    } else if let Some(n) = num("WORLD_SIZE")? {
        env_world = Some((n, format!("WORLD_SIZE={n}")));
    }
    let (rank, rank_from) = match flag_rank {
        Some(r) => (r, "--rank".to_string()),
        None => env_rank.unwrap_or((0, DEFAULT_FROM.into())),
    };
    let (world, world_from) = match flag_world {
        Some(w) => (w, "--world".to_string()),
        None => env_world
            .or(plan_world.map(|w| (w, "plan.json".to_string())))
            .unwrap_or((1, DEFAULT_FROM.into())),
    };
    if world == 0 {
        return Err(RankError::ZeroWorld(world_from));
    }
    if rank >= world {
        return Err(RankError::OutOfRange {
            rank,
            rank_from,
            world,
            world_from,
        });
    }
    Ok(RankWorld {
        rank,
        world,
        rank_from,
        world_from,
    })
}

/// The rank that owns item `index` of a plan with `costs` among `world` ranks.
///
/// The rule: contiguous cost-balanced ranges of the sorted plan. With `P` the cost of the
/// items before `index`, `c` its own cost (at least 1) and `T` the total, the item goes
/// to rank `floor((P + c/2) · world / T)`: the rank whose equal slice of the cost line
/// holds the item's midpoint. Every rank's share is within one item's cost of `T/world`;
/// the same plan and world always give the same shares.
pub fn owner_of_all(costs: &[u64], world: u32) -> Vec<u32> {
    let world = world.max(1) as u128;
    let cost = |c: u64| c.max(1) as u128;
    let total: u128 = costs.iter().map(|&c| cost(c)).sum();
    let mut before: u128 = 0;
    costs
        .iter()
        .map(|&c| {
            let c = cost(c);
            let r = ((2 * before + c) * world / (2 * total)).min(world - 1);
            before += c;
            r as u32
        })
        .collect()
}

/// The indices (into the plan) of rank `rank`'s share, in plan order; see
/// [`owner_of_all`] for the rule.
pub fn share(costs: &[u64], rank: u32, world: u32) -> Vec<usize> {
    owner_of_all(costs, world)
        .into_iter()
        .enumerate()
        .filter(|&(_, r)| r == rank)
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: HashMap<String, String> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn slurm_array_relative_to_min_or_base() {
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "7"),
            ("SLURM_ARRAY_TASK_MIN", "5"),
            ("SLURM_ARRAY_TASK_COUNT", "4"),
        ]);
        let rw = detect(None, None, None, e).unwrap();
        assert_eq!((rw.rank, rw.world), (2, 4));
        assert!(rw.rank_from.contains("SLURM_ARRAY_TASK_ID"));
        // A resubmitted subset keeps its ranks with the base set to 0 and --world given.
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("GEN_DATASET_ARRAY_BASE", "0"),
        ]);
        let rw = detect(None, Some(4), None, e).unwrap();
        assert_eq!((rw.rank, rw.world), (3, 4));
        // Without --world the subset's count would be used and rank 3 of 2 is refused.
        let e = env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("GEN_DATASET_ARRAY_BASE", "0"),
        ]);
        let err = detect(None, None, None, e).unwrap_err().to_string();
        assert!(err.contains("not below the world size 2"), "{err}");
    }

    #[test]
    fn kubernetes_index_needs_world() {
        let e = env(&[("JOB_COMPLETION_INDEX", "3")]);
        assert!(matches!(
            detect(None, None, None, &e).unwrap_err(),
            RankError::NoWorld
        ));
        let rw = detect(None, Some(8), None, &e).unwrap();
        assert_eq!((rw.rank, rw.world), (3, 8));
        let rw = detect(None, None, Some(5), &e).unwrap();
        assert_eq!((rw.rank, rw.world), (3, 5));
        assert_eq!(rw.world_from, "plan.json");
        assert_eq!(rw.rank_from, "JOB_COMPLETION_INDEX=3");
    }

    #[test]
    fn rank_world_size_and_flags() {
        let e = env(&[("RANK", "1"), ("WORLD_SIZE", "3")]);
        let rw = detect(None, None, None, &e).unwrap();
        assert_eq!((rw.rank, rw.world), (1, 3));
        assert!(rw.is_explicit());
        // Flags win over the environment.
        let rw = detect(Some(0), Some(2), None, &e).unwrap();
        assert_eq!((rw.rank, rw.world), (0, 2));
        let rw = detect(None, None, None, env(&[])).unwrap();
        assert_eq!((rw.rank, rw.world), (0, 1));
        assert!(!rw.is_explicit());
        let err = detect(None, None, None, env(&[("RANK", "x")]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("RANK=\"x\""), "{err}");
        assert!(detect(Some(2), Some(2), None, env(&[])).is_err());
        assert!(detect(None, Some(0), None, env(&[])).is_err());
        // srun -n 4
        let e = env(&[("SLURM_NTASKS", "4"), ("SLURM_PROCID", "2")]);
        let rw = detect(None, None, None, e).unwrap();
        assert_eq!((rw.rank, rw.world), (2, 4));
        // A single-task Slurm job is rank 0 of 1.
        let e = env(&[("SLURM_NTASKS", "1"), ("SLURM_PROCID", "0")]);
        assert_eq!(detect(None, None, None, e).unwrap().world, 1);
    }

    #[test]
    fn shares_partition_the_plan_contiguously_and_balance_cost() {
        let costs: Vec<u64> = (0..1000u64).map(|i| 1 + (i * 7919) % 1000).collect();
        let total: u64 = costs.iter().sum();
        let max = *costs.iter().max().unwrap();
        for world in [1u32, 2, 3, 4, 7, 16] {
            let owners = owner_of_all(&costs, world);
            assert!(owners.windows(2).all(|w| w[0] <= w[1]), "contiguous");
            let mut all: Vec<usize> = Vec::new();
            for r in 0..world {
                let s = share(&costs, r, world);
                let c: u64 = s.iter().map(|&i| costs[i]).sum();
                let ideal = total as f64 / world as f64;
                assert!(
                    (c as f64 - ideal).abs() <= max as f64,
                    "world {world} rank {r}: {c} vs {ideal}"
                );
                all.extend(s);
            }
            all.sort_unstable();
            assert_eq!(all, (0..costs.len()).collect::<Vec<_>>());
        }
        // More ranks than shapes: every shape once, some ranks empty.
        let owners = owner_of_all(&[5, 5], 4);
        assert_eq!(owners, [1, 3]);
        assert!(share(&[], 0, 3).is_empty());
    }
}
