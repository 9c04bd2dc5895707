//! Labels every distinct leaf corner: inside (0), outside (1) or null (2), with its signed distance.
//!
//! Rules v1 (see `schemas/README.md`): a corner is null iff every leaf that touches it is
//! empty. Otherwise it is a corner of at least one surface cell, and its closest point
//! `q` is searched among the triangles of the surface cells that touch it (`local`, the
//! default) or on the whole mesh (`global`). The distance is `|p - q|`, signed by the
//! pseudo-normal of the feature `q` lies on; label 0 for a negative distance, else 1.
//!
//! Corners are found one lattice plane `z = k` at a time: every leaf with its lower or
//! upper face on the plane contributes the two edges of that face along `x`; sorting the
//! edges by row and sweeping each row groups the leaves that share a corner. Planes are
//! independent, so they run in parallel, and the rows come out ordered by `(k, j, i)`
//! whatever the thread count.

use crate::field::octree::{Octree, lattice_point};
use crate::field::solids::Solids;
use crate::geometry::bvh::ClosestBvh;
use crate::geometry::exact::on_plane;
use crate::geometry::point_triangle::exact_side;
use crate::geometry::pseudonormal::PseudoNormals;
use crate::geometry::{
    ExactDistance, Feature, certified_feature, closest_point_on_triangle, vertices,
};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Label of a corner inside the surface (negative distance).
pub const INSIDE: u8 = 0;
/// Label of a corner outside the surface (distance zero or positive).
pub const OUTSIDE: u8 = 1;
/// Label of a null corner: every leaf touching it is empty.
pub const NULL: u8 = 2;

/// Up to this many distinct triangle indices and the next cell's list, a corner's
/// candidates are deduplicated by a linear scan rather than a sort.
const SCAN_DEDUP: usize = 48;

/// Where the closest point of a signed corner is searched.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Closest {
    /// Among the triangles of the surface cells touching the corner (rules v1, as in 3PSDF).
    #[default]
    Local,
    /// On the whole mesh, through a BVH.
    Global,
}

/// The labelled corners of one shape, as columns, ordered by `(k, j, i)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Labels {
    /// Lattice coordinate along x.
    pub i: Vec<u16>,
    /// Lattice coordinate along y.
    pub j: Vec<u16>,
    /// Lattice coordinate along z.
    pub k: Vec<u16>,
    /// Depth of the finest leaf touching the corner.
    pub level: Vec<u8>,
    /// 0 inside, 1 outside, 2 null.
    pub label: Vec<u8>,
    /// Signed distance in normalised units; NaN iff null.
    pub sdf: Vec<f32>,
    /// Which of the eight finest cells sharing the corner are surface cells: bit
    /// `c = dx + 2 dy + 4 dz` is set iff the cell with minimum corner
    /// `(i - dx, j - dy, k - dz)` is one (the corner is that cell's corner `c`).
    /// Zero iff the corner is null.
    pub surface: Vec<u8>,
}

impl Labels {
    /// Empty columns with room for `n` corners each.
    pub fn with_capacity(n: usize) -> Self {
        Self {
            i: Vec::with_capacity(n),
            j: Vec::with_capacity(n),
            k: Vec::with_capacity(n),
            level: Vec::with_capacity(n),
            label: Vec::with_capacity(n),
            sdf: Vec::with_capacity(n),
            surface: Vec::with_capacity(n),
        }
    }

    /// Number of corners.
    pub fn len(&self) -> usize {
        self.label.len()
    }

    /// True when there are no corners.
    pub fn is_empty(&self) -> bool {
        self.label.is_empty()
    }

    /// Corners per label: `[inside, outside, null]`.
    pub fn counts(&self) -> [u64; 3] {
        let mut c = [0u64; 3];
        for &l in &self.label {
            c[l as usize] += 1;
        }
        c
    }

    fn append(&mut self, other: Labels) {
        self.i.extend(other.i);
        self.j.extend(other.j);
        self.k.extend(other.k);
        self.level.extend(other.level);
        self.label.extend(other.label);
        self.sdf.extend(other.sdf);
        self.surface.extend(other.surface);
    }
}

/// The surface a shape's corners are measured against.
pub struct Surface<'a> {
    /// Vertex positions in the cube.
    pub positions: &'a [DVec3],
    /// Triangles.
    pub triangles: &'a [[u32; 3]],
    /// Pseudo-normals of the mesh.
    pub normals: &'a PseudoNormals,
    /// A BVH over the triangles, required for [`Closest::Global`].
    pub bvh: Option<&'a ClosestBvh>,
    /// The closed part of each face, for exact ties that disagree in sign (label semantics
    /// 3: a closed part's inside wins). None: every tie goes to the lowest index.
    pub solids: Option<&'a Solids>,
}

/// The closest point found for a corner: signed distance and triangle.
#[derive(Clone, Copy, Debug)]
pub struct Signed {
    /// Signed distance.
    pub sdf: f64,
    /// Triangle the closest point lies on.
    pub triangle: u32,
}

impl Signed {
    /// Its label: [`INSIDE`] for a negative distance, else [`OUTSIDE`].
    #[inline]
    pub fn label(&self) -> u8 {
        if self.sdf < 0.0 { INSIDE } else { OUTSIDE }
    }
}

/// Candidates whose `f64` distances to a corner are within this many cube units
/// (`2^-40`) of the closest one are compared exactly ([`ExactDistance`]): ties and
/// near-ties go by the exact distance, then the lowest triangle index. `f64` distances
/// from Ericson's method are accurate to far better than this for triangles within the
/// cube (errors of a few units in the last place of the coordinates, about `1e-16`).
pub const TIE_WINDOW: f64 = 1.0 / (1u64 << 40) as f64;

/// The stored `f32` distance of a signed `f64` distance: rounded to nearest, except that a
/// nonzero distance never becomes zero (it keeps its sign as the smallest subnormal,
/// `±1.4e-45`), so the stored value always has the label's sign and `-0.0` is never
/// written (a distance of exactly zero is `+0.0`, outside).
#[inline]
pub fn sdf_f32(sdf: f64) -> f32 {
    let f = sdf as f32;
    if f == 0.0 && sdf != 0.0 {
        f32::from_bits(1).copysign(sdf as f32)
    } else if f == 0.0 {
        0.0
    } else {
        f
    }
}

