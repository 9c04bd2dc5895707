//! Rotating shard sets of one rank (points, the per-shape tables, shapes), with checksums and
//! temporary names.

use super::deferred::DeferredError;
pub use super::error::WriteError;
use super::files::{Layout, temp_path};
use super::hashing::HashingWriter;
use super::points::PointsChunks;
use super::record::{Rows, ShapeOutput, ShapeRecord};
use super::tables::{TableFile, TableShard, TableSpec};
use crate::dataset::schema::{self, keys};
use arrow_array::{
    ArrayRef, Float64Array, RecordBatch, StringArray, UInt8Array, UInt32Array, UInt64Array,
};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_writer::ArrowWriterOptions;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::ColumnPath;
use serde::{Deserialize, Serialize};
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;

/// A check the writer runs before it creates a file and before it commits a shard pair
/// (the run's: this worker still holds the rank's lock). An error stops the writer: nothing
/// more is created or committed, and the error is [`WriteError::Stopped`].
#[derive(Clone)]
pub struct Guard(Arc<dyn Fn() -> Result<(), String> + Send + Sync>);

impl Guard {
    /// A guard running `check`.
    pub fn new(check: impl Fn() -> Result<(), String> + Send + Sync + 'static) -> Self {
        Guard(Arc::new(check))
    }

    fn check(&self) -> Result<(), WriteError> {
        (self.0)().map_err(WriteError::Stopped)
    }
}

impl std::fmt::Debug for Guard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Guard")
    }
}

/// Options of the writer.
#[derive(Clone, Debug)]
pub struct WriterOptions {
    /// Rank of this worker.
    pub rank: u32,
    /// Add `x`, `y`, `z` float columns.
    pub xyz: bool,
    /// zstd level (1..=22).
    pub zstd_level: i32,
    /// Start a new shard once a points shard has this many bytes.
    pub shard_size: u64,
    /// Key-value metadata written into every file (besides the table name).
    pub metadata: Vec<(String, String)>,
    /// First shard sequence number to use.
    pub first_seq: u32,
    /// Threads encoding a shape's columns at once (its own pool; 0 or 1 encodes them on
    /// the calling thread).
    pub threads: usize,
    /// The per-shape tables written next to each points shard (`tables::for_params`);
    /// every shape must bring its rows of each.
    pub tables: Vec<TableSpec>,
}

/// A closed, renamed shard pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShardInfo {
    /// Points file, relative to the dataset root.
    pub points: String,
    /// Shapes file, relative to the dataset root.
    pub shapes: String,
    /// Rows in the points file.
    pub rows: u64,
    /// Shapes (row groups) in the pair.
    pub shapes_count: u64,
    /// Bytes of the points file.
    pub points_bytes: u64,
    /// SHA-256 of the points file.
    pub points_sha256: String,
    /// Bytes of the shapes file.
    pub shapes_bytes: u64,
    /// SHA-256 of the shapes file.
    pub shapes_sha256: String,
    /// Shape ids in the pair, in row-group order.
    pub shape_ids: Vec<String>,
    /// The shard set's files of the per-shape tables (`surface`, `samples`); left out of
    /// the JSON when there are none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub tables: Vec<TableFile>,
}

struct Open {
    seq: u32,
    writer: SerializedFileWriter<HashingWriter<BufWriter<File>>>,
    records: Vec<ShapeRecord>,
    rows: u64,
    tables: Vec<TableShard>,
}

/// Writes shapes into rotating shard pairs for one rank.
pub struct RankWriter {
    layout: Layout,
    opts: WriterOptions,
    open: Option<Open>,
    next_seq: u32,
    closed: Vec<ShardInfo>,
    pool: Option<rayon::ThreadPool>,
    /// Labels shapes written plane by plane: `pool`'s threads, or one.
    label_pool: Option<rayon::ThreadPool>,
    guard: Option<Guard>,
}

