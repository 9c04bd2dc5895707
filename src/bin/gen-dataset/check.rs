//! The check verb: validates a dataset for CI and lists every problem.

use clap::Args;
use gen_dataset::dataset::check;
use gen_dataset::run::rebuild;
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of the check verb.
#[derive(Args, Debug)]
pub struct CheckArgs {
    /// The dataset folder (finalised, or a directory of shards without manifest).
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// Print the report as JSON (problems with kind, file, shape, message).
    #[arg(long)]
    pub json: bool,
    /// Check the per-shape tables (surface/, samples/) by their rows only: do not rebuild
    /// each shape from its source to measure surface points, distances and occupancy.
    #[arg(long)]
    pub rows_only: bool,
    #[command(flatten)]
    pub sources: crate::eval::SourceArgs,
}

/// Runs the check verb: exit 0 when clean, 1 when a problem was found.
pub fn run(a: CheckArgs) -> anyhow::Result<ExitCode> {
    let rep = if a.rows_only {
        check::check(&a.out)?
    } else {
        check::check_with(
            &a.out,
            Some(&rebuild::Rebuilder(
                a.sources.sources().with_dataset(&a.out),
            )),
        )?
    };
    if a.json {
        outln!("{}", serde_json::to_string_pretty(&rep)?);
    } else {
        for p in &rep.problems {
            outln!("{p}");
        }
        for n in &rep.notes {
            outln!("note: {n}");
        }
        outln!(
            "gen-dataset check: {}: {} ({} shard pairs, {} shapes, {} rows checked{})",
            a.out.display(),
            if rep.is_clean() {
                "clean".to_string()
            } else {
                format!("{} problems", rep.problems.len())
            },
            rep.shards,
            rep.shapes,
            rep.rows,
            if rep.manifest {
                ", against manifest.json"
            } else {
                ", no manifest"
            }
        );
    }
    Ok(if rep.is_clean() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}