impl Surface<'_> {
    /// Signed distance from `p` to the closest point among `candidates` (triangle
    /// indices in any order, repeats allowed). The closest triangle is the one at the
    /// smallest exact distance, ties to the lowest triangle index, so the order does not
    /// change the answer: distances are compared in `f64`, and exactly when they are
    /// within [`TIE_WINDOW`] of each other.
    pub fn signed_among(
        &self,
        p: DVec3,
        candidates: impl Iterator<Item = u32> + Clone,
    ) -> Option<Signed> {
        // The best so far in locals (not an `Option` of a tuple): they stay in registers.
        let (mut any, mut bd, mut bt) = (false, f64::INFINITY, u32::MAX);
        let (mut bq, mut bf) = (DVec3::ZERO, Feature::Face);
        let mut runner_up = f64::INFINITY;
        for t in candidates.clone() {
            let (q, d2, f) = self.closest(p, t);
            if !any {
                (any, bd, bt, bq, bf) = (true, d2, t, q, f);
            } else if bt == t {
                // The best triangle again (a repeated candidate): nothing new.
            } else if !(d2 < bd || (d2 == bd && t < bt)) {
                runner_up = runner_up.min(d2)
            } else {
                runner_up = runner_up.min(bd);
                (bd, bt, bq, bf) = (d2, t, q, f);
            }
        }
        if !any {
            return None;
        }
        let (d2, t, q, f) = (bd, bt, bq, bf);
        let reach = d2.sqrt() + TIE_WINDOW;
        let reach2 = reach * reach;
        if runner_up <= reach2 {
            // Rare (a few corners in a hundred): the candidates are measured again rather
            // than every corner keeping their distances.
            let mut members: Vec<u32> = candidates
                .filter(|&t| self.closest(p, t).1 <= reach2)
                .collect();
            members.sort_unstable();
            members.dedup();
            return Some(self.near_tie(p, &members));
        }
        Some(self.sign(p, d2, t, q, f))
    }

    #[inline(always)]
    fn closest(&self, p: DVec3, t: u32) -> (DVec3, f64, Feature) {
        let [a, b, c] = vertices(self.positions, self.triangles[t as usize]);
        closest_point_on_triangle(p, a, b, c)
    }

    /// The closest of `members` (the candidates within reach of the closest, ascending,
    /// distinct), by exact distance then lowest index; signed by the pseudo-normal of its
    /// exact feature, unless candidates at exactly its distance on closed parts decide
    /// otherwise ([`Surface::solid_tie`]).
    #[cold]
    fn near_tie(&self, p: DVec3, members: &[u32]) -> Signed {
        // The common case, a shared vertex or edge (or a coincident face): every member's
        // feature certified in f64 and the same set of points, so the same distance.
        let corners = |t: u32| vertices(self.positions, self.triangles[t as usize]);
        let certified: Vec<Option<Feature>> = members
            .iter()
            .map(|&t| {
                let [a, b, c] = corners(t);
                certified_feature(p, a, b, c)
            })
            .collect();
        if certified.iter().all(Option::is_some)
            && (1..members.len()).all(|k| {
                self.same_feature(
                    members[0],
                    certified[0].unwrap(),
                    members[k],
                    certified[k].unwrap(),
                )
            })
        {
            let (q, d2, _) = self.closest(p, members[0]);
            let won = self.sign(p, d2, members[0], q, certified[0].unwrap());
            if !self.parts_differ(members) {
                return won;
            }
            let tied: Vec<(u32, Feature)> = members
                .iter()
                .zip(&certified)
                .map(|(&t, f)| (t, f.unwrap()))
                .collect();
            return self.solid_tie(p, won, &tied);
        }
        let mut best: Option<(u32, ExactDistance)> = None;
        // The members at exactly the best's distance (the best first), ascending; kept
        // only when they may lie on different parts.
        let track = self.parts_differ(members);
        let mut tied: Vec<(u32, Feature)> = Vec::new();
        for (&t, feature) in members.iter().zip(certified) {
            let [a, b, c] = corners(t);
            let exact = match feature {
                Some(f) => ExactDistance::on_feature(p, [a, b, c], f),
                None => ExactDistance::of(p, a, b, c),
            };
            let order = match &best {
                None => std::cmp::Ordering::Less,
                // The same point set (a shared vertex or edge, a coincident face): the
                // same distance, so the lower index (already kept) wins.
                Some((bt, be)) if self.same_feature(*bt, be.feature, t, exact.feature) => {
                    std::cmp::Ordering::Equal
                }
                Some((_, be)) => exact.compare(be),
            };
            match order {
                std::cmp::Ordering::Less => {
                    if track {
                        tied.clear();
                        tied.push((t, exact.feature));
                    }
                    best = Some((t, exact));
                }
                std::cmp::Ordering::Equal if track => tied.push((t, exact.feature)),
                _ => {}
            }
        }
        let (t, exact) = best.expect("the closest candidate is within reach");
        let (q, d2, _) = self.closest(p, t);
        let won = self.sign(p, d2, t, q, exact.feature);
        if track {
            self.solid_tie(p, won, &tied)
        } else {
            won
        }
    }

    /// True when `members` (ascending) do not all lie on one part, or all on sheets: only
    /// then can [`Surface::solid_tie`] change anything. Reads no geometry.
    #[inline]
    fn parts_differ(&self, members: &[u32]) -> bool {
        self.solids.is_some_and(|solids| {
            let own = solids.part(members[0]);
            members[1..].iter().any(|&t| solids.part(t) != own)
        })
    }

    /// The tie rule of label semantics 3. `won` is the lowest-index candidate of `tied`
    /// (every candidate at exactly the closest distance, ascending, with its feature).
    /// Each closed part ([`Solids`]) among them says what its own lowest-index candidate
    /// says (coincident faces of opposite winding within one part keep the lowest-index
    /// rule). The corner is inside iff one of them says inside: the union of the solids,
    /// so a floor, wall or other open sheet loses to a cabinet standing on it, and a box
    /// on a box is inside. Otherwise a solid's outside is no evidence against a sheet:
    /// the lowest-index candidate not on a closed part decides (below a floor, under a
    /// cabinet, the floor's back is inside as everywhere else below it), and when there is
    /// none, outside. Whenever that agrees with `won`, `won` is returned unchanged.
    fn solid_tie(&self, p: DVec3, won: Signed, tied: &[(u32, Feature)]) -> Signed {
        let Some(solids) = self.solids else {
            return won;
        };
        // The common case: every candidate on the winner's part (a vertex or edge shared
        // within one mesh), or all on open sheets.
        let own = solids.part(won.triangle);
        if tied.iter().all(|&(t, _)| solids.part(t) == own) {
            return won;
        }
        let signed = |t: u32, f: Feature| {
            if t == won.triangle {
                won
            } else {
                let (q, d2, _) = self.closest(p, t);
                self.sign(p, d2, t, q, f)
            }
        };
        let mut parts: Vec<u32> = Vec::new();
        let mut sheet: Option<(u32, Feature)> = None;
        for &(t, f) in tied {
            let Some(k) = solids.part(t) else {
                sheet = sheet.or(Some((t, f)));
                continue;
            };
            if parts.contains(&k) {
                continue;
            }
            parts.push(k);
            let s = signed(t, f);
            if s.sdf < 0.0 {
                // A solid says inside: inside.
                return if won.sdf < 0.0 { won } else { s };
            }
        }
        match sheet {
            // The sheets decide.
            Some((t, f)) => {
                let s = signed(t, f);
                if (s.sdf < 0.0) == (won.sdf < 0.0) {
                    won
                } else {
                    s
                }
            }
            // Only solids, all outside; `won` is one of them.
            None => won,
        }
    }

    /// True when the closest points on feature `f` of triangle `s` and on feature `g` of
    /// triangle `t` are at the same distance from every point for which they are the
    /// closest: the same set of points (same vertex positions), or two faces in one plane.
    fn same_feature(&self, s: u32, f: Feature, t: u32, g: Feature) -> bool {
        let corners = |t: u32| vertices(self.positions, self.triangles[t as usize]);
        let (x, y) = (corners(s), corners(t));
        match (f, g) {
            (Feature::Vertex(i), Feature::Vertex(j)) => x[i as usize] == y[j as usize],
            (Feature::Edge(i), Feature::Edge(j)) => {
                let (i, j) = (i as usize, j as usize);
                let (a, b) = (x[i], x[(i + 1) % 3]);
                let (c, d) = (y[j], y[(j + 1) % 3]);
                (a == c && b == d) || (a == d && b == c)
            }
            (Feature::Face, Feature::Face) => y.iter().all(|&v| on_plane(x[0], x[1], x[2], v)),
            _ => false,
        }
    }

    #[inline]
    fn sign(&self, p: DVec3, d2: f64, t: u32, q: DVec3, f: Feature) -> Signed {
        if d2 <= TIE_WINDOW * TIE_WINDOW {
            return self.sign_near_surface(p, t);
        }
        // `p - q` before the call: kept across it, `q` went through the stack in other
        // widths than it was read back in, and the reload waited on the stores.
        let pq = p - q;
        let n = self
            .normals
            .normal(t as usize, &self.triangles[t as usize], f);
        let d = d2.sqrt();
        // Never -0.0: a distance of zero is outside.
        let sdf = if d > 0.0 && n.dot(pq) < 0.0 { -d } else { d };
        Signed { sdf, triangle: t }
    }

    /// A corner within [`TIE_WINDOW`] of triangle `t` (on it, for a corner on a lattice
    /// plane the surface lies in): `f64` cannot tell its side, so the distance, the
    /// feature and the side are taken exactly. Exactly on the surface: `+0.0`, outside.
    #[cold]
    fn sign_near_surface(&self, p: DVec3, t: u32) -> Signed {
        let tri = &self.triangles[t as usize];
        let v = vertices(self.positions, *tri);
        let exact = ExactDistance::of(p, v[0], v[1], v[2]);
        if exact.is_zero() {
            return Signed {
                sdf: 0.0,
                triangle: t,
            };
        }
        let n = self.normals.normal(t as usize, tri, exact.feature);
        let d = exact.approx();
        let inside = exact_side(p, v, exact.feature, n) == std::cmp::Ordering::Less;
        Signed {
            sdf: if inside { -d } else { d },
            triangle: t,
        }
    }

    /// Signed distance from `p` to the whole mesh (needs the BVH).
    pub fn signed_global(&self, p: DVec3) -> Option<Signed> {
        let bvh = self.bvh?;
        let (t, q, d2, f) = bvh.closest(p, self.positions, self.triangles)?;
        Some(self.sign(p, d2, t, q, f))
    }
}

