//! Per-shape tables written next to `points/` (`surface/`, `samples/`, `views/`): their specs, one
//! shape's rows as a batch, and an open shard of one table.
//!
//! A per-shape table has one shard per points shard, under the same name in its own folder
//! (`surface/part-RRRRR-SSS.parquet`), and one row group per shape, in the row-group order
//! of the points shard, so a shape's `row_group` in the shapes table addresses every table.
//! Its files are written under temporary names and renamed once complete, after the points
//! file and before the shapes file: a shard set is committed when its shapes file exists,
//! and a data file without one is a leftover that the next run removes.
//!
//! Adding a table: its schema in [`crate::dataset::schema`], a [`TableSpec`] and its name
//! in [`TABLES`], the parameter that turns it on in [`for_params`], a function that turns a
//! shape's values into [`TableRows`], and its checks (`dataset::check_tables`).

use super::error::WriteError;
use super::files::{Layout, temp_path};
use super::hashing::HashingWriter;
use crate::dataset::params::Params;
use crate::dataset::schema;
use crate::field::samples::{SampleSet, SurfaceSet};
use crate::views::View;
use arrow_array::{
    ArrayRef, BinaryArray, DictionaryArray, FixedSizeListArray, Float32Array, Float64Array,
    RecordBatch, StringArray, UInt8Array, UInt32Array, types::Int32Type,
};
use arrow_schema::{ArrowError, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_writer::{ArrowRowGroupWriterFactory, compute_leaves};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fs::{self, File};
use std::io::BufWriter;
use std::path::PathBuf;
use std::sync::Arc;

/// Every per-shape table, in the order a shard set writes them (named in [`super::files`],
/// which lays out their folders).
pub use super::files::TABLES;

/// A per-shape table: its folder name and schema.
#[derive(Clone, Debug)]
pub struct TableSpec {
    /// Folder and `gen_dataset.table` name.
    pub name: &'static str,
    /// Its columns.
    pub schema: SchemaRef,
    /// Columns written without dictionary encoding (high cardinality).
    pub plain: &'static [&'static str],
}

/// `surface/`: surface point clouds.
pub fn surface_table() -> TableSpec {
    TableSpec {
        name: "surface",
        schema: schema::surface_schema(),
        plain: &["x", "y", "z", "nx", "ny", "nz", "face"],
    }
}

/// `samples/`: query points with 3PSDF labels and the baselines' targets.
pub fn samples_table() -> TableSpec {
    TableSpec {
        name: "samples",
        schema: schema::samples_schema(),
        plain: &["x", "y", "z", "sdf", "udf"],
    }
}

/// `views/`: rendered views with their cameras.
pub fn views_table() -> TableSpec {
    TableSpec {
        name: "views",
        schema: schema::views_schema(),
        plain: &["image", "depth", "normal", "k", "rt"],
    }
}

/// The per-shape tables a run with `params` writes, in [`TABLES`] order.
pub fn for_params(params: &Params) -> Vec<TableSpec> {
    let mut out = Vec::new();
    if !params.surface_points.is_empty() {
        out.push(surface_table());
    }
    if !params.samples.is_empty() {
        out.push(samples_table());
    }
    if params.views.is_some() {
        out.push(views_table());
    }
    out
}

/// One shape's rows of one per-shape table.
#[derive(Clone, Debug)]
pub struct TableRows {
    /// The table ([`TableSpec::name`]).
    pub table: &'static str,
    /// The rows, in the table's schema.
    pub batch: RecordBatch,
}

/// Every row with dictionary key 0 of the one value `value`.
fn one_value(value: &str, n: usize) -> ArrayRef {
    let keys = arrow_array::Int32Array::from(vec![0i32; n]);
    let values: ArrayRef = Arc::new(StringArray::from(vec![value]));
    Arc::new(DictionaryArray::<Int32Type>::new(keys, values))
}

fn f32s(v: Vec<f32>) -> ArrayRef {
    Arc::new(Float32Array::from(v))
}

/// Columns `c` of `[f32; 3]` rows.
fn coord(rows: &[&[[f32; 3]]], c: usize) -> ArrayRef {
    f32s(rows.iter().flat_map(|r| r.iter().map(|p| p[c])).collect())
}

