//! The output schemas (points, shapes, surface, samples, views), their versions and the Parquet metadata keys, defined once.
//!
//! `schemas/` documents these; a golden test keeps `schemas/*.json` equal to what
//! [`describe`] prints from the definitions here.

use arrow_schema::{DataType, Field, Schema};
use serde::Serialize;
use std::sync::Arc;

/// Version of the Parquet schemas (points, shapes) and the manifest layout.
pub const SCHEMA_VERSION: &str = "1.4.0";
/// Version of the label semantics (rules v1).
pub const LABEL_SEMANTICS: &str = "3";
/// What to tell a user whose dataset has label semantics `found` (not
/// [`LABEL_SEMANTICS`]): older versions mean labels made under older rules, to regenerate.
pub fn semantics_problem(found: Option<&str>) -> String {
    match found {
        None => format!("no label semantics recorded (this version writes {LABEL_SEMANTICS})"),
        Some(v) if v.parse::<u32>().ok() < LABEL_SEMANTICS.parse::<u32>().ok() => format!(
            "label semantics {v} is older than {LABEL_SEMANTICS}: its labels follow older rules \
             (semantics 2 orients faces by free space, schemas/README.md \"Orientation\"; \
             semantics 3 gives an exact tie between a closed part and a sheet to the closed \
             part, so furniture standing on a floor is inside down to the floor, \
             schemas/README.md \"Ties\"); regenerate the dataset with this version (same \
             command, --overwrite)"
        ),
        Some(v) => format!(
            "label semantics {v} is not {LABEL_SEMANTICS}, which this version reads \
             (written by a newer gen-dataset?)"
        ),
    }
}

/// Name and version of this generator.
pub const GENERATOR: &str = concat!("gen-dataset ", env!("CARGO_PKG_VERSION"));

/// Parquet key-value metadata keys written in every shard.
pub mod keys {
    /// [`super::SCHEMA_VERSION`].
    pub const SCHEMA_VERSION: &str = "gen_dataset.schema_version";
    /// [`super::LABEL_SEMANTICS`].
    pub const LABEL_SEMANTICS: &str = "gen_dataset.label_semantics";
    /// Octree depth `D`.
    pub const DEPTH: &str = "gen_dataset.depth";
    /// The cube lattice coordinates live in, as JSON `{"min": [...], "max": [...]}`.
    pub const CUBE: &str = "gen_dataset.cube";
    /// The normalisation as JSON (fit with margin, or the fixed box).
    pub const NORMALISATION: &str = "gen_dataset.normalisation";
    /// Every row-affecting parameter as JSON.
    pub const PARAMS: &str = "gen_dataset.params";
    /// SHA-256 of the canonical JSON of the row-affecting parameters.
    pub const PARAMS_HASH: &str = "gen_dataset.params_hash";
    /// [`super::GENERATOR`].
    pub const GENERATOR: &str = "gen_dataset.generator";
    /// Which table the file holds: `points`, `shapes`, or a per-shape table (`surface`,
    /// `samples`).
    pub const TABLE: &str = "gen_dataset.table";
    /// The absolute folder the run that wrote the shard started in: relative `source`
    /// paths of the shapes table are relative to it.
    pub const SOURCE_ROOT: &str = "gen_dataset.source_root";
    /// Number of ranks of the run that wrote the shard, when more than 1 (absent: 1).
    pub const WORLD: &str = "gen_dataset.world";
}

/// Columns of a points shard (one row per labelled corner, one row group per shape).
pub fn points_schema(xyz: bool) -> Arc<Schema> {
    let mut fields = vec![
        Field::new_dictionary("shape_id", DataType::Int32, DataType::Utf8, false),
        Field::new("i", DataType::UInt16, false),
        Field::new("j", DataType::UInt16, false),
        Field::new("k", DataType::UInt16, false),
        Field::new("level", DataType::UInt8, false),
        Field::new("label", DataType::UInt8, false),
        Field::new("sdf", DataType::Float32, false),
        Field::new("surface", DataType::UInt8, false),
    ];
    if xyz {
        for c in ["x", "y", "z"] {
            fields.push(Field::new(c, DataType::Float32, false));
        }
    }
    Arc::new(Schema::new(fields))
}

/// Columns of a shapes shard (one row per shape of the matching points shard).
pub fn shapes_schema() -> Arc<Schema> {
    use DataType::*;
    let u64s = [
        "points",
        "inside",
        "outside",
        "null",
        "surface_cells",
        "empty_leaves",
        "vertices_in",
        "faces_in",
        "faces_kept",
        "vertices_removed",
        "faces_degenerate",
        "faces_duplicate",
        "faces_opposite_pairs",
        "faces_flipped",
        "faces_unseen",
        "faces_propagated",
        "faces_by_normals",
        "faces_by_volume",
        "faces_ambiguous",
        "faces_double_sided_removed",
        "interior_viewpoints",
        "orient_rays",
        "vertices_outside_box",
    ];
    let secs = [
        "t_load_s",
        "t_clean_s",
        "t_orient_s",
        "t_normalise_s",
        "t_octree_s",
        "t_label_s",
        "t_total_s",
    ];
    let mut fields = vec![
        Field::new("shape_id", Utf8, false),
        Field::new("source", Utf8, false),
        Field::new("dataset", Utf8, false),
        Field::new("category", Utf8, true),
        Field::new("points_shard", Utf8, false),
        Field::new("row_group", UInt32, false),
        Field::new("depth", UInt8, false),
        Field::new("scale", Float64, false),
        Field::new("offset_x", Float64, false),
        Field::new("offset_y", Float64, false),
        Field::new("offset_z", Float64, false),
    ];
    fields.extend(u64s.iter().map(|n| Field::new(*n, UInt64, false)));
    fields.extend(secs.iter().map(|n| Field::new(*n, Float64, false)));
    fields.push(Field::new("source_sha256", Utf8, false));
    fields.push(Field::new("warnings", Utf8, true));
    fields.push(Field::new("occupancy_method", Utf8, true));
    Arc::new(Schema::new(fields))
}