/// The labelled corners of one shape as consecutive runs, one per lattice plane that has
/// corners, in `(k, j, i)` order: [`label`] concatenates them; the writer encodes them as
/// they are, so a shape's rows are never copied into one block.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Planes {
    /// Never holds an empty run ([`Planes::from_runs`] drops them).
    runs: Vec<Labels>,
}

impl Planes {
    /// Runs in row order (empty ones are dropped).
    pub fn from_runs(runs: Vec<Labels>) -> Self {
        Self {
            runs: runs.into_iter().filter(|r| !r.is_empty()).collect(),
        }
    }

    /// Takes the runs.
    pub fn into_runs(self) -> Vec<Labels> {
        self.runs
    }

    /// The runs, in row order.
    pub fn runs(&self) -> &[Labels] {
        &self.runs
    }

    /// Number of corners.
    pub fn len(&self) -> usize {
        self.runs.iter().map(Labels::len).sum()
    }

    /// True when there are no corners.
    pub fn is_empty(&self) -> bool {
        self.runs.is_empty()
    }

    /// Corners per label: `[inside, outside, null]`.
    pub fn counts(&self) -> [u64; 3] {
        let mut c = [0u64; 3];
        for r in &self.runs {
            let rc = r.counts();
            for (a, b) in c.iter_mut().zip(rc) {
                *a += b;
            }
        }
        c
    }

    /// The rows as one block of columns.
    pub fn concat(self) -> Labels {
        let mut out = Labels::with_capacity(self.len());
        for p in self.runs {
            out.append(p);
        }
        out
    }
}

impl From<Labels> for Planes {
    /// One run holding every row.
    fn from(l: Labels) -> Self {
        Self::from_runs(vec![l])
    }
}

/// Labels the corners of `tree` against `surface`, as one block of columns.
pub fn label(tree: &Octree, surface: &Surface<'_>, closest: Closest) -> Labels {
    label_planes(tree, surface, closest).concat()
}

/// Labels the corners of `tree` against `surface`, one run per lattice plane.
pub fn label_planes(tree: &Octree, surface: &Surface<'_>, closest: Closest) -> Planes {
    let index = PlaneIndex::new(tree);
    index.label(tree, surface, closest, 0..index.planes())
}

/// Bytes of one labelled row in memory (`i`, `j`, `k`, `level`, `label`, `sdf`, `surface`).
pub const ROW_BYTES: u64 = 13;
const _: () = assert!(std::mem::size_of::<Row>() == ROW_BYTES as usize);

/// Leaves per block of [`PlaneIndex`]: the range of planes is kept per this many
/// consecutive leaves.
const BLOCK: usize = 128;

/// How many leaves of an octree have a face on each lattice plane (their lower or upper
/// face): what bounds the memory of labelling a plane before it is labelled
/// ([`PlaneIndex::plane_bytes`]), so that any range of planes can be labelled on its own
/// ([`PlaneIndex::label`]). It holds one count per plane and, per block of 128
/// consecutive leaves, the lowest and highest plane the block's leaves have a face on; a
/// range's leaves are gathered when the range is labelled, from the blocks that reach it
/// only. The leaves are in depth-first order, so a block spans few planes and a range of
/// planes reads about its own leaves, not the whole tree (about 1/32 byte per leaf).
#[derive(Clone, Debug, Default)]
pub struct PlaneIndex {
    /// Leaves with a face on the planes before `z`: `start[z + 1] - start[z]` on plane `z`.
    start: Vec<u64>,
    /// `[lowest, highest]` plane of the faces of leaves `BLOCK b..BLOCK (b + 1)`.
    blocks: Vec<[u16; 2]>,
}

impl PlaneIndex {
    /// Counts the leaves of `tree` on each plane, blocks of leaves in parallel: each
    /// thread counts into its own histogram, and the histograms are summed.
    pub fn new(tree: &Octree) -> Self {
        let planes = tree.resolution() as usize + 1;
        let n_leaves = tree.surface.len() + tree.empty.len();
        let n_blocks = n_leaves.div_ceil(BLOCK);
        let (blocks, counts) = (0..n_blocks)
            .into_par_iter()
            // Enough blocks per job that the histograms stay few (each is one per plane).
            .with_min_len(256)
            .fold(
                || (Vec::new(), vec![0u64; planes]),
                |(mut blocks, mut counts): (Vec<[u16; 2]>, Vec<u64>), b| {
                    let mut reach = [u16::MAX, 0];
                    for l in leaves_of_block(b, n_leaves) {
                        let (lower, upper) = faces(tree, l);
                        counts[lower] += 1;
                        counts[upper] += 1;
                        reach = [reach[0].min(lower as u16), reach[1].max(upper as u16)];
                    }
                    blocks.push(reach);
                    (blocks, counts)
                },
            )
            .reduce(
                || (Vec::new(), vec![0u64; planes]),
                |(mut blocks, mut counts), (more, other)| {
                    // Rayon reduces neighbours in order: `more` follows `blocks`.
                    blocks.extend(more);
                    counts.iter_mut().zip(other).for_each(|(a, b)| *a += b);
                    (blocks, counts)
                },
            );
        let mut start = Vec::with_capacity(planes + 1);
        start.push(0u64);
        for c in counts {
            start.push(start.last().expect("pushed above") + c);
        }
        Self { start, blocks }
    }

    /// Number of lattice planes, `2^D + 1`.
    pub fn planes(&self) -> u32 {
        (self.start.len() - 1) as u32
    }

    /// Leaves with a face on plane `z`.
    pub fn leaves(&self, z: u32) -> usize {
        (self.start[z as usize + 1] - self.start[z as usize]) as usize
    }

    /// An upper bound on the rows of plane `z`: the corners of its leaves' faces on it,
    /// four per leaf (shared corners make the true count smaller, about one per leaf where
    /// the leaves are surface cells).
    pub fn rows_bound(&self, z: u32) -> u64 {
        4 * self.leaves(z) as u64
    }

    /// An upper bound on the bytes labelling plane `z` holds at its peak: its leaves' ids,
    /// its sort keys and their radix scratch (two `u64` for each of a leaf's two edges,
    /// counted twice over) and its rows, which are held twice while they are copied out at
    /// their exact size: [`PlaneIndex::rows_bound`] counts four a leaf, and a plane has
    /// about two a leaf at most (a corner is a corner of two faces or more, but along the
    /// cube's sides).
    pub fn plane_bytes(&self, z: u32) -> u64 {
        (4 + 16 * 4) * self.leaves(z) as u64 + ROW_BYTES * self.rows_bound(z)
    }

    /// Bytes of the index itself.
    pub fn bytes(&self) -> u64 {
        8 * self.start.capacity() as u64 + 4 * self.blocks.capacity() as u64
    }

