//! Predicted labels back to meshes: a Parquet file (or columns) of `i, j, k, label` on a
//! shape's lattice or on a dense grid, meshed by the 3PSDF rule.
//!
//! A prediction file has one row per lattice point: `i`, `j`, `k` (any integer type) and
//! either `label` (0 inside, 1 outside, 2 null; any integer type) or `logits` (a list of
//! three floats per row, the label being their argmax), plus an optional `sdf` (floats,
//! used by `Field::Sdf`). Rows may come in any order. The points are those of the shape's
//! own rows (its octree's corners, lattice `[0, 2^D]^3`) or of a dense grid
//! `[0, N]^3` of any resolution `N`. A cell is meshed where its eight corners are all
//! present, signed and mixed ([`Cells::Signed`]); a null corner switches the cell off.

use crate::field::label::{Labels, NULL};
use crate::field::marching::{self, Cells, Field, MarchError};
use crate::mesh::Mesh;
use arrow_array::cast::AsArray;
use arrow_array::{Array, ArrayRef, FixedSizeListArray, ListArray, RecordBatch};
use std::path::{Path, PathBuf};

/// Errors of reading or meshing predictions.
#[derive(Debug, thiserror::Error)]
pub enum PredictionError {
    /// The file cannot be opened or is not Parquet.
    #[error("{path}: cannot read predictions: {message}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// A column is missing or has the wrong type.
    #[error("{path}: predictions column `{column}`: {message}")]
    Column {
        /// The file (or `<arrays>`).
        path: PathBuf,
        /// The column.
        column: &'static str,
        /// What is wrong.
        message: String,
    },
    /// A value is out of range, or a point is given twice.
    #[error("{path}: predictions row {row}: {message}")]
    Value {
        /// The file (or `<arrays>`).
        path: PathBuf,
        /// Row index in the file.
        row: usize,
        /// What is wrong.
        message: String,
    },
    /// Meshing failed.
    #[error(transparent)]
    March(#[from] MarchError),
}

/// Predicted values, one per lattice point, in any order.
#[derive(Clone, Debug, Default)]
pub struct Predictions {
    /// Lattice coordinates.
    pub ijk: Vec<[u32; 3]>,
    /// 0 inside, 1 outside, 2 null.
    pub label: Vec<u8>,
    /// Signed distances (cube units), if predicted.
    pub sdf: Option<Vec<f32>>,
}

/// Reads a prediction file.
pub fn read(path: &Path) -> Result<Predictions, PredictionError> {
    use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
    let read_err = |message: String| PredictionError::Read {
        path: path.into(),
        message: if message.contains("Disabled feature") {
            format!(
                "{message} (this build reads zstd-compressed or uncompressed Parquet: write \
                 with compression=\"zstd\", e.g. pyarrow.parquet.write_table(t, path, \
                 compression=\"zstd\"))"
            )
        } else {
            message
        },
    };
    let file = std::fs::File::open(path).map_err(|e| read_err(e.to_string()))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.build())
        .map_err(|e| read_err(e.to_string()))?;
    let mut out = Predictions::default();
    for batch in reader {
        let batch = batch.map_err(|e| read_err(e.to_string()))?;
        append(&mut out, &batch, path)?;
    }
    Ok(out)
}

fn append(out: &mut Predictions, batch: &RecordBatch, path: &Path) -> Result<(), PredictionError> {
    let col_err = |column: &'static str, message: String| PredictionError::Column {
        path: path.into(),
        column,
        message,
    };
    let get = |name: &'static str| batch.column_by_name(name).cloned();
    let need = |name: &'static str| get(name).ok_or_else(|| col_err(name, "missing".into()));
    let base = out.ijk.len();
    let (i, j, k) = (
        ints(&need("i")?).map_err(|m| col_err("i", m))?,
        ints(&need("j")?).map_err(|m| col_err("j", m))?,
        ints(&need("k")?).map_err(|m| col_err("k", m))?,
    );
    let label: Vec<i64> = match (get("label"), get("logits")) {
        (Some(l), _) => ints(&l).map_err(|m| col_err("label", m))?,
        (None, Some(l)) => argmax(&l).map_err(|m| col_err("logits", m))?,
        (None, None) => return Err(col_err("label", "missing (and no `logits`)".into())),
    };
    for (r, ((&a, &b), (&c, &l))) in i.iter().zip(&j).zip(k.iter().zip(&label)).enumerate() {
        let bad = |message: String| PredictionError::Value {
            path: path.into(),
            row: base + r,
            message,
        };
        if [a, b, c]
            .iter()
            .any(|&x| !(0..=u16::MAX as i64).contains(&x))
        {
            return Err(bad(format!(
                "lattice point ({a}, {b}, {c}) is outside [0, 65535]"
            )));
        }
        if !(0..=2).contains(&l) {
            return Err(bad(format!("label {l} is not 0, 1 or 2")));
        }
        out.ijk.push([a as u32, b as u32, c as u32]);
        out.label.push(l as u8);
    }
    if let Some(s) = get("sdf") {
        let s = floats(&s).map_err(|m| col_err("sdf", m))?;
        out.sdf
            .get_or_insert_with(|| vec![f32::NAN; base])
            .extend(s.iter().map(|&x| x as f32));
    } else if let Some(v) = &mut out.sdf {
        v.resize(out.ijk.len(), f32::NAN);
    }
    Ok(())
}

