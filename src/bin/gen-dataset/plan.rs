//! The plan verb: enumerate the shapes once and write OUT/plan.json for the ranks of a distributed run.

use crate::generate::SettingsArgs;
use clap::Args;
use gen_dataset::distributed::plan::Plan;
use gen_dataset::run::config;
use gen_dataset::run::source::{ShapeJob, SourceSpec};
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

/// Flags of the plan verb.
#[derive(Args, Debug)]
pub struct PlanArgs {
    #[command(flatten)]
    pub settings: SettingsArgs,
    /// Fix the number of ranks in the plan (workers started with another world size are
    /// refused, and `status` knows which ranks have not started).
    #[arg(long, value_name = "N")]
    pub world: Option<u32>,
    /// Replace an existing plan that plans other work (only while no rank has written a shard).
    #[arg(long)]
    pub overwrite: bool,
}

/// Runs the plan verb.
pub fn plan(a: PlanArgs) -> anyhow::Result<ExitCode> {
    let start = Instant::now();
    let overwrite = a.overwrite;
    let world = a.world;
    if world == Some(0) {
        anyhow::bail!("--world must be at least 1");
    }
    let resolved = config::resolve(&a.settings.overrides().map_err(anyhow::Error::msg)?)?;
    let jobs: Vec<ShapeJob> = resolved.inputs.jobs()?.collect::<Result<_, _>>()?;
    let inputs: Vec<String> = match &resolved.inputs {
        SourceSpec::Demo => Vec::new(),
        SourceSpec::Files(list) => list.clone(),
        SourceSpec::ShapeNet(roots, _)
        | SourceSpec::Mgn(roots, _)
        | SourceSpec::Front3d(roots, _) => roots.iter().map(|r| r.display().to_string()).collect(),
    };
    let out = &resolved.run.output;
    let plan = Plan::new(&jobs, &resolved.run.params, inputs, world)?;
    let path = Plan::path(out);
    if path.exists() {
        let old = Plan::read(&path);
        if let Ok(old) = &old
            && old.same_work(&plan)
        {
            outln!(
                "gen-dataset: {} is unchanged ({} shapes, parameters {}…)",
                path.display(),
                plan.shapes.len(),
                &plan.params_hash[..12]
            );
            return Ok(ExitCode::SUCCESS);
        }
        if has_shards(out) {
            anyhow::bail!(
                "{} plans other work (other shapes, parameters or world size) and ranks have already written shards under it; \
                 plan into another --output",
                path.display()
            );
        }
        if !overwrite {
            anyhow::bail!(
                "{} exists and plans other work (other shapes, parameters or world size); use --overwrite to replace it",
                path.display()
            );
        }
    }
    std::fs::create_dir_all(out)
        .map_err(|e| anyhow::anyhow!("{}: cannot create the folder: {e}", out.display()))?;
    plan.write(&path)?;
    let bytes = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    outln!(
        "gen-dataset: planned {} shapes (estimated cost {:.1} MB-equivalent{}) into {} ({:.1} MB) in {:.2} s",
        plan.shapes.len(),
        plan.total_cost as f64 / 1e6,
        world.map(|w| format!(", {w} ranks")).unwrap_or_default(),
        path.display(),
        bytes as f64 / 1e6,
        start.elapsed().as_secs_f64()
    );
    outln!(
        "next: run every rank, e.g. `gen-dataset run --output {} --rank R --world N`, then `gen-dataset finalize {}`",
        out.display(),
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn has_shards(out: &Path) -> bool {
    ["points", "shapes"].iter().any(|d| {
        std::fs::read_dir(out.join(d))
            .map(|rd| rd.filter_map(|e| e.ok()).next().is_some())
            .unwrap_or(false)
    })
}
