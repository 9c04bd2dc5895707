//! One column chunk of the points table, encoded by hand into Parquet pages: plain values, or
//! indices into a dictionary known before the first row; zstd per page; the chunk's
//! statistics, column index and offset index.
//!
//! The points columns are few and their types fixed, so their pages are built here straight
//! from the labelled rows. Arrow's writer would first widen every `u8`/`u16` column to `i32`,
//! gather each value through a per-row index and hash every `level`, `label`, `surface` and
//! `shape_id` value into a dictionary. The small columns' dictionaries are fixed instead
//! (every value `0..=max`, a value's index is itself) and `shape_id`'s is its one value.
//! Pages hold [`PAGE_ROWS`] rows (the last fewer), whatever batches the rows come in, so a
//! shape's bytes do not depend on how its rows were labelled.

use super::hybrid;
use super::spill::{PageSink, Pages};
use bytes::Bytes;
use parquet::basic::{BoundaryOrder, Compression, Encoding, EncodingMask, PageType, ZstdLevel};
use parquet::column::page::{CompressedPage, Page, PageWriter};
use parquet::column::writer::ColumnCloseResult;
use parquet::data_type::ByteArray;
use parquet::errors::{ParquetError, Result};
use parquet::file::metadata::{
    ColumnChunkMetaData, ColumnIndexBuilder, OffsetIndexBuilder, PageEncodingStats,
};
use parquet::file::statistics::{Statistics, ValueStatistics};
use parquet::file::writer::{SerializedPageWriter, SerializedRowGroupWriter, TrackedWrite};
use parquet::schema::types::ColumnDescPtr;
use std::io::Write;
use std::sync::OnceLock;

/// Rows per data page (half a megabyte of plain `INT32` values).
pub const PAGE_ROWS: usize = 1 << 17;

/// Bytes one column writer holds besides its rows at zstd `level`: a page's compressed
/// copy (at most a page of plain values, half a MiB) and zstd's context as it is after
/// compressing a full page at that level. The context grows with the level (0.6 MB at 1,
/// 1.3 MB at the default 3, 9.7 MB from 18 up, with the zstd of this build), so it is
/// measured, once per level per process (a page of zeros, a few milliseconds at most),
/// rather than written down. A level zstd refuses counts as 16 MiB, more than any level
/// takes.
pub fn writer_bytes(level: i32) -> u64 {
    static MEASURED: [OnceLock<u64>; 23] = [const { OnceLock::new() }; 23];
    let level = level.clamp(1, 22);
    *MEASURED[level as usize].get_or_init(|| {
        let page = vec![0u8; 4 * PAGE_ROWS];
        let context = zstd::bulk::Compressor::new(level).and_then(|mut c| {
            c.compress(&page)?;
            Ok(c.context_mut().sizeof() as u64)
        });
        // zstd's largest context is under 10 MB.
        let context = context.unwrap_or(16 << 20);
        page.len() as u64 + context
    })
}

/// What a points column holds, and so how its pages encode it.
#[derive(Clone, Debug)]
pub enum Kind {
    /// The same byte string on every row (`shape_id`): a dictionary of that one value.
    Constant(Vec<u8>),
    /// `u8` values up to `max`, stored as `INT32`: the dictionary `0..=max`.
    Small {
        /// The largest value the column may hold.
        max: u8,
    },
    /// `u16` values stored as plain `INT32`, with statistics.
    Lattice,
    /// Plain `f32` values; with statistics when `stats` (the values then hold no NaN).
    Float {
        /// Whether to keep the chunk's and the pages' minimum and maximum.
        stats: bool,
    },
}

/// Minimum and maximum of the values seen, in their stored type.
#[derive(Clone, Copy, Debug, PartialEq)]
enum MinMax {
    Int(i32, i32),
    Float(f32, f32),
}

impl MinMax {
    fn merge(self, other: MinMax) -> MinMax {
        match (self, other) {
            (MinMax::Int(a, b), MinMax::Int(c, d)) => MinMax::Int(a.min(c), b.max(d)),
            (MinMax::Float(a, b), MinMax::Float(c, d)) => MinMax::Float(a.min(c), b.max(d)),
            _ => unreachable!("one column has one stored type"),
        }
    }

    /// Whether the next page's bounds follow these upwards (neither bound lower), and
    /// whether downwards (neither higher): the column index's boundary order.
    fn steps(self, next: MinMax) -> (bool, bool) {
        let le = |a: [f64; 2], b: [f64; 2]| a[0] <= b[0] && a[1] <= b[1];
        let (a, b) = (self.as_f64(), next.as_f64());
        (le(a, b), le(b, a))
    }