    /// Labels the planes `range` of `tree` (this index's tree) against `surface`, one run
    /// per plane with corners, in parallel; the runs are those [`label_planes`] gives for
    /// these planes.
    pub fn label(
        &self,
        tree: &Octree,
        surface: &Surface<'_>,
        closest: Closest,
        range: std::ops::Range<u32>,
    ) -> Planes {
        let (lo, hi) = (range.start as usize, range.end as usize);
        let offsets: Vec<usize> = self.start[lo..=hi]
            .iter()
            .map(|&s| (s - self.start[lo]) as usize)
            .collect();
        let bucket = self.bucket(tree, lo..hi, &offsets);
        let n_surface = tree.surface.len();
        let leaf = |l: u32| leaf_of(tree, l);
        let runs: Vec<Labels> = range
            .into_par_iter()
            // Jobs of at most PLANES_PER_JOB planes, so that the last one to end does not
            // keep the other threads waiting long.
            .with_max_len(PLANES_PER_JOB)
            // The buffers are kept from plane to plane (each job has its own): allocated
            // anew, every plane's pages were faulted in again.
            .map_init(PlaneBuffers::default, |buffers, z| {
                let i = z as usize - lo;
                let leaves = &bucket[offsets[i]..offsets[i + 1]];
                plane(z, leaves, &leaf, n_surface, tree, surface, closest, buffers)
            })
            .collect();
        Planes::from_runs(runs)
    }
}

impl PlaneIndex {
    /// The leaves with a face on the planes `range`, by plane, each plane's in ascending
    /// leaf order: `offsets[z - lo]..offsets[z - lo + 1]` hold plane `z`'s. Only the blocks
    /// with a face in the range are read, in chunks in parallel: each chunk counts its
    /// leaves per plane, the counts give every chunk its own place in each plane, then the
    /// chunks fill their places (a stable counting sort, so the order is that of one pass).
    fn bucket(&self, tree: &Octree, range: std::ops::Range<usize>, offsets: &[usize]) -> Vec<u32> {
        let blocks = self.blocks.len();
        let chunk = blocks.div_ceil(4 * rayon::current_num_threads()).max(64);
        self.bucket_in_chunks(tree, range, offsets, chunk)
    }

    /// [`PlaneIndex::bucket`], the reached blocks taken `chunk` at a time.
    fn bucket_in_chunks(
        &self,
        tree: &Octree,
        range: std::ops::Range<usize>,
        offsets: &[usize],
        chunk: usize,
    ) -> Vec<u32> {
        use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
        let (lo, hi) = (range.start, range.end);
        let reached: Vec<usize> = (0..self.blocks.len())
            .filter(|&b| {
                let [a, z] = self.blocks[b];
                hi > lo && (a as usize) < hi && (z as usize) >= lo
            })
            .collect();
        let counts: Vec<Vec<u32>> = reached
            .par_chunks(chunk)
            .map(|c| {
                let mut count = vec![0u32; hi - lo];
                faces_in(tree, c, lo..hi, |z, _| count[z] += 1);
                count
            })
            .collect();
        // Each chunk's first place in every plane: the plane's start and the counts of the
        // chunks before it.
        let mut cursors = Vec::with_capacity(counts.len());
        let mut next: Vec<usize> = offsets[..hi - lo].to_vec();
        for count in &counts {
            cursors.push(next.clone());
            next.iter_mut()
                .zip(count)
                .for_each(|(n, &c)| *n += c as usize);
        }
        debug_assert!(next.iter().zip(&offsets[1..]).all(|(a, b)| a == b));
        let filled: Vec<AtomicU32> = (0..offsets[hi - lo]).map(|_| AtomicU32::new(0)).collect();
        reached
            .par_chunks(chunk)
            .zip(cursors)
            .for_each(|(c, mut cursor)| {
                faces_in(tree, c, lo..hi, |z, l| {
                    filled[cursor[z]].store(l, Relaxed);
                    cursor[z] += 1;
                });
            });
        filled.into_iter().map(AtomicU32::into_inner).collect()
    }
}

/// Calls `each(z - lo, l)` for every face on a plane `z` of `range` of every leaf `l` of
/// `blocks`, in order.
#[inline]
fn faces_in(
    tree: &Octree,
    blocks: &[usize],
    range: std::ops::Range<usize>,
    mut each: impl FnMut(usize, u32),
) {
    let n_leaves = tree.surface.len() + tree.empty.len();
    for &b in blocks {
        for l in leaves_of_block(b, n_leaves) {
            let (lower, upper) = faces(tree, l);
            for z in [lower, upper] {
                if range.contains(&z) {
                    each(z - range.start, l);
                }
            }
        }
    }
}

/// The leaves of block `b` (of [`BLOCK`]) among `n_leaves`.
#[inline]
fn leaves_of_block(b: usize, n_leaves: usize) -> std::ops::Range<u32> {
    (b * BLOCK) as u32..((b + 1) * BLOCK).min(n_leaves) as u32
}

/// The planes of leaf `l`'s lower and upper faces.
#[inline]
fn faces(tree: &Octree, l: u32) -> (usize, usize) {
    let (m, s, _) = leaf_of(tree, l);
    (m[2] as usize, m[2] as usize + s as usize)
}

/// Everything labelling one shape's corners needs, owned: the octree, its [`PlaneIndex`] and
/// the surface, so that the planes can be labelled later, a range at a time (the writer
/// labels a shape too big to hold whole this way, encoding each range before the next).
pub struct PlaneLabeller {
    /// The shape's octree.
    pub tree: Octree,
    /// Its leaves by plane.
    pub index: PlaneIndex,
    positions: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    normals: PseudoNormals,
    bvh: Option<ClosestBvh>,
    solids: Solids,
    closest: Closest,
}

impl std::fmt::Debug for PlaneLabeller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PlaneLabeller")
            .field("depth", &self.tree.depth)
            .field("surface_cells", &self.tree.surface.len())
            .field("triangles", &self.triangles.len())
            .finish()
    }
}

impl PlaneLabeller {
    /// A labeller of `tree`'s corners against the mesh (`bvh` is needed for
    /// [`Closest::Global`]; `solids` decides exact ties, see [`Surface::solids`]).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        tree: Octree,
        index: PlaneIndex,
        positions: Vec<DVec3>,
        triangles: Vec<[u32; 3]>,
        normals: PseudoNormals,
        bvh: Option<ClosestBvh>,
        solids: Solids,
        closest: Closest,
    ) -> Self {
        Self {
            tree,
            index,
            positions,
            triangles,
            normals,
            bvh,
            solids,
            closest,
        }
    }

    /// The runs of the planes `range`, as [`label_planes`] gives them.
    pub fn label(&self, range: std::ops::Range<u32>) -> Planes {
        let surface = Surface {
            positions: &self.positions,
            triangles: &self.triangles,
            normals: &self.normals,
            bvh: self.bvh.as_ref(),
            solids: Some(&self.solids),
        };
        self.index.label(&self.tree, &surface, self.closest, range)
    }
}

/// Leaf `l` of `tree`: its minimum corner, side in finest cells and level (leaf
/// `l < surface.len()` is surface cell `l`; otherwise empty leaf `l - surface.len()`).
#[inline]
fn leaf_of(tree: &Octree, l: u32) -> ([u16; 3], u32, u8) {
    let l = l as usize;
    let n_surface = tree.surface.len();
    if l < n_surface {
        (tree.surface[l], 1, tree.depth)
    } else {
        let e = tree.empty[l - n_surface];
        (e.min, 1u32 << (tree.depth - e.level), e.level)
    }
}