/// The surface rows of one shape: its sets one after the other.
pub fn surface_rows(shape_id: &str, sets: &[SurfaceSet]) -> Result<TableRows, ArrowError> {
    let n: usize = sets.iter().map(|s| s.points.len()).sum();
    let pts: Vec<&[[f32; 3]]> = sets.iter().map(|s| s.points.as_slice()).collect();
    let nrm: Vec<&[[f32; 3]]> = sets.iter().map(|s| s.normals.as_slice()).collect();
    let set: Vec<u32> = sets
        .iter()
        .flat_map(|s| std::iter::repeat_n(s.set, s.points.len()))
        .collect();
    let face: Vec<u32> = sets.iter().flat_map(|s| s.faces.iter().copied()).collect();
    let cols: Vec<ArrayRef> = vec![
        one_value(shape_id, n),
        Arc::new(UInt32Array::from(set)),
        coord(&pts, 0),
        coord(&pts, 1),
        coord(&pts, 2),
        coord(&nrm, 0),
        coord(&nrm, 1),
        coord(&nrm, 2),
        Arc::new(UInt32Array::from(face)),
    ];
    Ok(TableRows {
        table: "surface",
        batch: RecordBatch::try_new(schema::surface_schema(), cols)?,
    })
}

/// The samples rows of one shape: its sets one after the other.
pub fn samples_rows(shape_id: &str, sets: &[SampleSet]) -> Result<TableRows, ArrowError> {
    let n: usize = sets.iter().map(|s| s.points.len()).sum();
    let names: Vec<&str> = sets.iter().map(|s| s.set.as_str()).collect();
    let keys: Vec<i32> = sets
        .iter()
        .enumerate()
        .flat_map(|(k, s)| std::iter::repeat_n(k as i32, s.points.len()))
        .collect();
    let set = DictionaryArray::<Int32Type>::new(
        arrow_array::Int32Array::from(keys),
        Arc::new(StringArray::from(names)),
    );
    let pts: Vec<&[[f32; 3]]> = sets.iter().map(|s| s.points.as_slice()).collect();
    let sigma: Float32Array = sets
        .iter()
        .flat_map(|s| match &s.sigma {
            Some(v) => v.iter().map(|&x| Some(x)).collect::<Vec<_>>(),
            None => vec![None; s.points.len()],
        })
        .collect();
    let occupancy: UInt8Array = sets
        .iter()
        .flat_map(|s| match &s.occupancy {
            Some(v) => v.iter().map(|&x| Some(x)).collect::<Vec<_>>(),
            None => vec![None; s.points.len()],
        })
        .collect();
    let cat_u8 = |f: fn(&SampleSet) -> &Vec<u8>| -> Vec<u8> {
        sets.iter().flat_map(|s| f(s).iter().copied()).collect()
    };
    let cat_f32 = |f: fn(&SampleSet) -> &Vec<f32>| -> Vec<f32> {
        sets.iter().flat_map(|s| f(s).iter().copied()).collect()
    };
    let cols: Vec<ArrayRef> = vec![
        one_value(shape_id, n),
        Arc::new(set),
        coord(&pts, 0),
        coord(&pts, 1),
        coord(&pts, 2),
        Arc::new(sigma),
        Arc::new(UInt8Array::from(cat_u8(|s| &s.label))),
        f32s(cat_f32(|s| &s.sdf)),
        f32s(cat_f32(|s| &s.udf)),
        Arc::new(occupancy),
    ];
    Ok(TableRows {
        table: "samples",
        batch: RecordBatch::try_new(schema::samples_schema(), cols)?,
    })
}

/// The views rows of one shape, in view order.
pub fn views_rows(shape_id: &str, views: &[View]) -> Result<TableRows, ArrowError> {
    let n = views.len();
    let bin = |f: fn(&View) -> &Option<Vec<u8>>| -> ArrayRef {
        Arc::new(BinaryArray::from_iter(
            views.iter().map(|v| f(v).as_deref()),
        ))
    };
    let fixed = |len: i32, f: &dyn Fn(&View) -> Vec<f64>| -> Result<ArrayRef, ArrowError> {
        let values = Float64Array::from(views.iter().flat_map(f).collect::<Vec<f64>>());
        let item = Arc::new(arrow_schema::Field::new(
            "item",
            arrow_schema::DataType::Float64,
            false,
        ));
        Ok(Arc::new(FixedSizeListArray::try_new(
            item,
            len,
            Arc::new(values),
            None,
        )?))
    };
    let u32s = |f: fn(&View) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from(views.iter().map(f).collect::<Vec<u32>>()))
    };
    let cols: Vec<ArrayRef> = vec![
        one_value(shape_id, n),
        Arc::new(UInt32Array::from((0..n as u32).collect::<Vec<u32>>())),
        u32s(|v| v.camera.width),
        u32s(|v| v.camera.height),
        bin(|v| &v.image),
        bin(|v| &v.depth),
        bin(|v| &v.normal),
        fixed(9, &|v| v.camera.k().to_vec())?,
        fixed(12, &|v| v.camera.rt().to_vec())?,
    ];
    Ok(TableRows {
        table: "views",
        batch: RecordBatch::try_new(schema::views_schema(), cols)?,
    })
}