    fn as_f64(self) -> [f64; 2] {
        match self {
            MinMax::Int(a, b) => [a as f64, b as f64],
            MinMax::Float(a, b) => [a as f64, b as f64],
        }
    }

    /// The little-endian bytes of the minimum and the maximum (a column index's values).
    fn bytes(self) -> (Vec<u8>, Vec<u8>) {
        match self {
            MinMax::Int(a, b) => (a.to_le_bytes().to_vec(), b.to_le_bytes().to_vec()),
            MinMax::Float(a, b) => (a.to_le_bytes().to_vec(), b.to_le_bytes().to_vec()),
        }
    }
}

/// The chunk-wide sums and page lists of a column being written.
struct Totals {
    rows: u64,
    data_pages: i32,
    uncompressed: i64,
    compressed: i64,
    /// Bytes of the dictionary page, first in the chunk (0: none).
    dictionary: i64,
    min_max: Option<MinMax>,
    /// The last data page's minimum and maximum, for the column index's order.
    last_page: Option<MinMax>,
    ascending: bool,
    descending: bool,
    column_index: ColumnIndexBuilder,
    offset_index: OffsetIndexBuilder,
}

/// Writes one column chunk of one row group, a page at a time.
pub struct ChunkWriter {
    descr: ColumnDescPtr,
    kind: Kind,
    level: i32,
    compressor: zstd::bulk::Compressor<'static>,
    sink: TrackedWrite<PageSink>,
    /// The open page: its values (`Small`), its plain bytes (`Lattice`, `Float`), nothing
    /// (`Constant`).
    page: Vec<u8>,
    /// A dictionary-encoded page's body, kept from page to page.
    scratch: Vec<u8>,
    page_rows: usize,
    page_min_max: Option<MinMax>,
    totals: Totals,
}

impl ChunkWriter {
    /// A writer of column `descr`, its pages compressed at zstd `level` into `sink`; the
    /// dictionary page, if `kind` has one, is written now.
    pub fn new(descr: ColumnDescPtr, kind: Kind, level: i32, sink: PageSink) -> Result<Self> {
        let column_index = ColumnIndexBuilder::new(descr.physical_type());
        let mut w = ChunkWriter {
            descr,
            kind,
            level,
            compressor: zstd::bulk::Compressor::new(level).map_err(zstd_error)?,
            sink: TrackedWrite::new(sink),
            page: Vec::new(),
            scratch: Vec::new(),
            page_rows: 0,
            page_min_max: None,
            totals: Totals {
                rows: 0,
                data_pages: 0,
                uncompressed: 0,
                compressed: 0,
                dictionary: 0,
                min_max: None,
                last_page: None,
                ascending: true,
                descending: true,
                column_index,
                offset_index: OffsetIndexBuilder::new(),
            },
        };
        w.write_dictionary()?;
        Ok(w)
    }

    fn write_dictionary(&mut self) -> Result<()> {
        let (plain, entries) = match &self.kind {
            Kind::Constant(v) => {
                let mut b = (v.len() as u32).to_le_bytes().to_vec();
                b.extend_from_slice(v);
                (b, 1)
            }
            Kind::Small { max } => {
                let b: Vec<u8> = (0..=*max as i32).flat_map(i32::to_le_bytes).collect();
                (b, *max as u32 + 1)
            }
            Kind::Lattice | Kind::Float { .. } => return Ok(()),
        };
        let page = Page::DictionaryPage {
            buf: Bytes::from(self.compress(&plain)?),
            num_values: entries,
            encoding: Encoding::PLAIN,
            is_sorted: false,
        };
        let spec = self
            .page_writer()
            .write_page(CompressedPage::new(page, plain.len()))?;
        self.totals.dictionary = spec.bytes_written as i64;
        self.totals.uncompressed += spec.uncompressed_size as i64;
        self.totals.compressed += spec.compressed_size as i64;
        Ok(())
    }