/// Sorts plane keys `(y << 16 | x) << 32 | leaf` by lattice point `(y, x)` (the left end
/// of a leaf's edge), keeping leaves ascending within a point, the order `sort_unstable`
/// on the whole key gives: the keys arrive in ascending leaf order, so a stable LSD radix
/// sort on the point part alone suffices.
/// Passes of 11 bits, their histograms counted in one read of the keys: up to depth 10
/// (coordinates below `2^11`) one pass on `x` and one on `y`, read straight from the key;
/// deeper, over the `2 (D + 1)` significant bits of the compacted corner `y << (D + 1) | x`.
fn sort_by_corner(keys: &mut Vec<u64>, scratch: &mut Vec<u64>, depth: u8) {
    debug_assert!(keys.windows(2).all(|w| (w[0] as u32) <= (w[1] as u32)));
    if keys.len() < 256 {
        keys.sort_unstable();
        return;
    }
    let bits = depth as u32 + 1;
    if bits <= DIGIT {
        radix(keys, scratch, 2, |k, p| {
            ((k >> (32 + 16 * p)) & DIGIT_MASK) as usize
        });
        return;
    }
    // Compact corner: y << bits | x, then radix over it (at most three 11-bit digits).
    let corner = |k: u64| -> u64 {
        let c = k >> 32;
        ((c >> 16) << bits) | (c & 0xffff)
    };
    let passes = (2 * bits).div_ceil(DIGIT) as usize;
    radix(keys, scratch, passes, |k, p| {
        ((corner(k) >> (p * DIGIT)) & DIGIT_MASK) as usize
    });
}

/// Bits of a radix digit.
const DIGIT: u32 = 11;
const DIGIT_MASK: u64 = (1 << DIGIT) - 1;

/// A stable LSD radix sort of `keys` on `passes` (at most three) digits, `digit(k, p)`
/// the digit of pass `p`, least significant first; every pass's histogram in one read.
#[inline(always)]
fn radix(
    keys: &mut Vec<u64>,
    scratch: &mut Vec<u64>,
    passes: usize,
    digit: impl Fn(u64, u32) -> usize,
) {
    let mut count = [[0u32; 1 << DIGIT]; 3];
    for &k in keys.iter() {
        for (p, hist) in count.iter_mut().enumerate().take(passes) {
            hist[digit(k, p as u32)] += 1;
        }
    }
    // Every slot is written by each pass before it is read: only new slots are zeroed.
    scratch.resize(keys.len(), 0);
    for (p, hist) in count.iter_mut().enumerate().take(passes) {
        let mut sum = 0;
        for c in hist.iter_mut() {
            let n = *c;
            *c = sum;
            sum += n;
        }
        // Slices, so that the vectors' pointers are not read again at every key.
        let (from, to) = (keys.as_slice(), scratch.as_mut_slice());
        // Two keys at a time: neighbours often share a digit (a face's two edges share
        // their `x`), and one increment of two breaks the chain of a bucket's
        // load-add-store through memory that the second key would wait on.
        let mut pairs = from.chunks_exact(2);
        for pair in &mut pairs {
            let (k0, k1) = (pair[0], pair[1]);
            let (d0, d1) = (digit(k0, p as u32), digit(k1, p as u32));
            if d0 == d1 {
                let at = hist[d0] as usize;
                to[at] = k0;
                to[at + 1] = k1;
                hist[d0] += 2;
            } else {
                to[hist[d0] as usize] = k0;
                hist[d0] += 1;
                to[hist[d1] as usize] = k1;
                hist[d1] += 1;
            }
        }
        for &k in pairs.remainder() {
            let d = digit(k, p as u32);
            to[hist[d] as usize] = k;
            hist[d] += 1;
        }
        std::mem::swap(keys, scratch);
    }
}

/// The most planes one parallel job of [`PlaneIndex::label`] labels: on truck x2 at depth
/// 10 (1,025 planes), 16 made the labelling on 2 threads 4-7 % faster (the last job ends
/// sooner after the others) and kept it the same on one (docs/PERFORMANCE.md).
const PLANES_PER_JOB: usize = 16;

/// The buffers for labelling a plane, kept from plane to plane by each job of planes: the
/// sort keys, their radix scratch, the corners waiting in a row, a corner's surface cells
/// and their triangles, and the plane's rows before they are copied out at their exact
/// size.
#[derive(Default)]
struct PlaneBuffers {
    keys: Vec<u64>,
    scratch: Vec<u64>,
    waiting: Vec<Waiting>,
    cells: Vec<u32>,
    tris: Vec<u32>,
    rows: Vec<Row>,
}

/// One labelled corner, as [`plane`] gathers it: one push a corner instead of one a
/// column (seven length checks), the columns made at the end. Packed: [`ROW_BYTES`]
/// bytes, as in the columns.
#[derive(Clone, Copy)]
#[repr(C, packed)]
struct Row {
    i: u16,
    j: u16,
    k: u16,
    level: u8,
    label: u8,
    surface: u8,
    sdf: f32,
}

/// The columns of `rows`, each at its exact size.
fn columns(rows: &[Row]) -> Labels {
    Labels {
        i: rows.iter().map(|r| r.i).collect(),
        j: rows.iter().map(|r| r.j).collect(),
        k: rows.iter().map(|r| r.k).collect(),
        level: rows.iter().map(|r| r.level).collect(),
        label: rows.iter().map(|r| r.label).collect(),
        sdf: rows.iter().map(|r| r.sdf).collect(),
        surface: rows.iter().map(|r| r.surface).collect(),
    }
}

/// A leaf waiting in a row for the corner at `x`, the right end of its edge.
#[derive(Clone, Copy)]
struct Waiting {
    x: u32,
    leaf: u32,
    level: u8,
    /// For a surface cell, its bit in the mask of the corner at `x`
    /// ([`Labels::surface`]).
    bit: u8,
}

/// Labels the corners of plane `z`, whose leaves (with their lower or upper face on it)
/// are `leaves`, in `(y, x)` order.
///
/// Every face has two edges along `x`, at `y` and `y + s`; each edge holds two corners, at
/// `x` and `x + s`. The edges are sorted by `(row, x)`, then each row is swept along `x`:
/// an edge gives its leaf to the corner at its `x` and leaves it waiting for the corner at
/// `x + s`. The faces of the leaves above the plane tile it, and so do those below; the
/// edges of one tiling on one row do not overlap, so at most one per tiling and side waits
/// past the sweep's `x`. A corner's leaves are every leaf it is a face corner of; their
/// order does not matter (a corner's level and mask are a maximum and a union, and
/// [`Surface::signed_among`] does not depend on the order of its candidates).
#[allow(clippy::too_many_arguments)]
fn plane(
    z: u32,
    leaves: &[u32],
    leaf: &impl Fn(u32) -> ([u16; 3], u32, u8),
    n_surface: usize,
    tree: &Octree,
    surface: &Surface<'_>,
    closest: Closest,
    buffers: &mut PlaneBuffers,
) -> Labels {
    let PlaneBuffers {
        keys,
        scratch,
        waiting,
        cells,
        tris,
        rows: out,
    } = buffers;
    // (row << 16 | x) << 32 | leaf, for the lower and upper edge of every face.
    keys.clear();
    keys.reserve(leaves.len() * 2);
    keys.extend(leaves.iter().flat_map(|&l| {
        let (m, s, _) = leaf(l);
        let (x, y, s, l) = (m[0] as u64, m[1] as u64, s as u64, l as u64);
        [((y << 16 | x) << 32) | l, (((y + s) << 16 | x) << 32) | l]
    }));
    sort_by_corner(keys, scratch, tree.depth);
    // The rows are not counted before the sweep, so they are gathered in this thread's
    // buffer and copied out at their exact size: reserved at a guess and shrunk in place,
    // the columns left their tails in the allocator's heap (+4 % peak RSS at depth 10).
    out.clear();
    let row_of = |k: u64| (k >> 48) as u16;
    let mut g = 0;
    while g < keys.len() {
        let y = row_of(keys[g]);
        let e = g + keys[g..].iter().take_while(|&&k| row_of(k) == y).count();
        waiting.clear();
        let mut row = RowSweep {
            edges: &keys[g..e],
            waiting,
            cells,
            leaf,
            n_surface,
            depth: tree.depth,
            y,
            z: z as u16,
            mask: 0,
        };
        while let Some((x, level)) = row.next_corner() {
            let at = [x as u16, y, z as u16];
            corner(
                at, level, row.mask, row.cells, tree, surface, closest, tris, out,
            );
        }
        g = e;
    }
    columns(out)
}

