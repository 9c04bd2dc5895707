//! The preview verb: label slices and shaded renders as PNG, and an HTML report.

use crate::eval::select;
use crate::mesh::safe_name;
use anyhow::Context;
use clap::Args;
use gen_dataset::field::marching::Field;
use gen_dataset::inspect::report::{self, ReportEntry};
use gen_dataset::inspect::{eval, preview, reconstruct, views};
use gen_dataset::mesh::topology;
use std::collections::HashSet;
use std::path::PathBuf;
use std::process::ExitCode;

/// Flags of the preview verb.
#[derive(Args, Debug)]
pub struct PreviewArgs {
    /// The dataset folder.
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// Shapes to draw (repeatable); required unless --report (which draws every shape
    /// when none is given).
    #[arg(long, value_name = "ID")]
    pub shape: Vec<String>,
    /// Folder for the pictures (one shape without --report: its six PNGs; otherwise one
    /// sub-folder per shape and index.html).
    #[arg(long, short, value_name = "DIR")]
    pub output: PathBuf,
    /// Width and height of every picture in pixels.
    #[arg(long, value_name = "PX", default_value_t = 512)]
    pub size: u32,
    /// Vertex placement of the rendered mesh (see `mesh --field`).
    #[arg(long, value_enum, default_value_t = Field::Label)]
    pub field: Field,
    /// Also write DIR/index.html with every shape's numbers (counts, mesh topology,
    /// accuracy against the input) and thumbnails, and a few of its rendered views when the
    /// dataset has them (--views).
    #[arg(long)]
    pub report: bool,
    /// Points sampled per mesh for the report's accuracy figures.
    #[arg(long, value_name = "N", default_value_t = 20_000, value_parser = crate::eval::samples_flag)]
    pub samples: usize,
}

/// Runs the preview verb.
pub fn run(a: PreviewArgs) -> anyhow::Result<ExitCode> {
    if a.shape.is_empty() && !a.report {
        anyhow::bail!("name a shape with --shape ID (or use --report for every shape)");
    }
    if !(16..=4096).contains(&a.size) {
        anyhow::bail!("--size {} is outside 16..=4096", a.size);
    }
    let rows = select(&a.out, &a.shape)?;
    std::fs::create_dir_all(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    let flat = rows.len() == 1 && !a.report;
    let mut used = HashSet::new();
    let mut entries = Vec::new();
    for row in &rows {
        let rec = reconstruct::reconstruct(&a.out, row, a.field)?;
        let mut sub = safe_name(&row.shape_id);
        while !used.insert(sub.clone()) {
            sub.push('_');
        }
        let dir = if flat {
            a.output.clone()
        } else {
            a.output.join(&sub)
        };
        let files = preview::write_previews(&rec, &dir, a.size)?;
        for f in &files {
            outln!("{}", f.display());
        }
        if a.report {
            let shown = views::write_views(&a.out, row, &dir, views::REPORT_VIEWS)
                .map_err(|e| e.to_string());
            for f in shown.iter().flatten() {
                outln!("{}", dir.join(f).display());
            }
            let metrics = eval::evaluate_shape(&a.out, row, a.field, a.samples, eval::DEFAULT_TAU)
                .map(|e| e.metrics)
                .map_err(|e| e.to_string());
            entries.push(ReportEntry {
                shape_id: row.shape_id.clone(),
                source: row.source.clone(),
                depth: row.depth,
                points: row.points,
                counts: row.counts,
                surface_cells: row.surface_cells,
                topology: Some(topology::topology(&rec.mesh)),
                metrics,
                images: preview::FILES
                    .iter()
                    .map(|f| format!("{sub}/{f}"))
                    .collect(),
                views: shown.map(|files| files.iter().map(|f| format!("{sub}/{f}")).collect()),
            });
        }
    }
    if a.report {
        let path = report::write_report(&a.output, &a.out.display().to_string(), &entries)
            .with_context(|| format!("writing the report into {}", a.output.display()))?;
        outln!("report: {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