/// An integer column as `i64`.
fn ints(a: &ArrayRef) -> Result<Vec<i64>, String> {
    use arrow_array::types::*;
    macro_rules! try_ty {
        ($($t:ty),*) => {$(
            if let Some(p) = a.as_any().downcast_ref::<arrow_array::PrimitiveArray<$t>>() {
                if p.null_count() > 0 {
                    return Err("has nulls".into());
                }
                return Ok(p.values().iter().map(|&v| v as i64).collect());
            }
        )*};
    }
    try_ty!(
        UInt8Type, UInt16Type, UInt32Type, UInt64Type, Int8Type, Int16Type, Int32Type, Int64Type
    );
    Err(format!("type {} is not an integer type", a.data_type()))
}

/// A float column as `f64`.
fn floats(a: &ArrayRef) -> Result<Vec<f64>, String> {
    use arrow_array::types::{Float32Type, Float64Type};
    if let Some(p) = a.as_primitive_opt::<Float32Type>() {
        return Ok(p.iter().map(|v| v.map_or(f64::NAN, f64::from)).collect());
    }
    if let Some(p) = a.as_primitive_opt::<Float64Type>() {
        return Ok(p.iter().map(|v| v.unwrap_or(f64::NAN)).collect());
    }
    Err(format!("type {} is not a float type", a.data_type()))
}

/// The argmax of each row's three logits.
fn argmax(a: &ArrayRef) -> Result<Vec<i64>, String> {
    let (values, offsets): (ArrayRef, Vec<usize>) =
        if let Some(l) = a.as_any().downcast_ref::<FixedSizeListArray>() {
            let w = l.value_length() as usize;
            (l.values().clone(), (0..=l.len()).map(|r| r * w).collect())
        } else if let Some(l) = a.as_any().downcast_ref::<ListArray>() {
            let o = l.value_offsets();
            let first = o[0] as usize;
            (
                l.values().clone(),
                o.iter().map(|&x| x as usize - first).collect(),
            )
        } else {
            return Err(format!("type {} is not a list of 3 floats", a.data_type()));
        };
    let v = floats(&values)?;
    offsets
        .windows(2)
        .map(|w| {
            let row = &v[w[0]..w[1]];
            if row.len() != 3 {
                return Err(format!("a row has {} logits, not 3", row.len()));
            }
            Ok((0..3).fold(0usize, |b, c| if row[c] > row[b] { c } else { b }) as i64)
        })
        .collect()
}

/// The rows of `p` as [`Labels`] ordered by `(k, j, i)`; a point given twice is an error.
pub fn to_labels(p: &Predictions, path: &Path) -> Result<Labels, PredictionError> {
    let mut order: Vec<usize> = (0..p.ijk.len()).collect();
    order.sort_unstable_by_key(|&r| {
        let [i, j, k] = p.ijk[r];
        (k, j, i)
    });
    let mut l = Labels::with_capacity(order.len());
    for (n, &r) in order.iter().enumerate() {
        if n > 0 && p.ijk[order[n - 1]] == p.ijk[r] {
            return Err(PredictionError::Value {
                path: path.into(),
                row: r,
                message: format!("lattice point {:?} is given twice", p.ijk[r]),
            });
        }
        let [i, j, k] = p.ijk[r];
        l.i.push(i as u16);
        l.j.push(j as u16);
        l.k.push(k as u16);
        l.level.push(0);
        l.label.push(p.label[r]);
        let s = p.sdf.as_ref().map_or(f32::NAN, |s| s[r]);
        l.sdf.push(if p.label[r] == NULL { f32::NAN } else { s });
    }
    Ok(l)
}

