//! The dataset card `README.md`: Hugging Face `configs:` for every table written, and the
//! features of the labelled tables with `label` as a class (`inside`, `outside`, `null`).
//!
//! `datasets.load_dataset(OUT)` reads every Parquet file under a folder as one table unless
//! the folder's `README.md` names its configs; the tables have different columns, so without
//! a card it fails. The card lists `points` (the default config), `shapes` and each per-shape
//! table the run wrote (`surface`, `samples`, `views`), each one `train` split holding every
//! shape; `dataset_info` gives the columns of `points` and `samples` with `label` as a
//! `ClassLabel`; then a short description made from `manifest.json`, which says which
//! folder to give pandas, pyarrow, polars and DuckDB (the root holds the card and the
//! manifest too). It is written next to the manifest (temporary file, then rename), by a
//! single-rank run and by `gen-dataset finalize`. A `README.md` that gen-dataset did not
//! write (no [`MARKER`] line) is left alone.

use crate::dataset::manifest::{Manifest, ManifestError, file_err};
use crate::dataset::schema::{points_schema, samples_schema};
use crate::dataset::write::files::TABLES;
use crate::dataset::write::{Layout, write_atomic};
use arrow_schema::{DataType, Schema};
use std::fmt::Write as _;
use std::fs;
use std::path::PathBuf;

/// The line that marks a card as gen-dataset's own (rewritten by every run and finalize).
pub const MARKER: &str = "<!-- gen-dataset dataset card: rewritten by every run and by \
                          `gen-dataset finalize`; delete this line to keep your own edits -->";

/// The configs every dataset has, one per table: name, glob of its files (relative to the
/// dataset root). The per-shape tables a run wrote follow them ([`configs`]).
pub const CONFIGS: [(&str, &str); 2] = [
    ("points", "points/*.parquet"),
    ("shapes", "shapes/*.parquet"),
];

/// The names of `label`'s classes, by value (label rules v1).
pub const LABEL_NAMES: [&str; 3] = ["inside", "outside", "null"];

/// The tables of the dataset `m` describes, in card order: points, shapes, then the
/// per-shape tables that have files.
pub fn configs(m: &Manifest) -> Vec<&'static str> {
    let written = |t: &str| {
        m.shards
            .iter()
            .any(|s| s.tables.iter().any(|f| f.table == t))
    };
    CONFIGS
        .iter()
        .map(|c| c.0)
        .chain(TABLES.into_iter().filter(|t| written(t)))
        .collect()
}

/// A column's Hugging Face dtype, None for a type the card does not describe.
fn hf_dtype(t: &DataType) -> Option<&'static str> {
    Some(match t {
        DataType::Utf8 => "string",
        DataType::Dictionary(_, v) if **v == DataType::Utf8 => "string",
        DataType::UInt8 => "uint8",
        DataType::UInt16 => "uint16",
        DataType::UInt32 => "uint32",
        DataType::UInt64 => "uint64",
        DataType::Float32 => "float32",
        DataType::Float64 => "float64",
        _ => return None,
    })
}

/// The `dataset_info` entry of config `name`: its columns, `label` as a class label.
fn features(name: &str, schema: &Schema, s: &mut String) {
    let _ = writeln!(s, "- config_name: {name}\n  features:");
    for f in schema.fields() {
        let _ = writeln!(s, "  - name: {}", f.name());
        if f.name() == "label" {
            s.push_str("    dtype:\n      class_label:\n        names:\n");
            for (v, n) in LABEL_NAMES.iter().enumerate() {
                // Quoted: a bare `null` is YAML's null.
                let _ = writeln!(s, "          '{v}': '{n}'");
            }
        } else {
            let dtype = hf_dtype(f.data_type()).expect("a column type the card describes");
            let _ = writeln!(s, "    dtype: {dtype}");
        }
    }
}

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
    let tables = configs(m);
    for (n, name) in tables.iter().enumerate() {
        let _ = writeln!(s, "- config_name: {name}\n  data_files:");
        let _ = writeln!(s, "  - split: train\n    path: \"{name}/*.parquet\"");
        if n == 0 {
            s.push_str("  default: true\n");
        }
    }
    s.push_str("dataset_info:\n");
    features("points", &points_schema(m.params.xyz), &mut s);
    if tables.contains(&"samples") {
        features("samples", &samples_schema(), &mut s);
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
    let _ = writeln!(
        s,
        "\nTables, each one config with one `train` split holding every shape: {}.\n\n\
         - `points` (the default config, `points/*.parquet`): one row per labelled corner \
         (`shape_id`, lattice `i`, `j`, `k`, `level`, `label`, `sdf`, `surface`, and `x`, \
         `y`, `z` when generated with `--xyz`); one Parquet row group per shape. `label` is \
         a class: 0 inside, 1 outside, 2 null.\n\
         - `shapes` (`shapes/*.parquet`): one row per shape: source, category, where its \
         rows are, its normalisation (`p_cube = scale * p_source + offset`) and counters.\n\
         - `surface`, `samples`, `views` (when written): surface point clouds, query points \
         with their targets, rendered views; one row group per shape.\n\n\
         Every column, and the `gen_dataset.*` key-value metadata of each Parquet file's \
         footer (`pyarrow.parquet.read_metadata(f).metadata`), is described in gen-dataset's \
         `schemas/README.md`.\n",
        tables
            .iter()
            .map(|t| format!("`{t}`"))
            .collect::<Vec<_>>()
            .join(", ")
    );
    s.push_str(
        "The folder also holds this card, `manifest.json` and the run's records, so give \
         other readers a table's folder, not the root:\n\n\
         ```python\n\
         import datasets\n\
         points = datasets.load_dataset(\"path/to/dataset\", split=\"train\")\n\
         shapes = datasets.load_dataset(\"path/to/dataset\", \"shapes\", split=\"train\")\n\n\
         import pandas as pd, pyarrow.dataset as pads, polars as pl\n\
         df = pd.read_parquet(\"path/to/dataset/points\")\n\
         table = pads.dataset(\"path/to/dataset/points\").to_table()\n\
         lf = pl.scan_parquet(\"path/to/dataset/points/*.parquet\")\n\n\
         import gen_dataset as gd   # per-shape reads, sampling and PyTorch datasets\n\
         ds = gd.open(\"path/to/dataset\")\n\
         ```\n",
    );
    s
}
