//! The adaptive octree over the cube: a cell is split iff a triangle overlaps its closed box.
//!
//! Cells are addressed on the integer lattice of the finest level: a cell at level `l`
//! has its minimum corner at lattice point `(i, j, k)`, multiples of `2^(D - l)`, and
//! spans that many finest cells. Every cell that meets the surface is split down to
//! depth `D` (a *surface cell*); the empty children met on the way stay as leaves at
//! their level (*empty leaves*). Triangle lists are narrowed from parent to child, so a
//! triangle is only ever tested against the children of cells it overlaps.

use crate::geometry::vertices;
use crate::geometry::{Aabb3, TriangleTest, triangle_overlaps_box};
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// The deepest supported level: lattice coordinates `0..=2^15` fit in `u16`.
pub const MAX_DEPTH: u8 = 15;

/// Levels above this one build their children one after the other, straight into the
/// tree's vectors, so no more than a part of the tree is ever held twice.
const SEQUENTIAL_LEVELS: u8 = 2;

/// Levels below [`SEQUENTIAL_LEVELS`] and above this one build their eight subtrees in
/// parallel, then join them.
const PARALLEL_LEVELS: u8 = SEQUENTIAL_LEVELS + 3;

/// An empty leaf: its minimum lattice corner and its level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EmptyLeaf {
    /// Minimum corner on the finest lattice.
    pub min: [u16; 3],
    /// Level of the leaf (its side is `2^(depth - level)` finest cells).
    pub level: u8,
}

/// The leaves of an octree of one shape.
#[derive(Clone, Debug, Default)]
pub struct Octree {
    /// Maximum depth `D`.
    pub depth: u8,
    /// Minimum lattice corner of every surface cell (level `D`), in depth-first order.
    pub surface: Vec<[u16; 3]>,
    /// `surface_tris[surface_offsets[c]..surface_offsets[c + 1]]` are the triangles that
    /// overlap surface cell `c`, in ascending order.
    pub surface_offsets: Vec<u32>,
    /// Concatenated triangle lists of the surface cells.
    pub surface_tris: Vec<u32>,
    /// Every empty leaf, in depth-first order.
    pub empty: Vec<EmptyLeaf>,
}

impl Octree {
    /// The triangles overlapping surface cell `c`.
    #[inline]
    pub fn cell_triangles(&self, c: usize) -> &[u32] {
        &self.surface_tris[self.surface_offsets[c] as usize..self.surface_offsets[c + 1] as usize]
    }

    /// Number of finest cells per side of the cube: `2^D`.
    pub fn resolution(&self) -> u32 {
        1u32 << self.depth
    }

    /// Bytes the octree holds (its vectors' capacities).
    pub fn bytes(&self) -> u64 {
        (6 * self.surface.capacity()
            + 4 * self.surface_offsets.capacity()
            + 4 * self.surface_tris.capacity()
            + std::mem::size_of::<EmptyLeaf>() * self.empty.capacity()) as u64
    }
}

/// Bytes a leaf adds to an octree: a surface cell with `tris` triangles, or an empty leaf.
fn leaf_bytes(tris: Option<usize>) -> u64 {
    match tris {
        Some(t) => (6 + 4 + 4 * t) as u64,
        None => std::mem::size_of::<EmptyLeaf>() as u64,
    }
}

/// The closed box of the cell at `level` with minimum lattice corner `min`, for an
/// octree of depth `depth` over `[-0.5, 0.5]^3`. Exact in `f64`.
#[inline]
pub fn cell_box(min: [u32; 3], level: u8, depth: u8) -> Aabb3 {
    let h = 1.0 / (1u64 << depth) as f64;
    let size = (1u64 << (depth - level)) as f64 * h;
    let lo = DVec3::new(min[0] as f64, min[1] as f64, min[2] as f64) * h - DVec3::splat(0.5);
    Aabb3::new(lo, lo + DVec3::splat(size))
}

/// The position of lattice point `(i, j, k)` at depth `depth` in the cube.
#[inline]
pub fn lattice_point(i: u32, j: u32, k: u32, depth: u8) -> DVec3 {
    let h = 1.0 / (1u64 << depth) as f64;
    DVec3::new(i as f64, j as f64, k as f64) * h - DVec3::splat(0.5)
}

