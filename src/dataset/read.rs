//! Reads back what the writer wrote: shard metadata, the shapes table, one shape's points, and
//! one shape's rows of a per-shape table (surface, samples).

use crate::field::label::Labels;
use arrow_array::{
    Array, ArrayRef, Float32Array, Float64Array, RecordBatch, StringArray, UInt8Array, UInt16Array,
    UInt32Array, UInt64Array, cast::AsArray, types::Int32Type,
};
use parquet::arrow::arrow_reader::{
    ArrowReaderMetadata, ArrowReaderOptions, ParquetRecordBatchReader,
    ParquetRecordBatchReaderBuilder,
};
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Errors of reading a shard.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid Parquet (truncated, corrupt).
    /// The error is in the message, not a source, so a chain of causes does not repeat it.
    #[error(
        "{path}: not a readable Parquet file: {}",
        crate::dataset::parquet_cause(error)
    )]
    Parquet {
        /// The file.
        path: PathBuf,
        /// Why.
        error: parquet::errors::ParquetError,
    },
    /// A column is missing or has another type.
    #[error("{path}: column {column} is missing or has the wrong type")]
    Column {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
    },
    /// A row group index past the end.
    #[error("{path}: no row group {row_group} (the file has {count})")]
    RowGroup {
        /// The file.
        path: PathBuf,
        /// Requested.
        row_group: usize,
        /// Present.
        count: usize,
    },
}

/// Footers parsed by this process, per shard path (see [`footers_read_under`]).
static FOOTERS: Mutex<BTreeMap<PathBuf, u64>> = Mutex::new(BTreeMap::new());

/// How many Parquet footers this process has parsed so far of the files under `root`: one per
/// [`Shard::open`] (and per call of the one-shot readers below, which open a shard each). For
/// tests and benchmarks that prove a reader of many shapes parses each shard's footer once;
/// counted per path, so readers of other datasets in the same process (other tests) do not
/// change the count.
pub fn footers_read_under(root: &Path) -> u64 {
    let counts = FOOTERS.lock().unwrap_or_else(|p| p.into_inner());
    counts
        .range(root.to_path_buf()..)
        .take_while(|(path, _)| path.starts_with(root))
        .map(|(_, n)| n)
        .sum()
}

/// Counts one parsed footer of `path`.
fn count_footer(path: &Path) {
    let mut counts = FOOTERS.lock().unwrap_or_else(|p| p.into_inner());
    *counts.entry(path.to_path_buf()).or_default() += 1;
}

/// One Parquet shard opened once: its file and its parsed footer, from which any number of
/// row groups are read without opening or parsing it again. Readers of many shapes (`check`,
/// `eval`, `status`, `finalize`) keep one per shard while they walk its shapes.
#[derive(Debug)]
pub struct Shard {
    path: PathBuf,
    file: File,
    metadata: ArrowReaderMetadata,
}