/// The `x` of a plane key (the left end of its edge).
#[inline]
fn x_of(key: u64) -> u32 {
    ((key >> 32) & 0xffff) as u32
}

/// One row of a plane's edges (sorted by `x`), swept along `x`; `waiting` is descending
/// by `x`, the nearest at the end.
struct RowSweep<'a, F> {
    edges: &'a [u64],
    waiting: &'a mut Vec<Waiting>,
    cells: &'a mut Vec<u32>,
    leaf: &'a F,
    n_surface: usize,
    depth: u8,
    /// The row's `y` and the plane's `z`.
    y: u16,
    z: u16,
    /// The surface mask of the current corner.
    mask: u8,
}

impl<F: Fn(u32) -> ([u16; 3], u32, u8)> RowSweep<'_, F> {
    /// The next corner of the row: its `x` and level, its surface cells left in `cells`
    /// and their mask in `mask`.
    #[inline]
    fn next_corner(&mut self) -> Option<(u32, u8)> {
        let x = match (self.waiting.last(), self.edges.first()) {
            (Some(w), Some(&k)) => w.x.min(x_of(k)),
            (Some(w), None) => w.x,
            (None, Some(&k)) => x_of(k),
            (None, None) => return None,
        };
        self.cells.clear();
        self.mask = 0;
        let mut level = 0u8;
        while let Some(w) = self.waiting.last().copied().filter(|w| w.x == x) {
            self.waiting.pop();
            if (w.leaf as usize) < self.n_surface {
                self.cells.push(w.leaf);
                self.mask |= 1 << w.bit;
            } else {
                level = level.max(w.level);
            }
        }
        while let Some(&k) = self.edges.first().filter(|&&k| x_of(k) == x) {
            self.edges = &self.edges[1..];
            let l = (k & 0xffff_ffff) as u32;
            let (m, s, lv) = (self.leaf)(l);
            // A surface cell is corner `dx + 2 dy + 4 dz` of the corner: here its edge's
            // left end (`dx = 0`), waiting, its right end.
            let mut bit = 0;
            if (l as usize) < self.n_surface {
                bit = ((self.y != m[1]) as u8) << 1 | ((self.z != m[2]) as u8) << 2;
                self.cells.push(l);
                self.mask |= 1 << bit;
            } else {
                level = level.max(lv);
            }
            let w = Waiting {
                x: x + s,
                leaf: l,
                level: lv,
                bit: bit | 1,
            };
            // After the last that waits further and those that wait as far (the list
            // holds a few; a corner's order of leaves does not matter, and a surface
            // cell, the usual leaf, goes to the end without a move): shifted by hand, as
            // `insert` calls `memmove` for a move of a few entries.
            self.waiting.push(w);
            let mut at = self.waiting.len() - 1;
            while at > 0 && self.waiting[at - 1].x < w.x {
                self.waiting[at] = self.waiting[at - 1];
                at -= 1;
            }
            self.waiting[at] = w;
        }
        if !self.cells.is_empty() {
            level = self.depth;
        }
        Some((x, level))
    }
}

/// Appends the row of corner `at` (`[x, y, z]`), of level `level`, a face corner of the
/// surface cells `cells` (none: a null corner) whose mask is `mask` ([`Labels::surface`]).
#[allow(clippy::too_many_arguments)]
#[inline]
fn corner(
    at: [u16; 3],
    level: u8,
    mask: u8,
    cells: &[u32],
    tree: &Octree,
    surface: &Surface<'_>,
    closest: Closest,
    tris: &mut Vec<u32>,
    out: &mut Vec<Row>,
) {
    let [x, y, z] = at;
    let (label, sdf) = if cells.is_empty() {
        (NULL, f32::NAN)
    } else {
        let p = lattice_point(x as u32, y as u32, z as u32, tree.depth);
        let signed = signed_at(tree, surface, closest, cells, p, tris)
            .expect("a surface cell has at least one triangle");
        (signed.label(), sdf_f32(signed.sdf))
    };
    out.push(Row {
        i: x,
        j: y,
        k: z,
        level,
        label,
        surface: mask,
        sdf,
    });
}

/// The signed distance of a point `p` by rules v1, given the surface cells `cells` of
/// `tree` that touch it (their closed boxes contain `p`): the closest point among their
/// triangles (`local`) or on the whole mesh (`global`), signed by its pseudo-normal. The
/// corners here and any other query point (`field::query`) share this one function.
/// `tris` is scratch space. None when `cells` hold no triangle.
pub fn signed_at(
    tree: &Octree,
    surface: &Surface<'_>,
    closest: Closest,
    cells: &[u32],
    p: DVec3,
    tris: &mut Vec<u32>,
) -> Option<Signed> {
    match closest {
        Closest::Local => {
            // The cells around a corner mostly share their triangles: each is
            // measured once. Short lists are deduplicated by a scan, long ones sorted
            // (the order of the candidates does not change the answer).
            // A cell's own list is ascending and distinct: the first needs no scan.
            // `seen` has bit `t % 64` of every triangle kept: a triangle whose bit is
            // clear is new without a scan.
            tris.clear();
            let (&first, rest) = cells.split_first()?;
            let first = tree.cell_triangles(first as usize);
            tris.extend_from_slice(first);
            let mut seen = first.iter().fold(0u64, |m, &t| m | 1 << (t % 64));
            for (n, &c) in rest.iter().enumerate() {
                let list = tree.cell_triangles(c as usize);
                if tris.len() + list.len() > SCAN_DEDUP {
                    // Too many to scan: the rest gathered whole, then sorted.
                    for &c in &rest[n..] {
                        tris.extend_from_slice(tree.cell_triangles(c as usize));
                    }
                    tris.sort_unstable();
                    tris.dedup();
                    break;
                }
                for &t in list {
                    let bit = 1u64 << (t % 64);
                    if seen & bit == 0 || !tris.contains(&t) {
                        tris.push(t);
                        seen |= bit;
                    }
                }
            }
            surface.signed_among(p, tris.iter().copied())
        }
        Closest::Global => surface.signed_global(p),
    }
}

#[cfg(test)]
mod sort_tests {
    #[test]
    fn radix_matches_a_full_sort() {
        let mut seed = 7u64;
        // One scratch for every sort, longer than the keys and full of stale values, as the
        // planes reuse it.
        let mut scratch = vec![u64::MAX; 20_000];
        for depth in [3u8, 8, 10, 15] {
            let max = 1u64 << depth;
            let mut keys = Vec::new();
            // A leaf's keys in pairs that share `x` (a face's two edges) or both digits, and
            // one more key, so that the count is odd: every path of the two-at-a-time scatter.
            for leaf in 0..3000u64 {
                for _ in 0..2 {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
                    let x = (seed >> 20) % (max + 1);
                    let y = (seed >> 40) % (max + 1);
                    let y2 = if seed & 1 == 0 {
                        y
                    } else {
                        (seed >> 8) % (max + 1)
                    };
                    keys.push(((y << 16 | x) << 32) | leaf);
                    keys.push(((y2 << 16 | x) << 32) | leaf);
                }
            }
            keys.push(((max << 16 | max) << 32) | 3000);
            let mut want = keys.clone();
            want.sort_unstable();
            super::sort_by_corner(&mut keys, &mut scratch, depth);
            assert_eq!(keys, want, "depth {depth}");
        }
    }
}

#[cfg(test)]
mod plane_index_tests {
    use super::*;

    /// A closed tetrahedron at depth 6: thousands of surface cells and empty leaves of
    /// every size, so the index holds many blocks.
    fn tetrahedron() -> (Vec<DVec3>, Vec<[u32; 3]>, Octree) {
        tetrahedron_at(6)
    }