/// Errors of the octree stage.
#[derive(Debug, thiserror::Error)]
pub enum OctreeError {
    /// The depth is outside `1..=MAX_DEPTH`.
    #[error("depth {0} is outside 1..={MAX_DEPTH}")]
    Depth(u8),
    /// The octree outgrew the bytes it was allowed ([`build_within`]).
    #[error("the depth-{depth} octree passed {limit_text} after {mb} MB of leaves")]
    Memory {
        /// The depth.
        depth: u8,
        /// Megabytes of leaves built when it stopped.
        mb: u64,
        /// The limit, in words.
        limit_text: String,
    },
}

struct Ctx<'a> {
    positions: &'a [DVec3],
    triangles: &'a [[u32; 3]],
    /// Per triangle, its bounding box rounded outwards to `f32` (half the bytes of the
    /// exact box). A box only picks the children a triangle may meet, never decides an
    /// overlap: a wider box can only add children, which the exact test then rejects, so the
    /// tree is the same as with the exact boxes.
    bounds: Vec<OuterBox>,
    depth: u8,
    /// Bytes of the leaves built so far, over every thread.
    used: AtomicU64,
    /// Stop once `used` passes this.
    max_bytes: u64,
    /// Set once `used` passed `max_bytes`: every thread stops.
    over: AtomicBool,
}

#[derive(Default)]
struct Out {
    surface: Vec<[u16; 3]>,
    offsets: Vec<u32>,
    tris: Vec<u32>,
    empty: Vec<EmptyLeaf>,
    /// Bytes of leaves not yet added to the shared count.
    pending: u64,
}

impl Out {
    fn shrink(&mut self) {
        self.surface.shrink_to_fit();
        self.offsets.shrink_to_fit();
        self.tris.shrink_to_fit();
        self.empty.shrink_to_fit();
    }

    fn append(&mut self, other: Out) {
        let base = self.tris.len() as u32;
        self.surface.extend(other.surface);
        self.offsets
            .extend(other.offsets.into_iter().map(|o| o + base));
        self.tris.extend(other.tris);
        self.empty.extend(other.empty);
    }
}

/// The tree's vectors filled near the root, in order, and the subtree built last: it is
/// appended while the next one is built, so that the other threads are not idle while one
/// copies it.
#[derive(Default)]
struct Sink {
    out: Out,
    pending: Option<Vec<Out>>,
}

impl Sink {
    /// Appends the subtree `build` gives (its parts, in order), after the one before it.
    fn subtree(&mut self, build: impl FnOnce() -> Vec<Out> + Send) {
        let parts = match self.pending.take() {
            Some(before) => {
                let out = &mut self.out;
                rayon::join(build, || before.into_iter().for_each(|p| out.append(p))).0
            }
            None => build(),
        };
        self.pending = Some(parts);
    }

    /// Appends an empty leaf, after the subtree before it.
    fn empty(&mut self, leaf: EmptyLeaf) {
        self.flush();
        self.out.empty.push(leaf);
    }

    fn flush(&mut self) {
        for part in self.pending.take().into_iter().flatten() {
            self.out.append(part);
        }
    }

    /// Everything appended.
    fn finish(mut self) -> Out {
        self.flush();
        self.out
    }
}

/// Builds the octree of depth `depth` over the triangles (in cube coordinates).
///
/// The root is tested against every triangle once; below it, each child only tests the
/// triangles of its parent, and only the children its bounding box reaches. Above the
/// last level, a triangle whose bounding box lies in one octant of its parent is passed
/// to that child without a test: it meets the parent, so it meets that child (the part of
/// the parent its bounding box can reach). Every test is exact
/// ([`triangle_overlaps_box`]) on the cell's own closed box, at every level, so a cell is
/// split iff a triangle overlaps it, and the surface cells are exactly the finest cells a
/// triangle overlaps, each with exactly the triangles that overlap it.
pub fn build(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    depth: u8,
) -> Result<Octree, OctreeError> {
    build_within(positions, triangles, depth, u64::MAX, String::new)
}

