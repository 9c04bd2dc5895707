//! Finds a shape's rows by lattice coordinates `(i, j, k)` (rows ordered by `(k, j, i)`).
//!
//! Rows of one lattice line (fixed `j`, `k`) are contiguous and ordered by `i`, so an
//! index of where each line starts turns a lookup into a short binary search. Up to
//! depth 11 the index is a dense array over all `(2^D + 1)^2` lines; deeper, a sorted
//! list of the lines that have rows.

use crate::field::label::Labels;

/// Errors of indexing a shape's rows.
#[derive(Debug, thiserror::Error)]
pub enum LatticeError {
    /// A lattice coordinate is past `2^D`.
    #[error("row {row}: lattice point ({i}, {j}, {k}) is outside 0..={n}")]
    Range {
        /// Row index.
        row: usize,
        /// i.
        i: u32,
        /// j.
        j: u32,
        /// k.
        k: u32,
        /// `2^D`.
        n: u32,
    },
    /// Rows are not strictly increasing in `(k, j, i)` (out of order, or a point twice).
    #[error(
        "row {row}: lattice point ({i}, {j}, {k}) is not after the previous row in (k, j, i) order (out of order or repeated)"
    )]
    Order {
        /// Row index.
        row: usize,
        /// i.
        i: u32,
        /// j.
        j: u32,
        /// k.
        k: u32,
    },
}

/// Deepest level with a dense line index.
const DENSE_MAX_DEPTH: u8 = 11;

enum Lines {
    /// `start[line]..start[line + 1]`, `line = k * (n + 1) + j`.
    Dense(Vec<u32>),
    /// Sorted `(line, first row)` of every line with rows, plus a sentinel.
    Sparse(Vec<(u64, u32)>),
}

/// An index of a shape's rows by lattice line.
pub struct LatticeIndex<'a> {
    labels: &'a Labels,
    n: u32,
    lines: Lines,
}

impl<'a> LatticeIndex<'a> {
    /// Indexes `labels` of depth `depth`; fails on a coordinate past `2^depth` or rows
    /// not strictly ordered by `(k, j, i)`.
    pub fn new(labels: &'a Labels, depth: u8) -> Result<Self, LatticeError> {
        let n = 1u32 << depth;
        let rows = labels.len();
        let key = |r: usize| -> u64 {
            ((labels.k[r] as u64) << 32) | ((labels.j[r] as u64) << 16) | labels.i[r] as u64
        };
        for r in 0..rows {
            let (i, j, k) = (labels.i[r] as u32, labels.j[r] as u32, labels.k[r] as u32);
            if i > n || j > n || k > n {
                return Err(LatticeError::Range { row: r, i, j, k, n });
            }
            if r > 0 && key(r) <= key(r - 1) {
                return Err(LatticeError::Order { row: r, i, j, k });
            }
        }
        let line_of = |r: usize| labels.k[r] as u64 * (n as u64 + 1) + labels.j[r] as u64;
        let lines = if depth <= DENSE_MAX_DEPTH {
            let count = (n as usize + 1) * (n as usize + 1);
            let mut start = vec![0u32; count + 1];
            for r in 0..rows {
                start[line_of(r) as usize + 1] += 1;
            }
            for l in 1..start.len() {
                start[l] += start[l - 1];
            }
            Lines::Dense(start)
        } else {
            let mut v: Vec<(u64, u32)> = Vec::new();
            for r in 0..rows {
                let l = line_of(r);
                if v.last().is_none_or(|&(p, _)| p != l) {
                    v.push((l, r as u32));
                }
            }
            v.push((u64::MAX, rows as u32));
            Lines::Sparse(v)
        };
        Ok(Self { labels, n, lines })
    }

    /// The rows `start..end` of lattice line `(j, k)` (empty when it has none).
    #[inline]
    pub fn line(&self, j: u32, k: u32) -> (usize, usize) {
        if j > self.n || k > self.n {
            return (0, 0);
        }
        let l = k as u64 * (self.n as u64 + 1) + j as u64;
        match &self.lines {
            Lines::Dense(start) => (start[l as usize] as usize, start[l as usize + 1] as usize),
            Lines::Sparse(v) => match v.binary_search_by_key(&l, |&(line, _)| line) {
                Ok(p) => (v[p].1 as usize, v[p + 1].1 as usize),
                Err(_) => (0, 0),
            },
        }
    }

    /// The row of lattice point `(i, j, k)`, if the shape has one.
    #[inline]
    pub fn find(&self, i: u32, j: u32, k: u32) -> Option<usize> {
        if i > self.n || j > self.n || k > self.n {
            return None;
        }
        let (s, e) = self.line(j, k);
        let slice = &self.labels.i[s..e];
        slice.binary_search(&(i as u16)).ok().map(|p| s + p)
    }

    /// `2^D`.
    pub fn resolution(&self) -> u32 {
        self.n
    }

    /// The rows of the eight corners of the finest cell with minimum corner `(i, j, k)`,
    /// corner `c = dx + 2 dy + 4 dz` at `(i + dx, j + dy, k + dz)`; `Err(c)` names the
    /// first corner without a row.
    pub fn cell_corners(&self, i: u32, j: u32, k: u32) -> Result<[usize; 8], usize> {
        let mut out = [0usize; 8];
        for (pair, (dy, dz)) in [(0, 0), (1, 0), (0, 1), (1, 1)].into_iter().enumerate() {
            let c = 2 * pair;
            let r = self.find(i, j + dy, k + dz).ok_or(c)?;
            out[c] = r;
            // The next lattice point of a line is the next row when it exists.
            let r1 = r + 1;
            if r1 < self.labels.len()
                && self.labels.i[r1] as u32 == i + 1
                && self.labels.j[r1] as u32 == j + dy
                && self.labels.k[r1] as u32 == k + dz
            {
                out[c + 1] = r1;
            } else {
                return Err(c + 1);
            }
        }
        Ok(out)
    }
}
