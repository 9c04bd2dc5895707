//! A shape's row group of the points table: one [`ChunkWriter`] per column, fed the labelled
//! runs with the columns in parallel, then copied into the shard in schema order. A shape
//! left to label plane by plane is labelled and fed here a range of planes at a time.

use super::chunk::{self, ChunkWriter, Kind};
use super::spill::PageSink;
use super::spill::Pages;
use crate::field::label::Labels;
use parquet::column::writer::ColumnCloseResult;
use parquet::errors::{ParquetError, Result};
use parquet::file::writer::SerializedRowGroupWriter;
use parquet::schema::types::SchemaDescriptor;
use rayon::prelude::*;
use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Which field of the labelled rows a column holds.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Source {
    ShapeId,
    I,
    J,
    K,
    Level,
    Label,
    Sdf,
    Surface,
    /// A coordinate in the cube, from lattice axis 0, 1 or 2.
    Position(usize),
}

impl Source {
    /// Where the column comes in the order the encoding threads take the columns: the
    /// costliest first (measured on truck x2 at depth 10: `sdf` 34 ms, `i` 17, `surface`
    /// and `label` 11, `j` 9, `level` 7, `k` 6, `shape_id` nothing).
    fn cost_rank(self) -> u8 {
        use Source::*;
        match self {
            Sdf | Position(_) => 0,
            I => 1,
            Surface | Label => 2,
            J | Level => 3,
            K => 4,
            ShapeId => 5,
        }
    }

    /// The source and the encoding of points column `name`, for a shape of `depth`.
    fn of(name: &str, shape_id: &str, depth: u8) -> Option<(Source, Kind)> {
        use Source::*;
        Some(match name {
            "shape_id" => (ShapeId, Kind::Constant(shape_id.as_bytes().to_vec())),
            "i" => (I, Kind::Lattice),
            "j" => (J, Kind::Lattice),
            "k" => (K, Kind::Lattice),
            "level" => (Level, Kind::Small { max: depth }),
            "label" => (Label, Kind::Small { max: 2 }),
            "sdf" => (Sdf, Kind::Float { stats: false }),
            "surface" => (Surface, Kind::Small { max: u8::MAX }),
            "x" => (Position(0), Kind::Float { stats: true }),
            "y" => (Position(1), Kind::Float { stats: true }),
            "z" => (Position(2), Kind::Float { stats: true }),
            _ => return None,
        })
    }
}

/// The column writers of one shape's row group.
pub struct PointsChunks {
    columns: Vec<(Source, ChunkWriter)>,
    /// Lattice step in the cube, `2^-depth`.
    h: f64,
}

impl PointsChunks {
    /// Writers of every column of `schema` for shape `shape_id` of octree depth `depth`,
    /// compressed at zstd `level`; with `spill`, (folder, name prefix), their pages go to
    /// temporary files.
    pub fn new(
        schema: &SchemaDescriptor,
        (shape_id, depth): (&str, u8),
        level: i32,
        spill: Option<(&Path, &str)>,
    ) -> Result<Self> {
        let columns = schema
            .columns()
            .iter()
            .map(|descr| {
                let (source, kind) =
                    Source::of(descr.name(), shape_id, depth).ok_or_else(|| {
                        ParquetError::General(format!("no points column {}", descr.name()))
                    })?;
                let sink = match spill {
                    Some((dir, prefix)) => PageSink::spill(dir, prefix)?,
                    None => PageSink::memory(),
                };
                Ok((source, ChunkWriter::new(descr.clone(), kind, level, sink)?))
            })
            .collect::<Result<_>>()?;
        Ok(Self {
            columns,
            h: 1.0 / (1u64 << depth) as f64,
        })
    }

    /// Bytes of rows the writers hold in memory (their open pages, and the pages not
    /// spilled).
    pub fn memory_size(&self) -> u64 {
        self.columns
            .iter()
            .map(|(_, w)| w.memory_size() as u64)
            .sum()
    }