/// [`build`], stopping with [`OctreeError::Memory`] (whose message says `limit_text()`)
/// once the leaves built hold more than `max_bytes`.
pub fn build_within(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    depth: u8,
    max_bytes: u64,
    limit_text: impl FnOnce() -> String,
) -> Result<Octree, OctreeError> {
    if depth == 0 || depth > MAX_DEPTH {
        return Err(OctreeError::Depth(depth));
    }
    let bounds: Vec<OuterBox> = triangles
        .par_iter()
        .map(|t| {
            let [a, b, c] = vertices(positions, *t);
            OuterBox::new(a.min(b).min(c), a.max(b).max(c))
        })
        .collect();
    let ctx = Ctx {
        positions,
        triangles,
        bounds,
        depth,
        used: AtomicU64::new(0),
        max_bytes,
        over: AtomicBool::new(false),
    };
    let root = cell_box([0, 0, 0], 0, depth);
    let root_tris: Vec<u32> = (0..triangles.len() as u32)
        .into_par_iter()
        .filter(|&t| ctx.overlaps(t, &root))
        .collect();
    let mut out = Out::default();
    if root_tris.is_empty() {
        out.empty.push(EmptyLeaf {
            min: [0, 0, 0],
            level: 0,
        });
    } else {
        let mut sink = Sink::default();
        ctx.subtree_into([0, 0, 0], 0, &root_tris, &mut sink);
        out = sink.finish();
    }
    if ctx.over.load(Ordering::Relaxed) {
        return Err(OctreeError::Memory {
            depth,
            mb: ctx.used.load(Ordering::Relaxed) / 1_000_000,
            limit_text: limit_text(),
        });
    }
    out.offsets.push(out.tris.len() as u32);
    out.shrink();
    Ok(Octree {
        depth,
        surface: out.surface,
        surface_offsets: out.offsets,
        surface_tris: out.tris,
        empty: out.empty,
    })
}