    fn tetrahedron_at(depth: u8) -> (Vec<DVec3>, Vec<[u32; 3]>, Octree) {
        let p = vec![
            DVec3::new(-0.41, -0.37, -0.33),
            DVec3::new(0.43, -0.31, -0.29),
            DVec3::new(-0.05, 0.45, -0.21),
            DVec3::new(0.02, 0.03, 0.47),
        ];
        let t = vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]];
        let tree = crate::field::octree::build(&p, &t, depth).unwrap();
        (p, t, tree)
    }

    /// The surface of a mesh, for local closest points.
    fn without_bvh<'a>(
        p: &'a [DVec3],
        t: &'a [[u32; 3]],
        normals: &'a PseudoNormals,
    ) -> Surface<'a> {
        Surface {
            positions: p,
            triangles: t,
            normals,
            bvh: None,
            solids: None,
        }
    }

    /// The index one pass over the leaves gives (the code before the parallel count).
    fn serial_index(tree: &Octree) -> PlaneIndex {
        let n_leaves = tree.surface.len() + tree.empty.len();
        let mut start = vec![0u64; tree.resolution() as usize + 2];
        let mut blocks = Vec::new();
        for b in (0..n_leaves).step_by(BLOCK) {
            let mut reach = [u16::MAX, 0];
            for l in b as u32..(b + BLOCK).min(n_leaves) as u32 {
                let (lower, upper) = faces(tree, l);
                start[lower + 1] += 1;
                start[upper + 1] += 1;
                reach = [reach[0].min(lower as u16), reach[1].max(upper as u16)];
            }
            blocks.push(reach);
        }
        for z in 1..start.len() {
            start[z] += start[z - 1];
        }
        PlaneIndex { start, blocks }
    }

    /// The leaves of planes `lo..hi` by plane, in one pass in leaf order.
    fn serial_bucket(tree: &Octree, lo: usize, hi: usize) -> Vec<Vec<u32>> {
        let mut by_plane = vec![Vec::new(); hi - lo];
        for l in 0..(tree.surface.len() + tree.empty.len()) as u32 {
            let (lower, upper) = faces(tree, l);
            for z in [lower, upper] {
                if (lo..hi).contains(&z) {
                    by_plane[z - lo].push(l);
                }
            }
        }
        by_plane
    }

    #[test]
    fn the_parallel_index_and_buckets_are_those_of_one_pass() {
        let (_, _, tree) = tetrahedron_at(8);
        let want = serial_index(&tree);
        assert!(want.blocks.len() > 64 * 8, "{} blocks", want.blocks.len());
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let got = pool.install(|| PlaneIndex::new(&tree));
            assert_eq!((&got.start, &got.blocks), (&want.start, &want.blocks));
        }
        let n = want.planes() as usize;
        for (lo, hi) in [(0, n), (3, 17), (n / 2, n / 2 + 1), (n - 1, n), (9, 9)] {
            let by_plane = serial_bucket(&tree, lo, hi);
            let offsets: Vec<usize> = want.start[lo..=hi]
                .iter()
                .map(|&s| (s - want.start[lo]) as usize)
                .collect();
            for chunk in [1, 5, 64, usize::MAX / 2] {
                let got = want.bucket_in_chunks(&tree, lo..hi, &offsets, chunk);
                for z in 0..hi - lo {
                    assert_eq!(
                        got[offsets[z]..offsets[z + 1]],
                        by_plane[z][..],
                        "plane {} of {lo}..{hi}, chunks of {chunk}",
                        lo + z
                    );
                }
            }
        }
    }

    /// Every leaf's eight corners, each with the leaves it is a corner of: the rows must be
    /// these corners in `(k, j, i)` order, each with the finest level among its leaves, the
    /// mask of its surface cells, null iff it has none, else the distance from those cells.
    #[test]
    fn the_rows_are_the_corners_of_the_leaves_each_with_its_leaves() {
        use std::collections::BTreeMap;
        for (depth, p, t) in [
            {
                let (p, t, _) = tetrahedron_at(6);
                (6, p, t)
            },
            {
                // A thin sliver off the axes: leaves of every size meet at odd corners.
                let p = vec![
                    DVec3::new(-0.43, -0.02, 0.11),
                    DVec3::new(0.39, 0.07, -0.13),
                    DVec3::new(0.05, 0.41, 0.29),
                ];
                (7, p, vec![[0, 1, 2]])
            },
        ] {
            let tree = crate::field::octree::build(&p, &t, depth).unwrap();
            let normals = PseudoNormals::compute(&p, &t);
            let surface = without_bvh(&p, &t, &normals);
            // (k, j, i) -> the leaves it is a corner of.
            let mut want: BTreeMap<[u16; 3], Vec<u32>> = BTreeMap::new();
            for l in 0..(tree.surface.len() + tree.empty.len()) as u32 {
                let (m, s, _) = leaf_of(&tree, l);
                for d in 0..8u32 {
                    let c = [0, 1, 2].map(|a| m[a] + (((d >> a) & 1) * s) as u16);
                    want.entry([c[2], c[1], c[0]]).or_default().push(l);
                }
            }
            let got = label_planes(&tree, &surface, Closest::Local).concat();
            assert_eq!(got.len(), want.len(), "depth {depth}: rows");
            let n_surface = tree.surface.len();
            let mut tris = Vec::new();
            for (r, ([k, j, i], leaves)) in want.iter().enumerate() {
                let at = format!("depth {depth}, corner {:?}", [i, j, k]);
                assert_eq!([got.i[r], got.j[r], got.k[r]], [*i, *j, *k], "{at}");
                let level = leaves.iter().map(|&l| leaf_of(&tree, l).2).max().unwrap();
                assert_eq!(got.level[r], level, "{at}: level");
                let cells: Vec<u32> = leaves
                    .iter()
                    .copied()
                    .filter(|&l| (l as usize) < n_surface)
                    .collect();
                let mask = cells.iter().fold(0u8, |m, &c| {
                    let o = tree.surface[c as usize];
                    m | 1 << ((i - o[0]) | (j - o[1]) << 1 | (k - o[2]) << 2)
                });
                assert_eq!(got.surface[r], mask, "{at}: surface mask");
                if cells.is_empty() {
                    assert_eq!(got.label[r], NULL, "{at}");
                    assert!(got.sdf[r].is_nan(), "{at}");
                    continue;
                }
                let q = lattice_point(*i as u32, *j as u32, *k as u32, depth);
                let s = signed_at(&tree, &surface, Closest::Local, &cells, q, &mut tris).unwrap();
                assert_eq!(got.label[r], s.label(), "{at}: label");
                assert_eq!(got.sdf[r].to_bits(), sdf_f32(s.sdf).to_bits(), "{at}: sdf");
            }
        }
    }

    /// Equal runs, the distances compared by their bits (NaN for null corners).
    fn same_rows(a: &Planes, b: &Planes) -> bool {
        let bits = |l: &Labels| l.sdf.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        a.runs.len() == b.runs.len()
            && a.runs.iter().zip(&b.runs).all(|(x, y)| {
                (&x.i, &x.j, &x.k, &x.level, &x.label, &x.surface)
                    == (&y.i, &y.j, &y.k, &y.level, &y.label, &y.surface)
                    && bits(x) == bits(y)
            })
    }

    #[test]
    fn any_split_of_the_planes_gives_the_runs_of_the_whole() {
        let (p, t, tree) = tetrahedron();
        let normals = PseudoNormals::compute(&p, &t);
        let surface = without_bvh(&p, &t, &normals);
        let index = PlaneIndex::new(&tree);
        let n = index.planes();
        assert_eq!(n, 65);
        let leaves = tree.surface.len() + tree.empty.len();
        assert!(leaves > 8 * BLOCK, "{leaves} leaves");
        let whole = index.label(&tree, &surface, Closest::Local, 0..n);
        assert!(whole.len() > 1000, "{} rows", whole.len());
        for step in [1, 2, 7, 16, 64] {
            let mut runs = Vec::new();
            for z in (0..n).step_by(step) {
                let range = z..(z + step as u32).min(n);
                runs.extend(
                    index
                        .label(&tree, &surface, Closest::Local, range)
                        .into_runs(),
                );
                assert!(
                    index
                        .label(&tree, &surface, Closest::Local, z..z)
                        .is_empty()
                );
            }
            assert!(
                same_rows(&Planes::from_runs(runs), &whole),
                "ranges of {step} planes differ from the whole"
            );
        }
    }

    #[test]
    fn a_range_reads_only_the_blocks_that_reach_it() {
        let (_, _, tree) = tetrahedron();
        let index = PlaneIndex::new(&tree);
        // Every leaf's faces lie within its block's planes.
        for (b, &[lo, hi]) in index.blocks.iter().enumerate() {
            let last = (BLOCK * (b + 1)).min(tree.surface.len() + tree.empty.len());
            for l in BLOCK * b..last {
                let (m, s, _) = leaf_of(&tree, l as u32);
                assert!(
                    lo <= m[2] && m[2] as u32 + s <= hi as u32,
                    "leaf {l} block {b}"
                );
            }
        }
        // Depth-first order keeps blocks thin: labelling one plane at a time reads a
        // small part of the leaves per plane, not all of them.
        let reads: usize = (0..index.planes() as u16)
            .map(|z| {
                index
                    .blocks
                    .iter()
                    .filter(|&&[a, b]| a <= z && z <= b)
                    .count()
            })
            .sum();
        let n = index.blocks.len() * index.planes() as usize;
        assert!(reads * 3 < n, "{reads} block reads of {n}");
    }
}