    /// Appends the rows of `runs`, in order, the columns in parallel on `pool` (or, without
    /// one, on the caller's rayon pool): each thread takes the next column not yet taken,
    /// the costliest first (by a fixed rank per column), so that the longest column does
    /// not wait behind others on one thread.
    pub fn push(&mut self, pool: Option<&rayon::ThreadPool>, runs: &[Labels]) -> Result<()> {
        let h = self.h;
        let mut order: Vec<&mut (Source, ChunkWriter)> = self.columns.iter_mut().collect();
        order.sort_by_key(|(s, _)| s.cost_rank());
        let jobs: Vec<Mutex<&mut (Source, ChunkWriter)>> =
            order.into_iter().map(Mutex::new).collect();
        let next = AtomicUsize::new(0);
        let work = || -> Result<()> {
            while let Some(job) = jobs.get(next.fetch_add(1, Ordering::Relaxed)) {
                let mut job = job.lock().expect("a column is taken by one thread");
                let (source, w) = &mut **job;
                runs.iter().try_for_each(|r| feed(w, *source, r, h))?;
            }
            Ok(())
        };
        match pool {
            Some(pool) => pool.broadcast(|_| work()).into_iter().collect(),
            // Inside the caller's pool (a worker labelling the next planes meanwhile): one
            // task per column, which its threads take as they come free.
            None => (0..jobs.len()).into_par_iter().map(|_| work()).collect(),
        }
    }

    /// Closes every column (in parallel on `pool`, or the caller's pool).
    pub fn close(self, pool: Option<&rayon::ThreadPool>) -> Result<Encoded> {
        let close = || -> Vec<_> {
            self.columns
                .into_par_iter()
                .map(|(_, w)| w.close())
                .collect()
        };
        let closed = match pool {
            Some(pool) => pool.install(close),
            None => close(),
        };
        Ok(Encoded {
            chunks: closed.into_iter().collect::<Result<_>>()?,
        })
    }
}

/// A shape's points column chunks, closed: to copy into a row group of a file with the same
/// schema.
pub struct Encoded {
    chunks: Vec<(ColumnCloseResult, Pages)>,
}

impl std::fmt::Debug for Encoded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Encoded")
            .field("columns", &self.chunks.len())
            .finish_non_exhaustive()
    }
}

impl Encoded {
    /// Rows of the chunks.
    pub fn rows(&self) -> u64 {
        self.chunks.first().map_or(0, |(c, _)| c.rows_written)
    }

    /// Copies the chunks into `group`, in order (they are its columns, all of them).
    pub fn append_to<W: Write + Send>(
        self,
        group: &mut SerializedRowGroupWriter<'_, W>,
    ) -> Result<()> {
        self.chunks
            .into_iter()
            .try_for_each(|c| chunk::append(group, c))
    }
}

/// How a worker encodes a shape's points column chunks itself, for the run's writer to
/// copy: the shards' schema ([`points_descriptor`]) and zstd level.
#[derive(Clone, Debug)]
pub struct PointsEncoding {
    /// The points table's Parquet schema.
    pub schema: std::sync::Arc<SchemaDescriptor>,
    /// zstd level of the shards.
    pub zstd_level: i32,
}

/// The points table's Parquet schema, as the shards' files have it (their Arrow schema
/// converted), for encoding a shape's chunks away from the file.
pub fn points_descriptor(xyz: bool) -> Result<SchemaDescriptor> {
    parquet::arrow::ArrowSchemaConverter::new().convert(&crate::dataset::schema::points_schema(xyz))
}