impl Ctx<'_> {
    /// Counts `bytes` more of leaves in `out`, adding them to the shared count a
    /// megabyte at a time; past the limit, every thread stops.
    #[inline]
    fn count(&self, out: &mut Out, bytes: u64) {
        out.pending += bytes;
        if out.pending >= 1 << 20 {
            self.flush(out);
        }
    }

    /// Adds `out`'s pending bytes to the shared count.
    fn flush(&self, out: &mut Out) {
        let total = self.used.fetch_add(out.pending, Ordering::Relaxed) + out.pending;
        out.pending = 0;
        if total > self.max_bytes {
            self.over.store(true, Ordering::Relaxed);
        }
    }

    #[inline]
    fn overlaps(&self, t: u32, bx: &Aabb3) -> bool {
        let [a, b, c] = vertices(self.positions, self.triangles[t as usize]);
        triangle_overlaps_box(a, b, c, bx)
    }

    /// Splits the triangles of an occupied cell among its eight children. With `tests`,
    /// `tris` index into it (a subtree's triangles prepared once, [`Ctx::subtree`]);
    /// without, they are the mesh's triangles, prepared here as needed.
    fn split(
        &self,
        min: [u32; 3],
        level: u8,
        tris: &[u32],
        tests: Option<&[TriangleTest]>,
        children: &mut [Vec<u32>; 8],
    ) {
        for c in children.iter_mut() {
            c.clear();
        }
        let half = 1u32 << (self.depth - level - 1);
        let mid = cell_box(
            [min[0] + half, min[1] + half, min[2] + half],
            level + 1,
            self.depth,
        )
        .min;
        let last_level = level + 1 == self.depth;
        let boxes: [Aabb3; 8] =
            std::array::from_fn(|c| cell_box(child_min(min, half, c), level + 1, self.depth));
        for &t in tris {
            // A box only picks the children the triangle may meet (its own exact box, or
            // the f32 box rounded outwards); the exact test decides.
            let (lo, hi) = match tests {
                Some(tests) => tests[t as usize].bounds(),
                None => self.bounds[t as usize].widen(),
            };
            let reach = reached(lo, hi, mid);
            if reach.count_ones() == 1 && !last_level {
                children[reach.trailing_zeros() as usize].push(t);
                continue;
            }
            let made;
            let test = match tests {
                Some(tests) => &tests[t as usize],
                None => {
                    made = self.test(t);
                    &made
                }
            };
            let mut rest = reach;
            while rest != 0 {
                let c = rest.trailing_zeros() as usize;
                rest &= rest - 1;
                if test.overlaps(&boxes[c]) {
                    children[c].push(t);
                }
            }
        }
    }

    /// [`Ctx::split`] of the mesh's triangles (no prepared tests), in parallel pieces of
    /// [`SPLIT_PIECE`] triangles when there are more: each piece splits its own triangles,
    /// and the pieces' lists are joined in order, so every child's list is the one a single
    /// pass gives.
    fn split_mesh(&self, min: [u32; 3], level: u8, tris: &[u32], children: &mut [Vec<u32>; 8]) {
        if tris.len() <= SPLIT_PIECE {
            self.split(min, level, tris, None, children);
            return;
        }
        let pieces: Vec<[Vec<u32>; 8]> = tris
            .par_chunks(SPLIT_PIECE)
            .map(|piece| {
                let mut lists: [Vec<u32>; 8] = Default::default();
                self.split(min, level, piece, None, &mut lists);
                lists
            })
            .collect();
        for (c, list) in children.iter_mut().enumerate() {
            list.clear();
            list.reserve(pieces.iter().map(|p| p[c].len()).sum());
            for p in &pieces {
                list.extend_from_slice(&p[c]);
            }
        }
    }

    /// Triangle `t` prepared for overlap tests.
    #[inline]
    fn test(&self, t: u32) -> TriangleTest {
        let [a, b, c] = vertices(self.positions, self.triangles[t as usize]);
        TriangleTest::new(a, b, c)
    }

    /// Appends the leaves below an occupied cell to `sink`: near the root one child after
    /// the other, below that a subtree at a time, built in parallel.
    fn subtree_into(&self, min: [u32; 3], level: u8, tris: &[u32], sink: &mut Sink) {
        if self.over.load(Ordering::Relaxed) {
            return;
        }
        if level >= SEQUENTIAL_LEVELS || level >= self.depth {
            sink.subtree(|| self.subtree(min, level, tris));
            return;
        }
        let mut children: [Vec<u32>; 8] = Default::default();
        self.split_mesh(min, level, tris, &mut children);
        let half = 1u32 << (self.depth - level - 1);
        for (c, list) in children.iter().enumerate() {
            let cm = child_min(min, half, c);
            if list.is_empty() {
                sink.empty(EmptyLeaf {
                    min: cm.map(|v| v as u16),
                    level: level + 1,
                });
            } else {
                self.subtree_into(cm, level + 1, list, sink);
            }
        }
    }

    /// The leaves below an occupied cell, as parts in order: the parallel levels pass their
    /// children's parts up as they are, so a leaf is copied once, into the tree (by
    /// [`Sink`]), not once more at every parallel level.
    fn subtree(&self, min: [u32; 3], level: u8, tris: &[u32]) -> Vec<Out> {
        if level < PARALLEL_LEVELS && level < self.depth {
            let mut children: [Vec<u32>; 8] = Default::default();
            self.split_mesh(min, level, tris, &mut children);
            let half = 1u32 << (self.depth - level - 1);
            let parts: Vec<Vec<Out>> = children
                .into_par_iter()
                .enumerate()
                .map(|(c, list)| {
                    let cm = child_min(min, half, c);
                    if list.is_empty() {
                        let mut o = Out::default();
                        o.empty.push(EmptyLeaf {
                            min: cm.map(|v| v as u16),
                            level: level + 1,
                        });
                        vec![o]
                    } else {
                        self.subtree(cm, level + 1, &list)
                    }
                })
                .collect();
            if self.over.load(Ordering::Relaxed) {
                // Past the limit: the parts are dropped, not kept.
                return Vec::new();
            }
            parts.into_iter().flatten().collect()
        } else {
            let mut out = Out::default();
            let mut scratch: Vec<[Vec<u32>; 8]> =
                (level..self.depth).map(|_| Default::default()).collect();
            // Every triangle of the subtree prepared once, not once per cell it is tested
            // against; below, lists hold indices into `tests` (ascending, as `tris` is).
            // Past PREPARED_MAX triangles (their 416 bytes each would not be counted by the
            // memory limit) they are prepared per test, as above, and lists hold mesh indices.
            let prepare = tris.len() <= PREPARED_MAX;
            let tests: Vec<TriangleTest> = if prepare {
                tris.iter().map(|&t| self.test(t)).collect()
            } else {
                Vec::new()
            };
            let local: Vec<u32> = if prepare {
                (0..tris.len() as u32).collect()
            } else {
                tris.to_vec()
            };
            let sub = Subtree {
                tris,
                tests: prepare.then_some(&tests[..]),
            };
            self.serial(min, level, &sub, &local, &mut scratch, &mut out);
            self.flush(&mut out);
            out.shrink();
            vec![out]
        }
    }

    /// Appends the leaves below an occupied cell to `out`, one child after the other;
    /// `tris` index into `sub`'s triangles.
    fn serial(
        &self,
        min: [u32; 3],
        level: u8,
        sub: &Subtree<'_>,
        tris: &[u32],
        scratch: &mut [[Vec<u32>; 8]],
        out: &mut Out,
    ) {
        if level == self.depth {
            out.surface.push(min.map(|v| v as u16));
            out.offsets.push(out.tris.len() as u32);
            out.tris.extend(tris.iter().map(|&l| sub.global(l)));
            self.count(out, leaf_bytes(Some(tris.len())));
            return;
        }
        if self.over.load(Ordering::Relaxed) {
            return;
        }
        let (mine, deeper) = scratch
            .split_first_mut()
            .expect("one scratch level per level");
        self.split(min, level, tris, sub.tests, mine);
        let half = 1u32 << (self.depth - level - 1);
        for (c, slot) in mine.iter_mut().enumerate() {
            let cm = child_min(min, half, c);
            if slot.is_empty() {
                out.empty.push(EmptyLeaf {
                    min: cm.map(|v| v as u16),
                    level: level + 1,
                });
                self.count(out, leaf_bytes(None));
            } else {
                // Move the list out so the recursion may reuse deeper buffers.
                let list = std::mem::take(slot);
                self.serial(cm, level + 1, sub, &list, deeper, out);
                *slot = list;
            }
        }
    }
}