    fn page_writer(&mut self) -> SerializedPageWriter<'_, PageSink> {
        SerializedPageWriter::new(&mut self.sink)
    }

    fn compress(&mut self, data: &[u8]) -> Result<Vec<u8>> {
        self.compressor.compress(data).map_err(zstd_error)
    }

    /// Bytes of rows this writer holds in memory: its open page (at most [`PAGE_ROWS`]
    /// values), its encoded body, and the encoded pages not spilled.
    pub fn memory_size(&self) -> usize {
        self.page.capacity() + self.scratch.capacity() + self.sink.inner().memory_size()
    }

    /// Appends `n` rows of a [`Kind::Constant`] column.
    pub fn push_constant(&mut self, mut n: usize) -> Result<()> {
        debug_assert!(matches!(self.kind, Kind::Constant(_)));
        while n > 0 {
            let take = n.min(PAGE_ROWS - self.page_rows);
            self.page_rows += take;
            n -= take;
            self.end_page_if_full()?;
        }
        Ok(())
    }

    /// Appends the values of a [`Kind::Small`] column.
    pub fn push_small(&mut self, values: &[u8]) -> Result<()> {
        debug_assert!(matches!(self.kind, Kind::Small { .. }));
        self.push_with(values, |w, part| {
            w.page.extend_from_slice(part);
            let (lo, hi) = part
                .iter()
                .fold((u8::MAX, 0), |(l, h), &v| (l.min(v), h.max(v)));
            Some(MinMax::Int(lo as i32, hi as i32))
        })
    }

    /// Appends the values of a [`Kind::Lattice`] column.
    pub fn push_lattice(&mut self, values: &[u16]) -> Result<()> {
        debug_assert!(matches!(self.kind, Kind::Lattice));
        self.push_with(values, |w, part| {
            put_le(&mut w.page, part, |v| (v as i32).to_le_bytes());
            let (lo, hi) = part
                .iter()
                .fold((u16::MAX, 0), |(l, h), &v| (l.min(v), h.max(v)));
            Some(MinMax::Int(lo as i32, hi as i32))
        })
    }

    /// Appends the values of a [`Kind::Float`] column.
    pub fn push_float(&mut self, values: &[f32]) -> Result<()> {
        let stats = match self.kind {
            Kind::Float { stats } => stats,
            _ => unreachable!("push_float on a {:?} column", self.kind),
        };
        self.push_with(values, |w, part| {
            put_le(&mut w.page, part, f32::to_le_bytes);
            stats.then(|| {
                let (lo, hi) = part
                    .iter()
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), &v| {
                        (l.min(v), h.max(v))
                    });
                MinMax::Float(lo, hi)
            })
        })
    }

    /// Appends `values` a page's room at a time: `add` puts a part in the open page and
    /// gives its minimum and maximum (none for a column without statistics).
    fn push_with<T>(
        &mut self,
        mut values: &[T],
        add: impl Fn(&mut Self, &[T]) -> Option<MinMax>,
    ) -> Result<()> {
        while !values.is_empty() {
            let (part, rest) = values.split_at(values.len().min(PAGE_ROWS - self.page_rows));
            if let Some(mm) = add(self, part) {
                self.page_min_max = Some(self.page_min_max.map_or(mm, |a| a.merge(mm)));
            }
            self.page_rows += part.len();
            values = rest;
            self.end_page_if_full()?;
        }
        Ok(())
    }

    fn end_page_if_full(&mut self) -> Result<()> {
        if self.page_rows == PAGE_ROWS {
            self.end_page()?;
        }
        Ok(())
    }

    /// Encodes, compresses and writes the open page.
    fn end_page(&mut self) -> Result<()> {
        let rows = self.page_rows;
        if rows == 0 {
            return Ok(());
        }
        let scratch = &mut self.scratch;
        scratch.clear();
        let (body, encoding): (&[u8], _) = match &self.kind {
            Kind::Constant(_) => {
                scratch.push(0);
                hybrid::rle(0, rows, 0, scratch);
                (scratch, Encoding::RLE_DICTIONARY)
            }
            Kind::Small { max } => {
                if let Some(MinMax::Int(_, hi)) = self.page_min_max
                    && hi > *max as i32
                {
                    return Err(ParquetError::General(format!(
                        "column {}: value {hi} is past its dictionary 0..={max}",
                        self.descr.name()
                    )));
                }
                let width = hybrid::bit_width(*max as u32);
                scratch.push(width);
                hybrid::encode(&self.page, width, scratch);
                (scratch, Encoding::RLE_DICTIONARY)
            }
            // The open page's own bytes; it is cleared, not reallocated, for the next page.
            Kind::Lattice | Kind::Float { .. } => (&self.page, Encoding::PLAIN),
        };
        let uncompressed = body.len();
        let compressed = self.compressor.compress(body).map_err(zstd_error)?;
        let page = Page::DataPage {
            buf: Bytes::from(compressed),
            num_values: rows as u32,
            encoding,
            def_level_encoding: Encoding::RLE,
            rep_level_encoding: Encoding::RLE,
            statistics: None,
        };
        let spec = self
            .page_writer()
            .write_page(CompressedPage::new(page, uncompressed))?;
        let t = &mut self.totals;
        t.offset_index
            .append_offset_and_size(spec.offset as i64, spec.compressed_size as i32);
        t.offset_index.append_row_count(rows as i64);
        t.uncompressed += spec.uncompressed_size as i64;
        t.compressed += spec.compressed_size as i64;
        t.rows += rows as u64;
        t.data_pages += 1;
        self.page.clear();
        self.page_rows = 0;
        let mm = self.page_min_max.take();
        self.index_page(mm);
        Ok(())
    }

    /// Adds the page just written to the column index and the chunk's statistics.
    fn index_page(&mut self, mm: Option<MinMax>) {
        let t = &mut self.totals;
        let mm = match (&self.kind, mm) {
            (Kind::Constant(v), _) => {
                t.column_index.append(false, v.clone(), v.clone(), 0, None);
                return;
            }
            (Kind::Float { stats: false }, _) | (_, None) => return,
            (_, Some(mm)) => mm,
        };
        if let Some(prev) = t.last_page.replace(mm) {
            let (up, down) = prev.steps(mm);
            t.ascending &= up;
            t.descending &= down;
        }
        let (lo, hi) = mm.bytes();
        let nan = matches!(mm, MinMax::Float(..)).then_some(0);
        t.column_index.append(false, lo, hi, 0, nan);
        t.min_max = Some(t.min_max.map_or(mm, |a| a.merge(mm)));
    }
}

