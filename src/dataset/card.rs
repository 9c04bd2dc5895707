//! The dataset card `README.md`: Hugging Face `configs:` for the points and shapes tables.
//!
//! `datasets.load_dataset(OUT)` reads every Parquet file under a folder as one table unless
//! the folder's `README.md` names its configs; the points and shapes tables have different
//! columns, so without a card it fails. The card lists `points` (the default config) and
//! `shapes`, each one `train` split holding every shape, and a short description made from
//! `manifest.json`. It is written next to the manifest (temporary file, then rename), by a
//! single-rank run and by `gen-dataset finalize`. A `README.md` that gen-dataset did not
//! write (no [`MARKER`] line) is left alone.

use crate::dataset::manifest::{Manifest, ManifestError, file_err};
use crate::dataset::write::{Layout, write_atomic};
use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

/// The line that marks a card as gen-dataset's own (rewritten by every run and finalize).
pub const MARKER: &str = "<!-- gen-dataset dataset card: rewritten by every run and by \
                          `gen-dataset finalize`; delete this line to keep your own edits -->";

/// The configs, one per table: name, glob of its files (relative to the dataset root).
pub const CONFIGS: [(&str, &str); 2] = [
    ("points", "points/*.parquet"),
    ("shapes", "shapes/*.parquet"),
];

/// What [`write()`] did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum CardOutcome {
    /// The card was written.
    Written(PathBuf),
    /// A `README.md` without [`MARKER`] (the user's own) exists and was kept.
    Kept(PathBuf),
}

/// `OUT/README.md`.
pub fn path(layout: &Layout) -> PathBuf {
    layout.root.join("README.md")
}

/// Writes the card of the dataset in `layout` from its `manifest.json` (which must exist).
pub fn write(layout: &Layout) -> Result<CardOutcome, ManifestError> {
    let mpath = layout.manifest();
    let text = fs::read_to_string(&mpath).map_err(|e| file_err(&mpath, e))?;
    let manifest: Manifest = serde_json::from_str(&text).map_err(|e| file_err(&mpath, e))?;
    let out = path(layout);
    if let Ok(existing) = fs::read_to_string(&out)
        && !existing.contains(MARKER)
    {
        return Ok(CardOutcome::Kept(out));
    }
    write_atomic(&out, card_text(&manifest).as_bytes()).map_err(|e| file_err(&out, e))?;
    Ok(CardOutcome::Written(out))
}

/// The card: YAML front matter with the configs, then a description of the dataset.
pub fn card_text(m: &Manifest) -> String {
    let mut s = String::from("---\nconfigs:\n");
    for (n, (name, glob)) in CONFIGS.iter().enumerate() {
        let _ = writeln!(s, "- config_name: {name}\n  data_files:");
        let _ = writeln!(s, "  - split: train\n    path: \"{glob}\"");
        if n == 0 {
            s.push_str("  default: true\n");
        }
    }
    s.push_str("tags:\n- 3d\n- signed-distance-function\n- 3psdf\n---\n\n");
    s.push_str(MARKER);
    s.push_str("\n\n# 3PSDF training data\n\n");
    let t = &m.totals;
    let _ = writeln!(
        s,
        "Written by {} (schema {}, label semantics {}): an octree of depth {} over each \
         shape normalised into the cube [-0.5, 0.5]^3, and every leaf corner labelled inside \
         (0), outside (1) or null (2), with its signed distance (NaN for null).\n",
        m.generator, m.schema_version, m.label_semantics, m.params.depth
    );
    let _ = writeln!(
        s,
        "- shapes: {} ({} failed, listed in `manifest.json`)\n- points: {} (inside {}, \
         outside {}, null {})\n- parameters hash: `{}`",
        t.shapes, t.failed, t.points, t.inside, t.outside, t.null, m.params_hash
    );
    if m.partial {
        let _ = writeln!(
            s,
            "- **partial**: ranks {:?} had not completed when this was finalised",
            m.missing_ranks
        );
    }
    s.push_str(
        "\nTwo tables, each one `train` split holding every shape:\n\n\
         - `points` (the default config, `points/*.parquet`): one row per labelled corner \
         (`shape_id`, lattice `i`, `j`, `k`, `level`, `label`, `sdf`, `surface`, and `x`, \
         `y`, `z` when generated with `--xyz`); one Parquet row group per shape.\n\
         - `shapes` (`shapes/*.parquet`): one row per shape: source, category, where its \
         rows are, its normalisation (`p_cube = scale * p_source + offset`) and counters.\n\n\
         Every column is described in gen-dataset's `schemas/README.md`.\n\n\
         ```python\n\
         import datasets\n\
         points = datasets.load_dataset(\"path/to/dataset\", split=\"train\")\n\
         shapes = datasets.load_dataset(\"path/to/dataset\", \"shapes\", split=\"train\")\n\n\
         import gen_dataset as gd   # per-shape reads, sampling and PyTorch datasets\n\
         ds = gd.open(\"path/to/dataset\")\n\
         ```\n",
    );
    s
}