impl RankWriter {
    /// A writer into `layout`; creates the folders.
    pub fn new(layout: Layout, opts: WriterOptions) -> Result<Self, WriteError> {
        if !(1..=22).contains(&opts.zstd_level) {
            return Err(WriteError::Option(format!(
                "zstd level {} is outside 1..=22",
                opts.zstd_level
            )));
        }
        layout.create_dirs().map_err(|source| WriteError::Io {
            path: layout.root.clone(),
            source,
        })?;
        let next_seq = opts.first_seq;
        let pool = if opts.threads > 1 {
            Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(opts.threads)
                    .thread_name(|i| format!("gen-dataset-encode-{i}"))
                    .build()
                    .map_err(|e| WriteError::Option(format!("encoder threads: {e}")))?,
            )
        } else {
            None
        };
        Ok(Self {
            layout,
            opts,
            open: None,
            next_seq,
            closed: Vec::new(),
            pool,
            label_pool: None,
            guard: None,
        })
    }

    /// Runs `guard` before every file this writer creates and every shard pair it commits.
    pub fn set_guard(&mut self, guard: Guard) {
        self.guard = Some(guard);
    }

    fn check_guard(&self) -> Result<(), WriteError> {
        self.guard.as_ref().map_or(Ok(()), Guard::check)
    }

    fn properties(&self, table: &str) -> WriterProperties {
        let mut kv: Vec<KeyValue> = self
            .opts
            .metadata
            .iter()
            .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
            .collect();
        kv.push(KeyValue::new(keys::TABLE.to_string(), table.to_string()));
        let mut b = WriterProperties::builder();
        // The points table's columns are encoded by `chunk::ChunkWriter`, which chooses
        // their encodings and statistics; these properties give its files their metadata.
        for spec in self.opts.tables.iter().filter(|t| t.name == table) {
            for c in spec.plain {
                b = b.set_column_dictionary_enabled(ColumnPath::from(*c), false);
            }
        }
        b.set_compression(Compression::ZSTD(
            ZstdLevel::try_new(self.opts.zstd_level).expect("level checked in new"),
        ))
        .set_max_row_group_row_count(None)
        .set_max_row_group_bytes(None)
        .set_key_value_metadata(Some(kv))
        .build()
    }

    fn open_shard(&mut self) -> Result<(), WriteError> {
        let seq = self.next_seq;
        self.next_seq += 1;
        let path = self.layout.points(self.opts.rank, seq);
        let tmp = temp_path(&path);
        let file = File::create(&tmp).map_err(|source| WriteError::Io {
            path: tmp.clone(),
            source,
        })?;
        // The Arrow writer embeds the Arrow schema; each shape's column chunks are then
        // encoded by `PointsChunks` and copied into the file's row groups.
        let options = ArrowWriterOptions::new().with_properties(self.properties("points"));
        let (writer, _) = ArrowWriter::try_new_with_options(
            HashingWriter::new(BufWriter::with_capacity(1 << 20, file)),
            schema::points_schema(self.opts.xyz),
            options,
        )
        .and_then(ArrowWriter::into_serialized_writer)
        .map_err(|error| WriteError::Parquet { path: tmp, error })?;
        let tables = self
            .opts
            .tables
            .iter()
            .map(|spec| {
                TableShard::open(
                    &self.layout,
                    spec,
                    self.opts.rank,
                    seq,
                    self.properties(spec.name),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        self.open = Some(Open {
            seq,
            writer,
            records: Vec::new(),
            rows: 0,
            tables,
        });
        Ok(())
    }

    /// Appends one shape as a row group; rotates the shard when it has grown past the
    /// size bound. The columns are encoded and compressed in parallel, each from the
    /// shape's per-plane runs, then written in schema order: the bytes do not depend on
    /// the thread count. A shape left to label ([`Rows::Deferred`]) is labelled here a
    /// range of planes at a time, each range encoded before the next, giving the same
    /// bytes; one that passes its memory share fails with [`WriteError::OverLimit`] and
    /// nothing of it is written. Returns the shape's record as written (its counts and
    /// labelling time filled in for a deferred shape).
    pub fn write_shape(&mut self, shape: ShapeOutput) -> Result<ShapeRecord, WriteError> {
        self.check_guard()?;
        if self.open.is_none() {
            self.open_shard()?;
        }
        let ShapeOutput {
            record,
            labels,
            tables,
        } = shape;
        // Every table's rows are there before anything of the shape is written.
        if let Some(t) = tables
            .iter()
            .find(|t| !self.opts.tables.iter().any(|s| s.name == t.table))
        {
            return Err(WriteError::Option(format!(
                "shape {}: rows for table {}, which this run does not write",
                record.shape_id, t.table
            )));
        }
        if let Some(spec) = self
            .opts
            .tables
            .iter()
            .find(|s| !tables.iter().any(|t| t.table == s.name))
        {
            return Err(WriteError::Option(format!(
                "shape {}: no rows for table {}",
                record.shape_id, spec.name
            )));
        }
        if matches!(labels, Rows::Deferred(_)) && self.label_pool.is_none() {
            self.label_pool = Some(
                rayon::ThreadPoolBuilder::new()
                    .num_threads(self.opts.threads.max(1))
                    .thread_name(|i| format!("gen-dataset-label-{i}"))
                    .build()
                    .map_err(|e| WriteError::Option(format!("labelling threads: {e}")))?,
            );
        }
        let mut record = record;
        let open = self.open.as_mut().expect("opened above");
        let tmp = temp_path(&self.layout.points(self.opts.rank, open.seq));
        let perr = |error| WriteError::Parquet {
            path: tmp.clone(),
            error,
        };
        // A shape written plane by plane spills its pages next to the shard.
        let dir = tmp.parent().map(PathBuf::from).unwrap_or_default();
        let prefix = format!("{}-{:03}", self.opts.rank, open.seq);
        let spill = matches!(labels, Rows::Deferred(_)).then_some((dir.as_path(), prefix.as_str()));
        let pool = self.pool.as_ref();
        let new_chunks = || {
            PointsChunks::new(
                open.writer.schema_descr(),
                (&record.shape_id, record.depth),
                self.opts.zstd_level,
                spill,
            )
        };
        let encoded = match labels {
            Rows::Encoded { chunks, .. } => *chunks,
            Rows::Planes(planes) => {
                let mut chunks = new_chunks().map_err(perr)?;
                chunks.push(pool, planes.runs()).map_err(perr)?;
                drop(planes);
                chunks.close(pool).map_err(perr)?
            }
            Rows::Deferred(d) => {
                let label_pool = self.label_pool.as_ref().expect("built above");
                let mut chunks = new_chunks().map_err(perr)?;
                chunks
                    .push_deferred(pool, label_pool, &mut record, *d)
                    .map_err(|e| deferred_error(e, &tmp))?;
                chunks.close(pool).map_err(perr)?
            }
        };
        let rows = encoded.rows();
        let mut group = open.writer.next_row_group().map_err(perr)?;
        encoded.append_to(&mut group).map_err(perr)?;
        group.close().map_err(perr)?;
        for shard in &mut open.tables {
            let rows = tables
                .iter()
                .find(|t| t.table == shard.name())
                .expect("checked above");
            shard.write(&rows.batch, self.pool.as_ref())?;
        }
        open.rows += rows;
        open.records.push(record.clone());
        if open.writer.bytes_written() as u64 >= self.opts.shard_size {
            self.close_shard()?;
        }
        Ok(record)
    }

    /// Closes the open shard pair: points file, then shapes file, each renamed when
    /// complete. The commit invalidates the dataset's `manifest.json` (it is removed): a
    /// manifest describes the shards committed before it, and `finalize` writes a new one.
    pub fn close_shard(&mut self) -> Result<(), WriteError> {
        let Some(open) = self.open.take() else {
            return Ok(());
        };
        let rank = self.opts.rank;
        if open.records.is_empty() {
            // Opened for a shape that then failed (over its memory share): nothing to commit.
            drop(open.writer);
            for t in open.tables {
                t.discard();
            }
            let _ = fs::remove_file(temp_path(&self.layout.points(rank, open.seq)));
            self.next_seq = open.seq;
            return Ok(());
        }
        let points_path = self.layout.points(rank, open.seq);
        let points_tmp = temp_path(&points_path);
        let inner = open
            .writer
            .into_inner()
            .map_err(|error| WriteError::Parquet {
                path: points_tmp.clone(),
                error,
            })?;
        let (buf, points_sha256, points_bytes) = inner.finish();
        let file = buf.into_inner().map_err(|e| WriteError::Io {
            path: points_tmp.clone(),
            source: e.into_error(),
        })?;
        let io = |path: &PathBuf| {
            let path = path.clone();
            move |source| WriteError::Io { path, source }
        };
        file.sync_all().map_err(io(&points_tmp))?;
        drop(file);
        self.check_guard()?;
        fs::rename(&points_tmp, &points_path).map_err(io(&points_path))?;
        // The per-shape tables, then the shapes file that commits them all.
        let tables = open
            .tables
            .into_iter()
            .map(TableShard::close)
            .collect::<Result<Vec<_>, _>>()?;

        let shard_name = Layout::shard_name(rank, open.seq);
        let shapes_path = self.layout.shapes(rank, open.seq);
        let shapes_tmp = temp_path(&shapes_path);
        let batch = shapes_batch(&open.records, &format!("points/{shard_name}"))?;
        let file = File::create(&shapes_tmp).map_err(io(&shapes_tmp))?;
        let mut writer = ArrowWriter::try_new(
            HashingWriter::new(BufWriter::new(file)),
            schema::shapes_schema(),
            Some(self.properties("shapes")),
        )
        .map_err(|error| WriteError::Parquet {
            path: shapes_tmp.clone(),
            error,
        })?;
        let perr = |error| WriteError::Parquet {
            path: shapes_tmp.clone(),
            error,
        };
        writer.write(&batch).map_err(perr)?;
        let inner = writer.into_inner().map_err(perr)?;
        let (buf, shapes_sha256, shapes_bytes) = inner.finish();
        let file = buf.into_inner().map_err(|e| WriteError::Io {
            path: shapes_tmp.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(io(&shapes_tmp))?;
        drop(file);
        self.check_guard()?;
        fs::rename(&shapes_tmp, &shapes_path).map_err(io(&shapes_path))?;
        remove_manifest(&self.layout)?;

        self.closed.push(ShardInfo {
            points: format!("points/{shard_name}"),
            shapes: format!("shapes/{shard_name}"),
            rows: open.rows,
            shapes_count: open.records.len() as u64,
            points_bytes,
            points_sha256,
            shapes_bytes,
            shapes_sha256,
            shape_ids: open.records.iter().map(|r| r.shape_id.clone()).collect(),
            tables,
        });
        Ok(())
    }

    /// Closes the open shard and returns every shard pair this writer closed.
    pub fn finish(mut self) -> Result<Vec<ShardInfo>, WriteError> {
        self.close_shard()?;
        Ok(self.closed)
    }

    /// Shard pairs closed so far.
    pub fn closed(&self) -> &[ShardInfo] {
        &self.closed
    }
}

/// Removes the dataset's `manifest.json`, if there is one: called after every commit, so
/// no manifest outlives a change of what is committed.
pub fn remove_manifest(layout: &Layout) -> Result<(), WriteError> {
    let path = layout.manifest();
    match fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(WriteError::Io {
            path,
            source: std::io::Error::new(
                e.kind(),
                format!("cannot remove the now stale manifest: {e}"),
            ),
        }),
        _ => Ok(()),
    }
}

/// The error of a shape written plane by plane, for the points file `path`.
fn deferred_error(e: DeferredError, path: &std::path::Path) -> WriteError {
    match e {
        DeferredError::Parquet(error) => WriteError::Parquet {
            path: path.to_path_buf(),
            error,
        },
        DeferredError::OverLimit { shape, message } => WriteError::OverLimit { shape, message },
    }
}

fn shapes_batch(records: &[ShapeRecord], points_shard: &str) -> Result<RecordBatch, WriteError> {
    let s = |f: &dyn Fn(&ShapeRecord) -> String| -> ArrayRef {
        Arc::new(StringArray::from(records.iter().map(f).collect::<Vec<_>>()))
    };
    let u = |f: &dyn Fn(&ShapeRecord) -> u64| -> ArrayRef {
        Arc::new(UInt64Array::from(records.iter().map(f).collect::<Vec<_>>()))
    };
    let d = |f: &dyn Fn(&ShapeRecord) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from(
            records.iter().map(f).collect::<Vec<_>>(),
        ))
    };
    let cols: Vec<ArrayRef> = vec![
        s(&|r| r.shape_id.clone()),
        s(&|r| r.source.clone()),
        s(&|r| r.dataset.clone()),
        Arc::new(StringArray::from(
            records
                .iter()
                .map(|r| r.category.clone())
                .collect::<Vec<_>>(),
        )),
        s(&|_| points_shard.to_string()),
        Arc::new(UInt32Array::from(
            (0..records.len() as u32).collect::<Vec<_>>(),
        )),
        Arc::new(UInt8Array::from(
            records.iter().map(|r| r.depth).collect::<Vec<_>>(),
        )),
        d(&|r| r.transform.scale),
        d(&|r| r.transform.offset[0]),
        d(&|r| r.transform.offset[1]),
        d(&|r| r.transform.offset[2]),
        u(&|r| r.counts.iter().sum()),
        u(&|r| r.counts[0]),
        u(&|r| r.counts[1]),
        u(&|r| r.counts[2]),
        u(&|r| r.surface_cells),
        u(&|r| r.empty_leaves),
        u(&|r| r.clean.vertices_in),
        u(&|r| r.clean.faces_in),
        u(&|r| r.clean.faces_out),
        u(&|r| r.clean.vertices_removed()),
        u(&|r| r.clean.degenerate),
        u(&|r| r.clean.duplicate),
        u(&|r| r.clean.opposite_pairs),
        u(&|r| r.orient.flipped),
        u(&|r| r.orient.unseen),
        u(&|r| r.orient.propagated),
        u(&|r| r.orient.by_normals),
        u(&|r| r.orient.by_volume),
        u(&|r| r.orient.ambiguous),
        u(&|r| r.orient.double_sided_removed),
        u(&|r| r.orient.interior_viewpoints),
        u(&|r| r.orient.rays),
        u(&|r| r.vertices_outside_box),
        d(&|r| r.times.load),
        d(&|r| r.times.clean),
        d(&|r| r.times.orient),
        d(&|r| r.times.normalise),
        d(&|r| r.times.octree),
        d(&|r| r.times.label),
        d(&|r| r.times.total),
        s(&|r| r.source_sha256.clone()),
        Arc::new(StringArray::from(
            records
                .iter()
                .map(|r| (!r.warnings.is_empty()).then(|| r.warnings.join("\n")))
                .collect::<Vec<_>>(),
        )),
        Arc::new(StringArray::from(
            records
                .iter()
                .map(|r| r.occupancy_method)
                .collect::<Vec<_>>(),
        )),
    ];
    RecordBatch::try_new(schema::shapes_schema(), cols).map_err(|source| WriteError::Arrow {
        shape: "shapes table".to_string(),
        source,
    })
}