/// Appends the 4-byte little-endian form `le` of every value of `part` to `page`.
fn put_le<T: Copy>(page: &mut Vec<u8>, part: &[T], le: impl Fn(T) -> [u8; 4]) {
    let start = page.len();
    page.resize(start + 4 * part.len(), 0);
    for (d, &v) in page[start..].chunks_exact_mut(4).zip(part) {
        d.copy_from_slice(&le(v));
    }
}

fn zstd_error(e: std::io::Error) -> ParquetError {
    ParquetError::General(format!("zstd: {e}"))
}

impl ChunkWriter {
    /// Writes the open page and closes the chunk: its metadata and page indexes (offsets
    /// from the start of its pages) and the pages to copy.
    pub fn close(mut self) -> Result<(ColumnCloseResult, Pages)> {
        self.end_page()?;
        let statistics = self.statistics();
        let ChunkWriter {
            descr,
            kind,
            level,
            mut sink,
            totals: mut t,
            ..
        } = self;
        let dictionary = matches!(kind, Kind::Constant(_) | Kind::Small { .. });
        let data = if dictionary {
            Encoding::RLE_DICTIONARY
        } else {
            Encoding::PLAIN
        };
        let mut stats = Vec::new();
        if dictionary {
            stats.push(PageEncodingStats {
                page_type: PageType::DICTIONARY_PAGE,
                encoding: Encoding::PLAIN,
                count: 1,
            });
        }
        if t.data_pages > 0 {
            stats.push(PageEncodingStats {
                page_type: PageType::DATA_PAGE,
                encoding: data,
                count: t.data_pages,
            });
        }
        let mut meta = ColumnChunkMetaData::builder(descr)
            .set_compression(Compression::ZSTD(ZstdLevel::try_new(level)?))
            .set_encodings_mask(EncodingMask::new_from_encodings(
                [Encoding::PLAIN, data].iter(),
            ))
            .set_page_encoding_stats(stats)
            .set_total_compressed_size(t.compressed)
            .set_total_uncompressed_size(t.uncompressed)
            .set_num_values(t.rows as i64)
            .set_data_page_offset(t.dictionary)
            .set_dictionary_page_offset(dictionary.then_some(0));
        if let Some(s) = statistics {
            meta = meta.set_statistics(s);
        }
        let column_index = if t.data_pages > 0 && !matches!(kind, Kind::Float { stats: false }) {
            t.column_index
                .set_boundary_order(match (t.ascending, t.descending) {
                    (true, _) => BoundaryOrder::ASCENDING,
                    (false, true) => BoundaryOrder::DESCENDING,
                    (false, false) => BoundaryOrder::UNORDERED,
                });
            Some(t.column_index.build()?)
        } else {
            None
        };
        let close = ColumnCloseResult {
            bytes_written: sink.bytes_written() as u64,
            rows_written: t.rows,
            metadata: meta.build()?,
            bloom_filter: None,
            column_index,
            offset_index: Some(t.offset_index.build()),
        };
        sink.flush()?;
        let pages = sink.into_inner()?.into_reader()?;
        Ok((close, pages))
    }