/// One file of a per-shape table in a shard set, as the manifest lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableFile {
    /// The table.
    pub table: String,
    /// The file, relative to the dataset root.
    pub file: String,
    /// Rows in the file.
    pub rows: u64,
    /// Bytes of the file.
    pub bytes: u64,
    /// SHA-256 of the file.
    pub sha256: String,
}

/// An open shard of one per-shape table: written under its temporary name.
pub struct TableShard {
    spec: TableSpec,
    path: PathBuf,
    writer: SerializedFileWriter<HashingWriter<BufWriter<File>>>,
    columns: ArrowRowGroupWriterFactory,
    groups: usize,
    rows: u64,
}

impl TableShard {
    /// Opens shard `seq` of `rank` of table `spec` (its folder is created if needed).
    pub fn open(
        layout: &Layout,
        spec: &TableSpec,
        rank: u32,
        seq: u32,
        props: WriterProperties,
    ) -> Result<Self, WriteError> {
        let path = layout.table(spec.name, rank, seq);
        let tmp = temp_path(&path);
        let io = |source| WriteError::Io {
            path: tmp.clone(),
            source,
        };
        fs::create_dir_all(layout.root.join(spec.name)).map_err(io)?;
        let file = File::create(&tmp).map_err(io)?;
        let (writer, columns) = ArrowWriter::try_new(
            HashingWriter::new(BufWriter::with_capacity(1 << 20, file)),
            spec.schema.clone(),
            Some(props),
        )
        .and_then(ArrowWriter::into_serialized_writer)
        .map_err(|error| WriteError::Parquet {
            path: tmp.clone(),
            error,
        })?;
        Ok(Self {
            spec: spec.clone(),
            path,
            writer,
            columns,
            groups: 0,
            rows: 0,
        })
    }

    /// The table's name.
    pub fn name(&self) -> &'static str {
        self.spec.name
    }

    /// Writes one shape's rows as the next row group (an empty batch too: every shape has
    /// its row group). Columns are encoded in parallel on `pool`, then written in schema
    /// order: the bytes do not depend on the thread count.
    pub fn write(
        &mut self,
        batch: &RecordBatch,
        pool: Option<&rayon::ThreadPool>,
    ) -> Result<(), WriteError> {
        let tmp = temp_path(&self.path);
        let perr = |error| WriteError::Parquet {
            path: tmp.clone(),
            error,
        };
        if batch.schema().fields() != self.spec.schema.fields() {
            return Err(WriteError::Option(format!(
                "rows for table {} do not have its schema",
                self.spec.name
            )));
        }
        let writers = self
            .columns
            .create_column_writers(self.groups)
            .map_err(perr)?;
        let jobs: Vec<_> = writers
            .into_iter()
            .zip(batch.columns().iter().cloned())
            .zip(self.spec.schema.fields().iter().cloned())
            .collect();
        let encode = || -> Vec<parquet::errors::Result<_>> {
            jobs.into_par_iter()
                .map(|((mut w, col), field)| {
                    for leaf in compute_leaves(&field, &col)? {
                        w.write(&leaf)?;
                    }
                    w.close()
                })
                .collect()
        };
        let chunks = match pool {
            Some(p) => p.install(encode),
            None => encode(),
        };
        let mut group = self.writer.next_row_group().map_err(perr)?;
        for chunk in chunks {
            chunk
                .and_then(|c| c.append_to_row_group(&mut group))
                .map_err(perr)?;
        }
        group.close().map_err(perr)?;
        self.groups += 1;
        self.rows += batch.num_rows() as u64;
        Ok(())
    }

    /// Drops the shard and removes its temporary file (a shard set with no shape).
    pub fn discard(self) {
        let tmp = temp_path(&self.path);
        drop(self.writer);
        let _ = std::fs::remove_file(tmp);
    }

    /// Finishes the file, makes it durable and renames it to its final name.
    pub fn close(self) -> Result<TableFile, WriteError> {
        let tmp = temp_path(&self.path);
        let inner = self
            .writer
            .into_inner()
            .map_err(|error| WriteError::Parquet {
                path: tmp.clone(),
                error,
            })?;
        let (buf, sha256, bytes) = inner.finish();
        let file = buf.into_inner().map_err(|e| WriteError::Io {
            path: tmp.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| WriteError::Io {
            path: tmp.clone(),
            source,
        })?;
        drop(file);
        fs::rename(&tmp, &self.path).map_err(|source| WriteError::Io {
            path: self.path.clone(),
            source,
        })?;
        let name = self
            .path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        Ok(TableFile {
            table: self.spec.name.to_string(),
            file: format!("{}/{name}", self.spec.name),
            rows: self.rows,
            bytes,
            sha256,
        })
    }
}