/// The triangles of a subtree built serially, each prepared once for the overlap tests.
struct Subtree<'a> {
    /// The mesh's triangle indices, ascending.
    tris: &'a [u32],
    /// `tests[l]` is triangle `tris[l]` prepared; None past [`PREPARED_MAX`] triangles,
    /// where the lists hold the mesh's indices.
    tests: Option<&'a [TriangleTest]>,
}

impl Subtree<'_> {
    /// The mesh's index of list entry `l`.
    #[inline]
    fn global(&self, l: u32) -> u32 {
        match self.tests {
            Some(_) => self.tris[l as usize],
            None => l,
        }
    }
}

/// Above the serial subtrees, a cell with more triangles than this splits them in parallel
/// pieces of this many.
const SPLIT_PIECE: usize = 1 << 13;

/// A serial subtree prepares its triangles once up to this many (26 MiB of tests).
const PREPARED_MAX: usize = 1 << 16;

/// A box rounded outwards to `f32`: `lo <= ` the exact minimum, `hi >=` the exact maximum.
#[derive(Clone, Copy, Debug, PartialEq)]
struct OuterBox {
    lo: [f32; 3],
    hi: [f32; 3],
}

impl OuterBox {
    fn new(lo: DVec3, hi: DVec3) -> Self {
        let down = |x: f64| {
            let f = x as f32;
            if f64::from(f) > x { f.next_down() } else { f }
        };
        let up = |x: f64| {
            let f = x as f32;
            if f64::from(f) < x { f.next_up() } else { f }
        };
        Self {
            lo: lo.to_array().map(down),
            hi: hi.to_array().map(up),
        }
    }

    /// The box in `f64` (exactly the `f32` corners).
    #[inline]
    fn widen(&self) -> (DVec3, DVec3) {
        (
            DVec3::from_array(self.lo.map(f64::from)),
            DVec3::from_array(self.hi.map(f64::from)),
        )
    }
}

/// The children of a cell split at `mid` that a box `[lo, hi]` reaches (closed halves), as
/// a mask: bit `c` for child `c` (`c & 1` the high half in `x`, `c & 2` in `y`, `c & 4` in
/// `z`). A mask in a register, not a list in an array: the list was written a child at a
/// time and copied out in wider pieces, and the copy waited on the writes.
#[inline]
fn reached(lo: DVec3, hi: DVec3, mid: DVec3) -> u8 {
    // Per axis, the children on its low half and those on its high half.
    let halves = |a: usize, low: u8| -> u8 {
        (if lo[a] <= mid[a] { low } else { 0 }) | (if hi[a] >= mid[a] { !low } else { 0 })
    };
    halves(0, 0x55) & halves(1, 0x33) & halves(2, 0x0f)
}