#[cfg(test)]
mod tie_tests {
    //! The tie rule of label semantics 3 ([`Surface::solid_tie`]) on small hand-made meshes.
    use super::*;
    use crate::field::solids::OPEN;

    /// A floor square (two faces facing up, the lowest indices) and after it the closed,
    /// outward cubes `[lo, hi]`; with `--orient`'s solids: the floor open, each cube a part.
    fn floor_and_cubes(cubes: &[([f64; 3], [f64; 3])]) -> (Vec<DVec3>, Vec<[u32; 3]>, Solids) {
        let mut p = vec![
            DVec3::new(-0.5, -0.5, 0.0),
            DVec3::new(0.5, -0.5, 0.0),
            DVec3::new(0.5, 0.5, 0.0),
            DVec3::new(-0.5, 0.5, 0.0),
        ];
        let mut t = vec![[0, 1, 2], [0, 2, 3]];
        let mut part = vec![OPEN, OPEN];
        for (k, (lo, hi)) in cubes.iter().enumerate() {
            let m = crate::mesh::procedural::cuboid(lo.map(|x| x as f32), hi.map(|x| x as f32));
            let base = p.len() as u32;
            p.extend(m.positions.iter().map(|v| DVec3::from(v.map(f64::from))));
            t.extend(m.triangles.iter().map(|f| f.map(|v| v + base)));
            part.extend(std::iter::repeat_n(k as u32, m.triangles.len()));
        }
        (p, t, Solids::new(part))
    }

    /// The same mesh with the floor's two faces moved after the others.
    fn cube_first(
        p: &[DVec3],
        t: &[[u32; 3]],
        solids: &Solids,
    ) -> (Vec<DVec3>, Vec<[u32; 3]>, Solids) {
        let order: Vec<usize> = (2..t.len()).chain(0..2).collect();
        let parts = order.iter().map(|&f| solids.part(f as u32).unwrap_or(OPEN));
        (
            p.to_vec(),
            order.iter().map(|&f| t[f]).collect(),
            Solids::new(parts.collect()),
        )
    }

    fn signed(p: &[DVec3], t: &[[u32; 3]], solids: Option<&Solids>, at: DVec3) -> f64 {
        let normals = PseudoNormals::compute(p, t);
        let surface = Surface {
            positions: p,
            triangles: t,
            normals: &normals,
            bvh: None,
            solids,
        };
        surface
            .signed_among(at, 0..t.len() as u32)
            .expect("candidates")
            .sdf
    }

    #[test]
    fn a_cube_standing_on_a_floor_is_inside_down_to_the_floor() {
        let (p, t, solids) = floor_and_cubes(&[([-0.25, -0.25, 0.0], [0.25, 0.25, 0.25])]);
        let at = DVec3::new(0.0625, -0.03125, 0.015625);
        // Semantics 2: the floor (index 0) wins the tie with the cube's bottom: outside.
        assert_eq!(signed(&p, &t, None, at), 0.015625);
        assert_eq!(signed(&p, &t, Some(&solids), at), -0.015625);
        // Below the floor, outside the cube: the floor says inside, the cube outside: the
        // sheet decides, as everywhere below it (and whatever the indices).
        let below = DVec3::new(0.0625, -0.03125, -0.015625);
        assert_eq!(signed(&p, &t, None, below), -0.015625);
        assert_eq!(signed(&p, &t, Some(&solids), below), -0.015625);
        let (q, u, moved) = cube_first(&p, &t, &solids);
        assert_eq!(signed(&q, &u, None, below), 0.015625);
        assert_eq!(signed(&q, &u, Some(&moved), below), -0.015625);
        let above = DVec3::new(0.0625, -0.03125, 0.015625);
        assert_eq!(signed(&q, &u, None, above), -0.015625);
        assert_eq!(signed(&q, &u, Some(&moved), above), -0.015625);
        // No tie: the floor alone, and the cube's inside nearer its top.
        assert_eq!(
            signed(&p, &t, Some(&solids), DVec3::new(0.4, 0.4, 0.1)),
            0.1
        );
        let d = signed(&p, &t, Some(&solids), DVec3::new(0.0, 0.0, 0.2));
        assert!((d + 0.05).abs() < 1e-12, "{d}");
    }

    #[test]
    fn a_cube_on_a_cube_is_inside_on_both_sides_of_their_contact() {
        let (p, t, solids) = floor_and_cubes(&[
            ([-0.25, -0.25, 0.0], [0.25, 0.25, 0.125]),
            ([-0.125, -0.125, 0.125], [0.125, 0.125, 0.375]),
        ]);
        for z in [0.125 - 0.015625, 0.125 + 0.015625] {
            let at = DVec3::new(0.03125, 0.0625, z);
            assert_eq!(signed(&p, &t, Some(&solids), at), -0.015625, "z {z}");
        }
        // Above the lower cube beside the upper one: outside, as before.
        let at = DVec3::new(0.1875, 0.0, 0.125 + 0.015625);
        assert_eq!(signed(&p, &t, Some(&solids), at), 0.015625);
    }

    #[test]
    fn open_sheets_and_faces_within_one_part_keep_the_lowest_index() {
        // Two coincident faces of opposite winding: as open sheets, and as one closed part
        // (a double-sided triangle whose edges join it to its twin), the lower index wins.
        let p = vec![
            DVec3::new(-0.4, -0.4, 0.0),
            DVec3::new(0.4, -0.4, 0.0),
            DVec3::new(0.0, 0.4, 0.0),
        ];
        let at = DVec3::new(0.0, 0.0, 0.0625);
        for t in [vec![[0, 1, 2], [0, 2, 1]], vec![[0, 2, 1], [0, 1, 2]]] {
            let want = signed(&p, &t, None, at);
            assert_eq!(want.abs(), 0.0625);
            for part in [vec![OPEN, OPEN], vec![0, 0]] {
                let solids = Solids::new(part);
                assert_eq!(signed(&p, &t, Some(&solids), at), want, "{t:?}");
            }
            // As two closed parts, inside wins.
            let solids = Solids::new(vec![0, 1]);
            assert_eq!(signed(&p, &t, Some(&solids), at), -0.0625, "{t:?}");
        }
    }
}