/// Columns of a surface shard (`--surface-points`): one row per surface point, the sets of
/// a shape in one row group, in ascending set size.
pub fn surface_schema() -> Arc<Schema> {
    let mut fields = vec![
        Field::new_dictionary("shape_id", DataType::Int32, DataType::Utf8, false),
        Field::new("set", DataType::UInt32, false),
    ];
    for c in ["x", "y", "z", "nx", "ny", "nz"] {
        fields.push(Field::new(c, DataType::Float32, false));
    }
    fields.push(Field::new("face", DataType::UInt32, false));
    Arc::new(Schema::new(fields))
}

/// Columns of a samples shard (`--samples`): one row per query point, the sets of a
/// shape in one row group, in the order given.
pub fn samples_schema() -> Arc<Schema> {
    let mut fields = vec![
        Field::new_dictionary("shape_id", DataType::Int32, DataType::Utf8, false),
        Field::new_dictionary("set", DataType::Int32, DataType::Utf8, false),
    ];
    for c in ["x", "y", "z"] {
        fields.push(Field::new(c, DataType::Float32, false));
    }
    fields.extend([
        Field::new("sigma", DataType::Float32, true),
        Field::new("label", DataType::UInt8, false),
        Field::new("sdf", DataType::Float32, false),
        Field::new("udf", DataType::Float32, false),
        Field::new("occupancy", DataType::UInt8, true),
    ]);
    Arc::new(Schema::new(fields))
}

/// Columns of a views shard (`--views`): one row per rendered view, a shape's views in
/// one row group, in view order. The maps are PNG bytes (null when not asked for); `k` is
/// the intrinsic matrix and `rt` the world-to-camera `[R|t]`, row-major, OpenCV
/// convention, in the normalised frame of the labels.
pub fn views_schema() -> Arc<Schema> {
    let list =
        |n: i32| DataType::FixedSizeList(Arc::new(Field::new("item", DataType::Float64, false)), n);
    Arc::new(Schema::new(vec![
        Field::new_dictionary("shape_id", DataType::Int32, DataType::Utf8, false),
        Field::new("view", DataType::UInt32, false),
        Field::new("width", DataType::UInt32, false),
        Field::new("height", DataType::UInt32, false),
        Field::new("image", DataType::Binary, true),
        Field::new("depth", DataType::Binary, true),
        Field::new("normal", DataType::Binary, true),
        Field::new("k", list(9), false),
        Field::new("rt", list(12), false),
    ]))
}

/// A column as documented in `schemas/*.json`.
#[derive(Debug, Serialize)]
pub struct ColumnDoc {
    /// Column name.
    pub name: String,
    /// Arrow type, as Arrow prints it.
    pub arrow_type: String,
    /// Whether nulls may occur.
    pub nullable: bool,
}

/// A machine-readable description of a schema (what `schemas/*.json` holds).
#[derive(Debug, Serialize)]
pub struct SchemaDoc {
    /// Table name.
    pub table: String,
    /// [`SCHEMA_VERSION`].
    pub schema_version: String,
    /// [`LABEL_SEMANTICS`].
    pub label_semantics: String,
    /// Columns in order.
    pub columns: Vec<ColumnDoc>,
}

/// Describes a schema for `schemas/`.
pub fn describe(table: &str, schema: &Schema) -> SchemaDoc {
    SchemaDoc {
        table: table.to_string(),
        schema_version: SCHEMA_VERSION.to_string(),
        label_semantics: LABEL_SEMANTICS.to_string(),
        columns: schema
            .fields()
            .iter()
            .map(|f| ColumnDoc {
                name: f.name().clone(),
                arrow_type: f.data_type().to_string(),
                nullable: f.is_nullable(),
            })
            .collect(),
    }
}

/// The pretty JSON that `schemas/NAME.json` must hold, for every table.
pub fn golden_files() -> Vec<(&'static str, String)> {
    let docs = [
        ("points.json", describe("points", &points_schema(true))),
        ("shapes.json", describe("shapes", &shapes_schema())),
        ("surface.json", describe("surface", &surface_schema())),
        ("samples.json", describe("samples", &samples_schema())),
        ("views.json", describe("views", &views_schema())),
    ];
    docs.into_iter()
        .map(|(n, d)| {
            (
                n,
                serde_json::to_string_pretty(&d).expect("schema docs serialise") + "\n",
            )
        })
        .collect()
}