#[inline]
fn child_min(min: [u32; 3], half: u32, c: usize) -> [u32; 3] {
    [
        min[0] + if c & 1 != 0 { half } else { 0 },
        min[1] + if c & 2 != 0 { half } else { 0 },
        min[2] + if c & 4 != 0 { half } else { 0 },
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reached_is_the_children_whose_closed_halves_the_box_meets() {
        let mid = DVec3::new(0.5, -0.25, 0.125);
        // Each axis's bounds below, at and above the split, in every combination.
        let spans = |m: f64| -> Vec<(f64, f64)> {
            let around = [m - 0.1, m, m + 0.1];
            let pairs = around.iter().flat_map(|&l| around.map(|h| (l, h)));
            pairs.filter(|&(l, h)| h >= l).collect()
        };
        let (sx, sy, sz) = (&spans(mid.x), &spans(mid.y), &spans(mid.z));
        let boxes = sx.iter().flat_map(|&x| {
            sy.iter()
                .flat_map(move |&y| sz.iter().map(move |&z| (x, y, z)))
        });
        let mut masks = std::collections::HashSet::new();
        for ((lx, hx), (ly, hy), (lz, hz)) in boxes {
            let (lo, hi) = (DVec3::new(lx, ly, lz), DVec3::new(hx, hy, hz));
            let mask = reached(lo, hi, mid);
            for c in 0..8 {
                let meets = (0..3).all(|a| {
                    if c >> a & 1 == 0 {
                        lo[a] <= mid[a]
                    } else {
                        hi[a] >= mid[a]
                    }
                });
                assert_eq!(mask >> c & 1 == 1, meets, "{lo} {hi} child {c}");
            }
            masks.insert(mask);
        }
        assert_eq!(masks.len(), 27, "every combination of halves per axis");
        // One child, two, four and all eight are among the masks.
        for n in [1, 2, 4, 8] {
            assert!(
                masks.iter().any(|m| m.count_ones() == n),
                "no box reaches {n}"
            );
        }
    }

    #[test]
    fn single_triangle_cells_are_all_at_depth() {
        let p = vec![
            DVec3::new(-0.3, -0.2, 0.01),
            DVec3::new(0.3, -0.25, 0.02),
            DVec3::new(0.0, 0.35, -0.03),
        ];
        let tree = build(&p, &[[0, 1, 2]], 4).unwrap();
        assert!(!tree.surface.is_empty());
        assert_eq!(tree.surface_offsets.len(), tree.surface.len() + 1);
        // Volume bookkeeping: leaves tile the cube exactly.
        let n = 16u64;
        let mut vol = tree.surface.len() as u64;
        for e in &tree.empty {
            let s = 1u64 << (4 - e.level);
            vol += s * s * s;
        }
        assert_eq!(vol, n * n * n);
        for c in 0..tree.surface.len() {
            assert_eq!(tree.cell_triangles(c), &[0]);
        }
    }

    /// Every surface cell and its triangle list (ascending) against brute force, at a depth
    /// where the serial subtrees split with their triangles prepared once (levels 5 and 6):
    /// random triangles of every size, some on lattice planes, edges and corners (touching
    /// counts), and a few degenerate ones.
    #[test]
    fn subtree_prepared_tests_give_the_brute_force_cells() {
        let depth = 7u8;
        let n = 1u32 << depth;
        let h = 1.0 / n as f64;
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut p = Vec::new();
        let mut t = Vec::new();
        for i in 0..160u32 {
            let size = [0.004, 0.02, 0.1, 0.5][(i % 4) as usize];
            let c = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.9;
            let mut v: Vec<DVec3> = (0..3)
                .map(|_| c + DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * size)
                .collect();
            if i % 5 == 0 {
                // Snapped to the lattice: vertices, edges or faces on cell boundaries.
                for q in &mut v {
                    *q = ((*q + DVec3::splat(0.5)) / h).round() * h - DVec3::splat(0.5);
                }
            }
            if i % 17 == 0 {
                v[2] = v[1]; // degenerate: a segment
            }
            let b = p.len() as u32;
            p.extend(
                v.iter()
                    .map(|q| q.clamp(DVec3::splat(-0.5), DVec3::splat(0.5))),
            );
            t.push([b, b + 1, b + 2]);
        }
        assert_brute_force(&p, &t, depth, 1000);
    }

    /// More triangles in one serial subtree than are prepared at once: the per-test path,
    /// the same cells as brute force. The cells above it hold more than [`SPLIT_PIECE`]
    /// triangles, so they split in parallel pieces.
    #[test]
    fn a_subtree_past_the_prepared_limit_gives_the_brute_force_cells() {
        let depth = 7u8;
        let mut seed = 99u64;
        let mut rnd = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        // All inside the level-5 cell at the cube's minimum corner (1/32 of a side).
        let n = PREPARED_MAX + 100;
        let mut p = Vec::with_capacity(3 * n);
        for _ in 0..3 * n {
            p.push(DVec3::new(rnd(), rnd(), rnd()) * (1.0 / 32.0) - DVec3::splat(0.5));
        }
        let t: Vec<[u32; 3]> = (0..n as u32)
            .map(|i| [3 * i, 3 * i + 1, 3 * i + 2])
            .collect();
        assert_brute_force(&p, &t, depth, 60);
    }

    /// The octree of `t` at `depth` has exactly the surface cells and ascending triangle
    /// lists of brute force (each triangle against every cell near its bounding box), and
    /// more than `min_cells` of them.
    fn assert_brute_force(p: &[DVec3], t: &[[u32; 3]], depth: u8, min_cells: usize) {
        let n = 1u32 << depth;
        let h = 1.0 / n as f64;
        let tree = build(p, t, depth).unwrap();
        let mut brute: std::collections::BTreeMap<[u16; 3], Vec<u32>> = Default::default();
        for (ti, tri) in t.iter().enumerate() {
            let [a, b, c] = tri.map(|v| p[v as usize]);
            let cell = |x: f64| (((x + 0.5) / h).floor() as i64).clamp(0, n as i64 - 1);
            let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
            let r = |a: usize| (cell(lo[a]) - 1).max(0)..=(cell(hi[a]) + 1).min(n as i64 - 1);
            for k in r(2) {
                for j in r(1) {
                    for i in r(0) {
                        let m = [i as u32, j as u32, k as u32];
                        if triangle_overlaps_box(a, b, c, &cell_box(m, depth, depth)) {
                            brute
                                .entry(m.map(|v| v as u16))
                                .or_default()
                                .push(ti as u32);
                        }
                    }
                }
            }
        }
        let got: std::collections::BTreeMap<[u16; 3], Vec<u32>> = (0..tree.surface.len())
            .map(|c| (tree.surface[c], tree.cell_triangles(c).to_vec()))
            .collect();
        assert_eq!(got.len(), tree.surface.len(), "a surface cell twice");
        assert!(
            got.len() > min_cells,
            "too few surface cells to test: {}",
            got.len()
        );
        assert_eq!(got, brute);
    }

    #[test]
    fn outer_boxes_contain_the_exact_boxes() {
        let xs = [
            0.0,
            -0.0,
            0.1,
            -0.1,
            0.5,
            -0.5,
            1.0 / 3.0,
            -1.0 / 3.0,
            1e-40,
            -1e-40,
            0.499_999_999_999,
            f64::from(0.3f32),
        ];
        for &x in &xs {
            let b = OuterBox::new(DVec3::splat(x), DVec3::splat(x));
            for a in 0..3 {
                assert!(f64::from(b.lo[a]) <= x && x <= f64::from(b.hi[a]), "{x}");
                // Tight: at most one f32 step away.
                assert!(b.lo[a].next_up() as f64 > x || b.lo[a] as f64 == x, "{x}");
                assert!(
                    (b.hi[a].next_down() as f64) < x || b.hi[a] as f64 == x,
                    "{x}"
                );
            }
        }
    }

    #[test]
    fn empty_mesh_is_one_empty_root() {
        let tree = build(&[], &[], 3).unwrap();
        assert!(tree.surface.is_empty());
        assert_eq!(
            tree.empty,
            vec![EmptyLeaf {
                min: [0, 0, 0],
                level: 0
            }]
        );
        assert!(build(&[], &[], 0).is_err());
        assert!(build(&[], &[], 16).is_err());
    }
}