    /// The chunk's statistics (none for a float column without them).
    fn statistics(&self) -> Option<Statistics> {
        let t = &self.totals;
        match (&self.kind, t.min_max) {
            (Kind::Constant(v), _) => {
                let v = (t.rows > 0).then(|| ByteArray::from(v.clone()));
                Some(ValueStatistics::new(v.clone(), v, None, Some(0), false).into())
            }
            (Kind::Float { stats: false }, _) => None,
            (Kind::Float { .. }, mm) => {
                let (lo, hi) = match mm {
                    Some(MinMax::Float(a, b)) => (Some(a), Some(b)),
                    _ => (None, None),
                };
                Some(
                    ValueStatistics::new(lo, hi, None, Some(0), false)
                        .with_nan_count(Some(0))
                        .with_backwards_compatible_min_max(true)
                        .into(),
                )
            }
            (_, mm) => {
                let (lo, hi) = match mm {
                    Some(MinMax::Int(a, b)) => (Some(a), Some(b)),
                    _ => (None, None),
                };
                Some(
                    ValueStatistics::new(lo, hi, None, Some(0), false)
                        .with_backwards_compatible_min_max(true)
                        .into(),
                )
            }
        }
    }
}

/// Copies a closed chunk's pages into the row group `group` (the next column of it).
pub fn append<W: Write + Send>(
    group: &mut SerializedRowGroupWriter<'_, W>,
    (close, pages): (ColumnCloseResult, Pages),
) -> Result<()> {
    match pages {
        Pages::Memory(b) => group.append_column(&b, close),
        Pages::File(f) => group.append_column(&f, close),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parquet::schema::parser::parse_message_type;
    use parquet::schema::types::SchemaDescriptor;
    use std::sync::Arc;

    fn writer(kind: Kind) -> ChunkWriter {
        let schema =
            parse_message_type("message m { required int32 level (INTEGER(8, false)); }").unwrap();
        let descr = SchemaDescriptor::new(Arc::new(schema)).column(0);
        ChunkWriter::new(descr, kind, 3, PageSink::memory()).unwrap()
    }

    #[test]
    fn a_small_value_past_its_dictionary_is_an_error_not_a_corrupt_page() {
        let mut w = writer(Kind::Small { max: 10 });
        w.push_small(&[0, 3, 10, 10]).unwrap();
        w.push_small(&[11]).unwrap();
        let e = w.close().err().expect("11 is past 0..=10");
        assert!(
            e.to_string()
                .contains("value 11 is past its dictionary 0..=10"),
            "{e}"
        );
        let mut w = writer(Kind::Small { max: 10 });
        w.push_small(&[0, 3, 10, 10]).unwrap();
        let (close, _) = w.close().unwrap();
        assert_eq!(close.rows_written, 4);
    }

    #[test]
    fn writer_bytes_cover_a_writers_context_and_grow_with_the_level() {
        let schema =
            parse_message_type("message m { required int32 i (INTEGER(16, false)); }").unwrap();
        let descr = SchemaDescriptor::new(Arc::new(schema)).column(0);
        // Lattice-like values over two pages, as a shape's `i` column has them.
        let values: Vec<u16> = (0..PAGE_ROWS as u32 * 2)
            .map(|r| (r.wrapping_mul(2_654_435_761) >> 22) as u16)
            .collect();
        for level in [1, 3, 9, 19, 22] {
            let mut w =
                ChunkWriter::new(descr.clone(), Kind::Lattice, level, PageSink::memory()).unwrap();
            w.push_lattice(&values).unwrap();
            let context = w.compressor.context_mut().sizeof() as u64;
            let held = context + (4 * PAGE_ROWS) as u64;
            assert!(writer_bytes(level) >= held, "level {level}: {held} B held");
        }
        assert!(writer_bytes(19) > 4 * writer_bytes(3));
        assert!(
            writer_bytes(3) < 2 << 20,
            "the default level's writer: {}",
            writer_bytes(3)
        );
    }
}
