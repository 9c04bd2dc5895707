//! The status verb: ranks done, running and not started, shapes done and failed, points so far.

use clap::Args;
use gen_dataset::distributed::status::{self, ManifestState, RankState};
use gen_dataset::run::progress::human_count;
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of the status verb.
#[derive(Args, Debug)]
pub struct StatusArgs {
    /// The dataset directory.
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
    /// The number of ranks, when the plan does not fix it and no rank has said it.
    #[arg(long, value_name = "N")]
    pub world: Option<u32>,
    /// Print the status as JSON.
    #[arg(long, conflicts_with = "incomplete")]
    pub json: bool,
    /// Print only the ranks that need a run (interrupted or not started), as a Slurm
    /// array spec such as `0-3` or `1,4-6` (empty when none).
    #[arg(long)]
    pub incomplete: bool,
    /// With --incomplete: also the done ranks with failed shapes (a rerun of a done rank
    /// retries its failed shapes and keeps what it committed).
    #[arg(long, requires = "incomplete")]
    pub failed: bool,
}

/// Runs the status verb.
pub fn status(a: StatusArgs) -> anyhow::Result<ExitCode> {
    let s = status::status(&a.output, a.world)?;
    if a.incomplete {
        if s.world.is_none() {
            anyhow::bail!(
                "{}: the world size is unknown (no plan --world, no rank has started): pass --world N",
                a.output.display()
            );
        }
        outln!(
            "{}",
            if a.failed {
                s.retry_spec()
            } else {
                s.incomplete_spec()
            }
        );
        return Ok(ExitCode::SUCCESS);
    }
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(ExitCode::SUCCESS);
    }
    outln!(
        "{}: {} ranks: {} done, {} running, {} interrupted, {} not started{}",
        a.output.display(),
        s.world
            .map(|w| w.to_string())
            .unwrap_or_else(|| format!("{} seen (world size unknown)", s.ranks.len())),
        s.count(RankState::Done),
        s.count(RankState::Running),
        s.count(RankState::Interrupted),
        s.count(RankState::NotStarted),
        match s.manifest {
            ManifestState::None => String::new(),
            ManifestState::Complete => "; finalized".into(),
            ManifestState::Partial => "; finalized (partial)".into(),
            ManifestState::Stale => format!(
                "; manifest.json is STALE ({}): run finalize again",
                s.manifest_stale
                    .as_deref()
                    .unwrap_or("it does not match the ranks")
            ),
        }
    );
    outln!(
        "shapes: {} done{}, {} failed; points so far: {}",
        s.shapes_done,
        s.shapes_planned
            .map(|p| format!(" of {p} planned"))
            .unwrap_or_default(),
        s.shapes_failed,
        human_count(s.points)
    );
    for r in &s.ranks {
        let state = match r.state {
            RankState::Done => "done",
            RankState::Running => "running",
            RankState::Interrupted => "interrupted",
            RankState::NotStarted => "not started",
        };
        outln!(
            "  rank {:>5}: {:<11} shapes {}{} done, {} failed, {} points, {} shards{}",
            r.rank,
            state,
            r.shapes_done,
            r.shapes_planned
                .map(|p| format!("/{p}"))
                .unwrap_or_default(),
            r.shapes_failed,
            human_count(r.points),
            r.shards,
            r.holder
                .as_ref()
                .map(|h| format!(" (pid {} on {})", h.pid, h.host))
                .unwrap_or_default()
        );
    }
    Ok(ExitCode::SUCCESS)
}