/// Which cells predictions are meshed in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum CellChoice {
    /// Every cell whose eight corners are predicted, signed and mixed (the 3PSDF rule).
    #[default]
    Signed,
    /// Only the shape's own surface cells (its octree's, from the dataset's `surface`
    /// column; the cells `mesh` meshes), each where its predicted corners are all signed
    /// and mixed.
    Surface,
}

/// Meshes predictions on the lattice `[0, resolution]^3` (the shape's `2^D`, or a dense
/// grid's `N`) in cube coordinates: the lattice is that of depth `ceil(log2 N)`, and the
/// vertices are scaled to the cube when `N` is not a power of two. `surface` restricts the
/// cells to the given ones (the shape's surface cells, on its own lattice).
pub fn mesh(
    p: &Predictions,
    resolution: u32,
    field: Field,
    (shape, surface): (&str, Option<&[[u16; 3]]>),
    path: &Path,
) -> Result<Mesh, PredictionError> {
    if field == Field::Sdf && p.sdf.is_none() {
        return Err(PredictionError::Column {
            path: path.into(),
            column: "sdf",
            message: "missing: --field sdf places vertices from predicted distances".into(),
        });
    }
    let resolution = resolution.max(1);
    if let Some(r) = p.ijk.iter().position(|c| c.iter().any(|&x| x > resolution)) {
        return Err(PredictionError::Value {
            path: path.into(),
            row: r,
            message: format!(
                "lattice point {:?} is past the lattice [0, {resolution}]^3",
                p.ijk[r]
            ),
        });
    }
    let labels = to_labels(p, path)?;
    let depth = resolution.next_power_of_two().trailing_zeros() as u8;
    let cells = match surface {
        Some(list) => Cells::SignedList(list),
        None => Cells::Signed,
    };
    let mut m = marching::extract(&labels, depth, field, cells, shape)?;
    let lattice = 1u32 << depth;
    if lattice != resolution {
        let f = lattice as f64 / resolution as f64;
        for q in &mut m.positions {
            *q = q.map(|x| ((x as f64 + 0.5) * f - 0.5) as f32);
        }
    }
    Ok(m)
}

/// The minimum corners of the surface cells of shape `row` of the dataset at `root`
/// (bit 0 of its `surface` column).
pub fn surface_cells(
    root: &Path,
    row: &crate::dataset::read::ShapeRow,
) -> Result<Vec<[u16; 3]>, crate::dataset::lookup::DatasetError> {
    let l = crate::dataset::lookup::read_shape_points(root, row)?.labels;
    Ok((0..l.surface.len())
        .filter(|&r| l.surface[r] & 1 != 0)
        .map(|r| [l.i[r], l.j[r], l.k[r]])
        .collect())
}

/// Reads the prediction file `path` of shape `row` of the dataset at `root` and meshes it
/// on the lattice `[0, resolution]^3` (default: the shape's own, `2^depth`) in `cells`,
/// in cube coordinates.
pub fn mesh_file(
    (root, row): (&Path, &crate::dataset::read::ShapeRow),
    path: &Path,
    resolution: Option<u32>,
    field: Field,
    cells: CellChoice,
) -> Result<Mesh, PredictionError> {
    let p = read(path)?;
    let n = resolution.unwrap_or(1u32 << row.depth);
    let surface = match cells {
        CellChoice::Signed => None,
        CellChoice::Surface => {
            if n != 1u32 << row.depth {
                return Err(PredictionError::Read {
                    path: path.into(),
                    message: format!(
                        "the shape's surface cells are on its own lattice [0, {}]^3, not [0, {n}]^3",
                        1u32 << row.depth
                    ),
                });
            }
            Some(surface_cells(root, row).map_err(|e| PredictionError::Read {
                path: path.into(),
                message: e.to_string(),
            })?)
        }
    };
    mesh(&p, n, field, (&row.shape_id, surface.as_deref()), path)
}

/// The prediction file of shape `id` in folder `dir`: `dir/NAME.parquet`, `NAME` the id
/// with every character but ASCII letters, digits, `-`, `_` and `.` replaced by `_`.
pub fn file_in(dir: &Path, id: &str) -> PathBuf {
    let name: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    dir.join(format!("{name}.parquet"))
}