/// Appends one run's values of `source` to `w`.
fn feed(w: &mut ChunkWriter, source: Source, r: &Labels, h: f64) -> Result<()> {
    match source {
        Source::ShapeId => w.push_constant(r.len()),
        Source::I => w.push_lattice(&r.i),
        Source::J => w.push_lattice(&r.j),
        Source::K => w.push_lattice(&r.k),
        Source::Level => w.push_small(&r.level),
        Source::Label => w.push_small(&r.label),
        Source::Sdf => w.push_float(&r.sdf),
        Source::Surface => w.push_small(&r.surface),
        Source::Position(axis) => {
            let lattice = [&r.i, &r.j, &r.k][axis];
            let v: Vec<f32> = lattice
                .iter()
                .map(|&c| (c as f64 * h - 0.5) as f32)
                .collect();
            w.push_float(&v)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::schema::points_schema;
    use arrow_array::{Array, DictionaryArray, Float32Array, UInt8Array, UInt16Array};
    use arrow_array::{RecordBatch, cast::AsArray, types::Int32Type};
    use bytes::Bytes;
    use parquet::arrow::ArrowWriter;
    use parquet::arrow::arrow_reader::{
        ArrowReaderOptions, ParquetRecordBatchReaderBuilder, RowSelection, RowSelector,
    };
    use parquet::file::metadata::PageIndexPolicy;
    use parquet::file::statistics::Statistics;

    const DEPTH: u8 = 10;
    const ROWS: usize = 2 * chunk::PAGE_ROWS + 12_345;

    /// Pseudo-random rows with runs (as labels have), in runs of the given lengths.
    fn rows(cuts: &[usize]) -> Vec<Labels> {
        let mut seed = 0x2545_f491_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            seed
        };
        let mut all = Labels::default();
        let mut held = 0u64;
        for r in 0..ROWS {
            if r % 37 == 0 {
                held = next();
            }
            let v = next();
            all.i.push((v % 1025) as u16);
            all.j.push((r / 1000) as u16);
            all.k.push((r / 100_000) as u16);
            all.level.push((held % (DEPTH as u64 + 1)) as u8);
            all.label.push(if r % 5 == 0 {
                (v % 3) as u8
            } else {
                (held % 3) as u8
            });
            let null = all.label[r] == 2;
            all.sdf.push(if null {
                f32::NAN
            } else {
                (v % 2000) as f32 * 1e-3 - 1.0
            });
            all.surface.push(if null { 0 } else { (v >> 20) as u8 });
        }
        let mut runs = Vec::new();
        let mut at = 0;
        for &n in cuts.iter().chain(std::iter::once(&ROWS)) {
            let end = (at + n).min(ROWS);
            let part = |v: &Vec<u16>| v[at..end].to_vec();
            let part8 = |v: &Vec<u8>| v[at..end].to_vec();
            runs.push(Labels {
                i: part(&all.i),
                j: part(&all.j),
                k: part(&all.k),
                level: part8(&all.level),
                label: part8(&all.label),
                sdf: all.sdf[at..end].to_vec(),
                surface: part8(&all.surface),
            });
            at = end;
            if at == ROWS {
                break;
            }
        }
        runs
    }

    /// A points file of one row group: `runs` pushed `per_push` runs at a time.
    fn file(runs: &[Labels], per_push: usize, spill: Option<&Path>) -> Vec<u8> {
        let (mut writer, _) = ArrowWriter::try_new(Vec::new(), points_schema(true), None)
            .unwrap()
            .into_serialized_writer()
            .unwrap();
        // Encoded against the schema converted on its own, as a worker does: the file's
        // row group takes the chunks only if the two are the same.
        let schema = points_descriptor(true).unwrap();
        assert_eq!(&schema, writer.schema_descr());
        let spill = spill.map(|d| (d, "test"));
        let mut chunks = PointsChunks::new(&schema, ("shape-7", DEPTH), 3, spill).unwrap();
        for batch in runs.chunks(per_push) {
            chunks.push(None, batch).unwrap();
        }
        let encoded = chunks.close(None).unwrap();
        assert_eq!(encoded.rows(), ROWS as u64);
        let mut group = writer.next_row_group().unwrap();
        encoded.append_to(&mut group).unwrap();
        group.close().unwrap();
        writer.into_inner().unwrap()
    }

    fn read(bytes: &[u8], selection: Option<RowSelection>) -> RecordBatch {
        let options = ArrowReaderOptions::new().with_page_index_policy(PageIndexPolicy::Required);
        let mut b = ParquetRecordBatchReaderBuilder::try_new_with_options(
            Bytes::from(bytes.to_vec()),
            options,
        )
        .unwrap()
        .with_batch_size(ROWS);
        if let Some(s) = selection {
            b = b.with_row_selection(s);
        }
        b.build().unwrap().next().unwrap().unwrap()
    }

    fn column<T: Array + Clone + 'static>(b: &RecordBatch, name: &str) -> T {
        b.column_by_name(name)
            .unwrap()
            .as_any()
            .downcast_ref::<T>()
            .unwrap()
            .clone()
    }

    #[test]
    fn pages_read_back_as_the_rows_pushed_whatever_the_batches() {
        let runs = rows(&[1, 7, 5000, chunk::PAGE_ROWS, 3, 100_000]);
        let bytes = file(&runs, 1, None);
        // Other batchings, and pages spilled to a file, give the same bytes.
        assert!(bytes == file(&runs, 2, None), "pushed two runs at a time");
        assert!(bytes == file(&rows(&[]), 1, None), "pushed as one run");
        let dir = tempfile::tempdir().unwrap();
        assert!(bytes == file(&runs, 3, Some(dir.path())), "spilled");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            0,
            "spill files left"
        );

        let want = rows(&[]).remove(0);
        let got = read(&bytes, None);
        assert_eq!(got.num_rows(), ROWS);
        assert_eq!(column::<UInt16Array>(&got, "i").values(), &want.i[..]);
        assert_eq!(column::<UInt16Array>(&got, "j").values(), &want.j[..]);
        assert_eq!(column::<UInt16Array>(&got, "k").values(), &want.k[..]);
        assert_eq!(
            column::<UInt8Array>(&got, "level").values(),
            &want.level[..]
        );
        assert_eq!(
            column::<UInt8Array>(&got, "label").values(),
            &want.label[..]
        );
        assert_eq!(
            column::<UInt8Array>(&got, "surface").values(),
            &want.surface[..]
        );
        let sdf = column::<Float32Array>(&got, "sdf");
        let same = |a: f32, b: f32| a.to_bits() == b.to_bits();
        assert!(
            sdf.values()
                .iter()
                .zip(&want.sdf)
                .all(|(&a, &b)| same(a, b))
        );
        let x = column::<Float32Array>(&got, "x");
        let h = 1.0 / (1u64 << DEPTH) as f64;
        assert!(
            x.values()
                .iter()
                .zip(&want.i)
                .all(|(&x, &i)| x == (i as f64 * h - 0.5) as f32)
        );
        let ids = got.column_by_name("shape_id").unwrap();
        let ids: &DictionaryArray<Int32Type> = ids.as_dictionary();
        let values = ids.values().as_string::<i32>();
        assert!(
            ids.keys()
                .values()
                .iter()
                .all(|&k| values.value(k as usize) == "shape-7")
        );
    }

    #[test]
    fn statistics_and_page_indexes_are_those_of_the_values() {
        let runs = rows(&[1000, 77_777]);
        let bytes = file(&runs, 1, None);
        let want = rows(&[]).remove(0);
        let options = ArrowReaderOptions::new().with_page_index_policy(PageIndexPolicy::Required);
        let b = ParquetRecordBatchReaderBuilder::try_new_with_options(
            Bytes::from(bytes.clone()),
            options,
        )
        .unwrap();
        let meta = b.metadata();
        let group = meta.row_group(0);
        let index = meta.page_index_for_row_group(0);
        for (c, col) in group.columns().iter().enumerate() {
            let name = col.column_descr().name();
            let pages = index
                .offset_index(c)
                .expect("an offset index")
                .page_locations();
            assert_eq!(pages.len(), 3, "{name}: pages");
            assert_eq!(col.num_values() as usize, ROWS, "{name}");
            let int = |v: &[u16]| {
                (
                    *v.iter().min().unwrap() as i32,
                    *v.iter().max().unwrap() as i32,
                )
            };
            let small = |v: &[u8]| {
                (
                    *v.iter().min().unwrap() as i32,
                    *v.iter().max().unwrap() as i32,
                )
            };
            let expect = match name {
                "i" => Some(int(&want.i)),
                "j" => Some(int(&want.j)),
                "k" => Some(int(&want.k)),
                "level" => Some(small(&want.level)),
                "label" => Some(small(&want.label)),
                "surface" => Some(small(&want.surface)),
                _ => None,
            };
            match (expect, col.statistics()) {
                (Some((lo, hi)), Some(Statistics::Int32(s))) => {
                    assert_eq!(
                        (*s.min_opt().unwrap(), *s.max_opt().unwrap()),
                        (lo, hi),
                        "{name}"
                    );
                    assert!(index.column_index(c).is_some(), "{name}: a column index");
                }
                (None, None) => assert_eq!(name, "sdf"),
                (None, Some(Statistics::ByteArray(s))) => {
                    assert_eq!(name, "shape_id");
                    assert_eq!(s.min_opt().unwrap().as_ref(), b"shape-7");
                    assert_eq!(s.max_opt().unwrap().as_ref(), b"shape-7");
                }
                (None, Some(Statistics::Float(s))) => {
                    assert!(["x", "y", "z"].contains(&name), "{name}");
                    assert!(s.min_opt().unwrap() <= s.max_opt().unwrap());
                }
                (e, s) => panic!("{name}: expected {e:?}, got {s:?}"),
            }
        }
        // Rows chosen across a page boundary are read through the offset index (the pages
        // before them skipped), and are the rows written.
        let start = chunk::PAGE_ROWS - 10;
        let selection = RowSelection::from(vec![RowSelector::skip(start), RowSelector::select(50)]);
        let got = read(&bytes, Some(selection));
        assert_eq!(
            column::<UInt16Array>(&got, "i").values(),
            &want.i[start..start + 50]
        );
        assert_eq!(
            column::<UInt8Array>(&got, "label").values(),
            &want.label[start..start + 50]
        );
    }
}