impl Shard {
    /// Opens `path` and parses its footer.
    pub fn open(path: &Path) -> Result<Self, ReadError> {
        let file = File::open(path).map_err(|source| ReadError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let metadata =
            ArrowReaderMetadata::load(&file, ArrowReaderOptions::default()).map_err(|error| {
                ReadError::Parquet {
                    path: path.to_path_buf(),
                    error,
                }
            })?;
        count_footer(path);
        Ok(Shard {
            path: path.to_path_buf(),
            file,
            metadata,
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Row groups in the file.
    pub fn row_groups(&self) -> usize {
        self.metadata.metadata().num_row_groups()
    }

    /// A reader builder over the parsed footer, on a duplicate of the file handle.
    fn builder(&self) -> Result<ParquetRecordBatchReaderBuilder<File>, ReadError> {
        let file = self.file.try_clone().map_err(|source| ReadError::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(ParquetRecordBatchReaderBuilder::new_with_metadata(
            file,
            self.metadata.clone(),
        ))
    }

    /// Key-value metadata and row counts.
    pub fn meta(&self) -> FileMeta {
        let md = self.metadata.metadata();
        let kv = md
            .file_metadata()
            .key_value_metadata()
            .map(|v| {
                v.iter()
                    .map(|k| (k.key.clone(), k.value.clone().unwrap_or_default()))
                    .collect()
            })
            .unwrap_or_default();
        FileMeta {
            kv,
            rows: md.file_metadata().num_rows() as u64,
            row_groups: md
                .row_groups()
                .iter()
                .map(|r| r.num_rows() as u64)
                .collect(),
        }
    }

    /// Every row of the file as one batch (for small tables); `None` when it has none.
    pub fn all(&self) -> Result<Option<RecordBatch>, ReadError> {
        let b = self.builder()?;
        let schema = b.schema().clone();
        let reader = b.build().map_err(|error| self.parquet(error))?;
        collect(reader, &schema, &self.path)
    }

    /// Row group `row_group` as one batch (and nothing else of the file).
    pub fn row_group(&self, row_group: usize) -> Result<RecordBatch, ReadError> {
        let count = self.row_groups();
        if row_group >= count {
            return Err(ReadError::RowGroup {
                path: self.path.clone(),
                row_group,
                count,
            });
        }
        let b = self.builder()?;
        let schema = b.schema().clone();
        let rows = b.metadata().row_group(row_group).num_rows().max(1) as usize;
        let reader = b
            .with_row_groups(vec![row_group])
            .with_batch_size(rows)
            .build()
            .map_err(|error| self.parquet(error))?;
        Ok(collect(reader, &schema, &self.path)?.unwrap_or_else(|| RecordBatch::new_empty(schema)))
    }

    fn parquet(&self, error: parquet::errors::ParquetError) -> ReadError {
        ReadError::Parquet {
            path: self.path.clone(),
            error,
        }
    }

    /// The rows of a shapes shard.
    pub fn shapes(&self) -> Result<Vec<ShapeRow>, ReadError> {
        match self.all()? {
            Some(b) => shape_rows(&b, &self.path),
            None => Ok(Vec::new()),
        }
    }

    /// Row group `row_group` of a points shard.
    pub fn points(&self, row_group: usize) -> Result<ShapePoints, ReadError> {
        points_of(&self.row_group(row_group)?, &self.path)
    }

    /// Row group `row_group` of a surface shard.
    pub fn surface(&self, row_group: usize) -> Result<SurfaceRows, ReadError> {
        surface_of(&self.row_group(row_group)?, &self.path)
    }

    /// Row group `row_group` of a views shard.
    pub fn views(&self, row_group: usize) -> Result<ViewRows, ReadError> {
        views_of(&self.row_group(row_group)?, &self.path)
    }

    /// Row group `row_group` of a samples shard.
    pub fn samples(&self, row_group: usize) -> Result<SampleRows, ReadError> {
        samples_of(&self.row_group(row_group)?, &self.path)
    }
}

/// Key-value metadata and row counts of a Parquet file.
#[derive(Clone, Debug, Default)]
pub struct FileMeta {
    /// Key-value metadata.
    pub kv: BTreeMap<String, String>,
    /// Total rows.
    pub rows: u64,
    /// Rows per row group.
    pub row_groups: Vec<u64>,
}

/// Reads the footer of a Parquet file.
pub fn file_meta(path: &Path) -> Result<FileMeta, ReadError> {
    Ok(Shard::open(path)?.meta())
}

/// Reads every row of a Parquet file into one batch (for small tables).
pub fn read_all(path: &Path) -> Result<Option<RecordBatch>, ReadError> {
    Shard::open(path)?.all()
}

/// Every batch `reader` yields, as one batch; `None` when it yields none.
fn collect(
    reader: ParquetRecordBatchReader,
    schema: &arrow_schema::SchemaRef,
    path: &Path,
) -> Result<Option<RecordBatch>, ReadError> {
    let mut batches = Vec::new();
    for batch in reader {
        batches.push(batch.map_err(|e| ReadError::Parquet {
            path: path.to_path_buf(),
            error: e.into(),
        })?);
    }
    if batches.is_empty() {
        return Ok(None);
    }
    arrow_select_concat(schema, &batches, path).map(Some)
}

fn arrow_select_concat(
    schema: &arrow_schema::SchemaRef,
    batches: &[RecordBatch],
    path: &Path,
) -> Result<RecordBatch, ReadError> {
    if batches.len() == 1 {
        return Ok(batches[0].clone());
    }
    let mut cols: Vec<ArrayRef> = Vec::new();
    for c in 0..schema.fields().len() {
        let parts: Vec<&dyn Array> = batches.iter().map(|b| b.column(c).as_ref()).collect();
        cols.push(
            arrow_select::concat::concat(&parts).map_err(|e| ReadError::Parquet {
                path: path.to_path_buf(),
                error: e.into(),
            })?,
        );
    }
    RecordBatch::try_new(schema.clone(), cols).map_err(|e| ReadError::Parquet {
        path: path.to_path_buf(),
        error: e.into(),
    })
}

/// A typed column of a batch, or a [`ReadError::Column`].
pub fn column<'a, T: 'static>(
    batch: &'a RecordBatch,
    name: &str,
    path: &Path,
) -> Result<&'a T, ReadError> {
    batch
        .column_by_name(name)
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| ReadError::Column {
            path: path.to_path_buf(),
            column: name.to_string(),
        })
}

/// One shape's rows read back from a points shard.
#[derive(Clone, Debug, Default)]
pub struct ShapePoints {
    /// The shape id stored in the rows.
    pub shape_id: String,
    /// The labelled corners.
    pub labels: Labels,
    /// `x`, `y`, `z` when the shard has them.
    pub xyz: Option<[Vec<f32>; 3]>,
}

/// Reads row group `row_group` of a points shard (and nothing else of the file).
pub fn read_points(path: &Path, row_group: usize) -> Result<ShapePoints, ReadError> {
    Shard::open(path)?.points(row_group)
}

/// One shape's points from its row group's batch.
fn points_of(batch: &RecordBatch, path: &Path) -> Result<ShapePoints, ReadError> {
    let mut out = ShapePoints::default();
    if batch.num_rows() == 0 {
        return Ok(out);
    }
    let ids = batch
        .column_by_name("shape_id")
        .and_then(|c| c.as_dictionary_opt::<Int32Type>())
        .ok_or_else(|| ReadError::Column {
            path: path.to_path_buf(),
            column: "shape_id".into(),
        })?;
    let values = ids.values().as_string::<i32>();
    if !ids.is_empty() {
        out.shape_id = values.value(ids.keys().value(0) as usize).to_string();
    }
    let u16s = |n: &str| -> Result<Vec<u16>, ReadError> {
        Ok(column::<UInt16Array>(batch, n, path)?.values().to_vec())
    };
    let u8s = |n: &str| -> Result<Vec<u8>, ReadError> {
        Ok(column::<UInt8Array>(batch, n, path)?.values().to_vec())
    };
    let f32s = |n: &str| -> Result<Vec<f32>, ReadError> {
        Ok(column::<Float32Array>(batch, n, path)?.values().to_vec())
    };
    out.labels = Labels {
        i: u16s("i")?,
        j: u16s("j")?,
        k: u16s("k")?,
        level: u8s("level")?,
        label: u8s("label")?,
        sdf: f32s("sdf")?,
        // Absent in schema 1.0.0 shards: left empty.
        surface: if batch.column_by_name("surface").is_some() {
            u8s("surface")?
        } else {
            Vec::new()
        },
    };
    if batch.column_by_name("x").is_some() {
        out.xyz = Some([f32s("x")?, f32s("y")?, f32s("z")?]);
    }
    Ok(out)
}

/// One row of a shapes table, the columns most readers need.
#[derive(Clone, Debug, PartialEq)]
pub struct ShapeRow {
    /// Shape id.
    pub shape_id: String,
    /// Source.
    pub source: String,
    /// Points shard, relative to the dataset root.
    pub points_shard: String,
    /// Row group in the points shard.
    pub row_group: u32,
    /// Depth.
    pub depth: u8,
    /// Scale of the transform.
    pub scale: f64,
    /// Offset of the transform.
    pub offset: [f64; 3],
    /// Rows of the shape.
    pub points: u64,
    /// Inside, outside, null counts.
    pub counts: [u64; 3],
    /// Surface cells.
    pub surface_cells: u64,
    /// SHA-256 of the source bytes.
    pub source_sha256: String,
}

/// Reads a shapes shard.
pub fn read_shapes(path: &Path) -> Result<Vec<ShapeRow>, ReadError> {
    Shard::open(path)?.shapes()
}

/// The rows of a shapes table's batch.
fn shape_rows(b: &RecordBatch, path: &Path) -> Result<Vec<ShapeRow>, ReadError> {
    let s = |n: &str| column::<StringArray>(b, n, path);
    let u = |n: &str| column::<UInt64Array>(b, n, path);
    let f = |n: &str| column::<Float64Array>(b, n, path);
    let (ids, src, shard) = (s("shape_id")?, s("source")?, s("points_shard")?);
    let sha = s("source_sha256")?;
    let rg = column::<UInt32Array>(b, "row_group", path)?;
    let depth = column::<UInt8Array>(b, "depth", path)?;
    let (scale, ox, oy, oz) = (f("scale")?, f("offset_x")?, f("offset_y")?, f("offset_z")?);
    let (pts, inn, out, nul, sc) = (
        u("points")?,
        u("inside")?,
        u("outside")?,
        u("null")?,
        u("surface_cells")?,
    );
    Ok((0..b.num_rows())
        .map(|r| ShapeRow {
            shape_id: ids.value(r).to_string(),
            source: src.value(r).to_string(),
            points_shard: shard.value(r).to_string(),
            row_group: rg.value(r),
            depth: depth.value(r),
            scale: scale.value(r),
            offset: [ox.value(r), oy.value(r), oz.value(r)],
            points: pts.value(r),
            counts: [inn.value(r), out.value(r), nul.value(r)],
            surface_cells: sc.value(r),
            source_sha256: sha.value(r).to_string(),
        })
        .collect())
}

/// Reads row group `row_group` of any shard as one batch (and nothing else of the file).
pub fn read_row_group(path: &Path, row_group: usize) -> Result<RecordBatch, ReadError> {
    Shard::open(path)?.row_group(row_group)
}

/// The values of a dictionary-encoded string column, one per row.
fn dictionary_strings(
    batch: &RecordBatch,
    name: &str,
    path: &Path,
) -> Result<Vec<String>, ReadError> {
    let col = batch
        .column_by_name(name)
        .and_then(|c| c.as_dictionary_opt::<Int32Type>())
        .ok_or_else(|| ReadError::Column {
            path: path.to_path_buf(),
            column: name.to_string(),
        })?;
    let values = col.values().as_string::<i32>();
    Ok(col
        .keys()
        .values()
        .iter()
        .map(|&k| values.value(k as usize).to_string())
        .collect())
}

fn f32_column(batch: &RecordBatch, name: &str, path: &Path) -> Result<Vec<f32>, ReadError> {
    Ok(column::<Float32Array>(batch, name, path)?.values().to_vec())
}

/// One shape's rows of a surface shard (`surface/`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceRows {
    /// `shape_id` of each row.
    pub shape_id: Vec<String>,
    /// The set (its size) of each row.
    pub set: Vec<u32>,
    /// Positions.
    pub xyz: [Vec<f32>; 3],
    /// Face normals.
    pub normal: [Vec<f32>; 3],
    /// Face indices.
    pub face: Vec<u32>,
}

/// Reads row group `row_group` of a surface shard.
pub fn read_surface(path: &Path, row_group: usize) -> Result<SurfaceRows, ReadError> {
    Shard::open(path)?.surface(row_group)
}

fn surface_of(b: &RecordBatch, path: &Path) -> Result<SurfaceRows, ReadError> {
    let f = |n: &str| f32_column(b, n, path);
    Ok(SurfaceRows {
        shape_id: dictionary_strings(b, "shape_id", path)?,
        set: column::<UInt32Array>(b, "set", path)?.values().to_vec(),
        xyz: [f("x")?, f("y")?, f("z")?],
        normal: [f("nx")?, f("ny")?, f("nz")?],
        face: column::<UInt32Array>(b, "face", path)?.values().to_vec(),
    })
}

/// One shape's rows of a views shard (`views/`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewRows {
    /// `shape_id` of each row.
    pub shape_id: Vec<String>,
    /// View index of each row.
    pub view: Vec<u32>,
    /// Image width and height.
    pub size: Vec<[u32; 2]>,
    /// RGBA PNG bytes (None when not stored).
    pub image: Vec<Option<Vec<u8>>>,
    /// Depth PNG bytes.
    pub depth: Vec<Option<Vec<u8>>>,
    /// Normal PNG bytes.
    pub normal: Vec<Option<Vec<u8>>>,
    /// `K`, row-major.
    pub k: Vec<[f64; 9]>,
    /// `[R|t]`, row-major.
    pub rt: Vec<[f64; 12]>,
}

/// Reads row group `row_group` of a views shard.
pub fn read_views(path: &Path, row_group: usize) -> Result<ViewRows, ReadError> {
    Shard::open(path)?.views(row_group)
}

fn views_of(b: &RecordBatch, path: &Path) -> Result<ViewRows, ReadError> {
    use arrow_array::{BinaryArray, FixedSizeListArray, Float64Array};
    let u = |n: &str| column::<UInt32Array>(b, n, path).map(|c| c.values().to_vec());
    let bin = |n: &str| {
        column::<BinaryArray>(b, n, path)
            .map(|c| c.iter().map(|v| v.map(<[u8]>::to_vec)).collect::<Vec<_>>())
    };
    let fixed = |n: &str| -> Result<Vec<f64>, ReadError> {
        let c = column::<FixedSizeListArray>(b, n, path)?;
        Ok(c.values()
            .as_any()
            .downcast_ref::<Float64Array>()
            .map(|v| v.values().to_vec())
            .unwrap_or_default())
    };
    let (w, h) = (u("width")?, u("height")?);
    let (k, rt) = (fixed("k")?, fixed("rt")?);
    Ok(ViewRows {
        shape_id: dictionary_strings(b, "shape_id", path)?,
        view: u("view")?,
        size: w.iter().zip(&h).map(|(&w, &h)| [w, h]).collect(),
        image: bin("image")?,
        depth: bin("depth")?,
        normal: bin("normal")?,
        k: k.chunks_exact(9)
            .map(|c| std::array::from_fn(|i| c[i]))
            .collect(),
        rt: rt
            .chunks_exact(12)
            .map(|c| std::array::from_fn(|i| c[i]))
            .collect(),
    })
}

/// One shape's rows of a samples shard (`samples/`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SampleRows {
    /// `shape_id` of each row.
    pub shape_id: Vec<String>,
    /// The set (its canonical name) of each row.
    pub set: Vec<String>,
    /// Positions.
    pub xyz: [Vec<f32>; 3],
    /// The sigma of near-surface rows, None for the others.
    pub sigma: Vec<Option<f32>>,
    /// 3PSDF labels.
    pub label: Vec<u8>,
    /// Signed local distances (NaN iff null).
    pub sdf: Vec<f32>,
    /// Unsigned distances to the mesh.
    pub udf: Vec<f32>,
    /// Occupancy, None for an open shape.
    pub occupancy: Vec<Option<u8>>,
}

/// Reads row group `row_group` of a samples shard.
pub fn read_samples(path: &Path, row_group: usize) -> Result<SampleRows, ReadError> {
    Shard::open(path)?.samples(row_group)
}

fn samples_of(b: &RecordBatch, path: &Path) -> Result<SampleRows, ReadError> {
    let f = |n: &str| f32_column(b, n, path);
    let sigma = column::<Float32Array>(b, "sigma", path)?;
    let occ = column::<UInt8Array>(b, "occupancy", path)?;
    Ok(SampleRows {
        shape_id: dictionary_strings(b, "shape_id", path)?,
        set: dictionary_strings(b, "set", path)?,
        xyz: [f("x")?, f("y")?, f("z")?],
        sigma: sigma.iter().collect(),
        label: column::<UInt8Array>(b, "label", path)?.values().to_vec(),
        sdf: f("sdf")?,
        udf: f("udf")?,
        occupancy: occ.iter().collect(),
    })
}
