//! The finalize verb: check that every rank is complete and write OUT/manifest.json.

use clap::Args;
use gen_dataset::distributed::finalize;
use gen_dataset::run::progress::human_count;
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of the finalize verb.
#[derive(Args, Debug)]
pub struct FinalizeArgs {
    /// The dataset directory.
    #[arg(value_name = "OUT")]
    pub output: PathBuf,
    /// Write the manifest even if some ranks have not completed (marked `partial`, with
    /// the missing ranks listed).
    #[arg(long)]
    pub allow_partial: bool,
}

/// Runs the finalize verb.
pub fn finalize(a: FinalizeArgs) -> anyhow::Result<ExitCode> {
    let f = finalize::finalize_dataset(&a.output, a.allow_partial)?;
    let m = &f.manifest;
    outln!(
        "gen-dataset: {} written: {} ranks{}, {} shard pairs, {} shapes, {} failed, {} points",
        f.path.display(),
        m.world,
        if m.partial {
            format!(" (PARTIAL: ranks {:?} missing)", m.missing_ranks)
        } else {
            String::new()
        },
        m.shards.len(),
        m.totals.shapes,
        m.totals.failed,
        human_count(m.totals.points)
    );
    Ok(ExitCode::SUCCESS)
}
