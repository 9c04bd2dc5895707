//! The generalised winding number of a triangle mesh (Jacobson, Kavan and Sorkine-Hornung
//! 2013), evaluated hierarchically as in Barill et al. 2018 ("Fast winding numbers for
//! soups and clouds"): the exact solid angle of every triangle near the query, a dipole for
//! every node of the tree far from it.
//!
//! `w(q) = (1 / 4π) Σ Ω_t(q)`, with `Ω_t` the signed solid angle of triangle `t` seen from
//! `q` (Van Oosterom and Strackee), positive when `q` is on the side the triangle's normal
//! (right-hand rule) points away from. On a closed, consistently oriented mesh `w` is the
//! number of times the surface winds around `q` (1 inside an outward mesh, 0 outside);
//! on a soup or a mesh with small holes it stays close to those integers away from the
//! gaps.
//!
//! The tree: triangles sorted by the Morton code of their centroid (ties by index), split
//! top-down at the highest differing bit of the codes in a range (at the middle of a range
//! of equal codes), leaves of at most [`LEAF`] triangles. It is built here and not taken
//! from obvhs: obvhs builds in parallel with unstable sorts, so its tree (and with it the
//! far-field approximation) could depend on the thread count, and the values must not.
//! The leaves' triangle corners are stored in leaf order, two triangles a block with each
//! coordinate in a pair of lanes (`Pair`), so a leaf's exact near field reads them in
//! sequence and computes two triangles' terms in each arithmetic step (`F2`: SSE2 on
//! x86-64; the same IEEE operations in the same order as one triangle at a time, so the
//! values do not depend on it), and a leaf's small solid angles are summed with one `atan2`
//! ([`solid_angle`] explains the terms).
//! Each node keeps its area vector `N = Σ a_t` (`a_t` half the cross product of two edges),
//! its area-weighted centroid `c`, and the radius `r` of the ball around `c` that holds
//! every corner of its triangles (the farthest corner; the ball around its bounding box,
//! used before, is larger wherever the triangles do not fill the box's corners). A node
//! with `|q - c| > β r` ([`BETA`]) counts as the dipole `N · (c - q) / |c - q|^3`;
//! otherwise its children (its triangles, exactly) are visited.
//!
//! The tree is walked from the root; a visit takes an inner node's two children at once
//! (`Twins`, their distances and dipoles in two lanes), adds a far child's dipole without
//! visiting it, sums a near leaf exactly and pushes a near inner child.
//!
//! The error is a few hundredths: 0.025 at the centre of a 2304-face sphere and 0.042 at
//! 0.02 inside its surface (the unit tests), at most 0.088 at 1000 near-surface points of
//! the 93,696-face soup of `scripts/bench/winding.sh` (0.068 with the box's ball). Rounding
//! the winding number tolerates 0.5, so the unit tests bound it by 0.05 (a tenfold margin;
//! 0.03 with the box's ball), and the agreement tests (tests/winding.rs) check what matters:
//! soups and holed meshes give the clean mesh's occupancy. The tighter ball visits a
//! quarter fewer nodes and exact triangles. Barill et al.'s next term (the first moment of
//! each node) halves the error at the same `β`, but lowering `β` to spend that margin
//! (1.5) cost as many instructions as `β = 1.75` without it at the same error, so it is
//! left out. So is a lower `β`: at 1.75 the soup's error reached 0.092, near the 0.1 the
//! probes that decide a shape tolerate (`field::inside`, a part above this one).

use crate::geometry::vertices;
use glam::DVec3;
use rayon::prelude::*;

/// Accuracy parameter: a node is far when the query is farther than `BETA` times its radius
/// from its centroid (Barill et al. use 2).
pub const BETA: f64 = 2.0;

/// Triangles per leaf, at most.
pub const LEAF: usize = 8;

/// One node of the tree, as its parent holds it ([`Twins`]) or as the root.
#[derive(Clone, Copy, Debug, Default)]
struct Node {
    /// Area-weighted centroid of its triangles.
    centre: DVec3,
    /// Sum of its triangles' area vectors.
    normal: DVec3,
    /// `(BETA r)^2`: the query is far beyond this squared distance from `centre`.
    far2: f64,
    /// A leaf (`count > 0`): its triangles are `faces[first..first + count]`; otherwise
    /// its children are `twins[first]`.
    first: u32,
    count: u32,
}

/// The two children of a node, lane by lane (`centre[axis][lane]`, ...), so that a visit
/// tests both against the query at once and a far child is summed without being visited.
#[derive(Clone, Copy, Debug, Default)]
struct Twins {
    centre: [[f64; 2]; 3],
    normal: [[f64; 2]; 3],
    far2: [f64; 2],
    first: [u32; 2],
    count: [u32; 2],
}

impl Twins {
    fn of(l: &Node, r: &Node) -> Self {
        let lanes = |a: DVec3, b: DVec3| [[a.x, b.x], [a.y, b.y], [a.z, b.z]];
        Twins {
            centre: lanes(l.centre, r.centre),
            normal: lanes(l.normal, r.normal),
            far2: [l.far2, r.far2],
            first: [l.first, r.first],
            count: [l.count, r.count],
        }
    }

    fn lane(&self, l: usize) -> Node {
        Node {
            centre: DVec3::new(self.centre[0][l], self.centre[1][l], self.centre[2][l]),
            normal: DVec3::new(self.normal[0][l], self.normal[1][l], self.normal[2][l]),
            far2: self.far2[l],
            first: self.first[l],
            count: self.count[l],
        }
    }
}

/// The winding number tree of one mesh.
pub struct WindingTree {
    /// The root (`count == 0` and no twins: no triangles).
    root: Node,
    /// Every inner node's children.
    twins: Vec<Twins>,
    /// The triangles in leaf order.
    faces: Vec<[u32; 3]>,
    /// Their corners in the same order, two triangles a [`Pair`] (`faces[2 j]` and
    /// `faces[2 j + 1]` in `pairs[j]`): a leaf's exact sum reads them in sequence, not
    /// through the vertex indices (the same values, the same arithmetic).
    pairs: Vec<Pair>,
}

/// Two triangles' corners, coordinate by coordinate: `p[3 v + axis][lane]` is coordinate
/// `axis` of corner `v` of the block's triangle `lane`. The last block of an odd count
/// repeats its triangle in the second lane, which no leaf sums.
type Pair = [[f64; 2]; 9];

/// What a node's build returns to its parent: the node, its area, area-weighted centroid
/// sum and box.
type Built = (Node, f64, DVec3, (DVec3, DVec3));

impl WindingTree {
    /// The tree of `triangles` over `positions`.
    pub fn build(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let centroid = |t: &[u32; 3]| {
            let [a, b, c] = vertices(positions, *t);
            (a + b + c) / 3.0
        };
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for t in triangles {
            let c = centroid(t);
            lo = lo.min(c);
            hi = hi.max(c);
        }
        let scale = (hi - lo).max_element();
        let scale = if scale > 0.0 { 2097151.0 / scale } else { 0.0 };
        let mut keyed: Vec<(u64, u32)> = triangles
            .par_iter()
            .enumerate()
            .map(|(i, t)| {
                let q = ((centroid(t) - lo) * scale).clamp(DVec3::ZERO, DVec3::splat(2097151.0));
                let code = spread(q.x as u64) | spread(q.y as u64) << 1 | spread(q.z as u64) << 2;
                (code, i as u32)
            })
            .collect();
        // Unique keys (the index breaks ties): the order does not depend on the sort.
        keyed.par_sort_unstable();
        let codes: Vec<u64> = keyed.iter().map(|k| k.0).collect();
        let faces: Vec<[u32; 3]> = keyed.iter().map(|k| triangles[k.1 as usize]).collect();
        drop(keyed);
        let corners: Vec<[DVec3; 3]> = faces.iter().map(|t| vertices(positions, *t)).collect();
        let pairs = pairs(&corners);
        let mut tree = WindingTree {
            root: Node::default(),
            twins: Vec::with_capacity(faces.len() / LEAF + 1),
            faces,
            pairs,
        };
        if !tree.faces.is_empty() {
            tree.root = tree.node(positions, &codes, 0, codes.len()).0;
        }
        tree
    }

    /// Builds the node over sorted triangles `start..end` (and its subtree).
    fn node(&mut self, positions: &[DVec3], codes: &[u64], start: usize, end: usize) -> Built {
        let (mut node, area, weighted, (lo, hi)) = if end - start <= LEAF {
            let (normal, area, weighted, bounds) = leaf_sums(positions, &self.faces[start..end]);
            let (first, count) = (start as u32, (end - start) as u32);
            let node = Node {
                normal,
                first,
                count,
                ..Node::default()
            };
            (node, area, weighted, bounds)
        } else {
            let at = self.twins.len();
            self.twins.push(Twins::default());
            let mid = split(codes, start, end);
            let l = self.node(positions, codes, start, mid);
            let r = self.node(positions, codes, mid, end);
            self.twins[at] = Twins::of(&l.0, &r.0);
            let normal = l.0.normal + r.0.normal;
            let node = Node {
                normal,
                first: at as u32,
                ..Node::default()
            };
            (
                node,
                l.1 + r.1,
                l.2 + r.2,
                (l.3.0.min(r.3.0), l.3.1.max(r.3.1)),
            )
        };
        node.centre = if area > 0.0 {
            (weighted / area).clamp(lo, hi)
        } else {
            0.5 * (lo + hi)
        };
        node.far2 = (BETA * self.farthest(start, end, node.centre)).powi(2);
        (node, area, weighted, (lo, hi))
    }

    /// The distance from `c` to the farthest corner of the sorted triangles `start..end`
    /// (read from the pairs, both lanes of a block at once; a lane outside the range does
    /// not count).
    fn farthest(&self, start: usize, end: usize, c: DVec3) -> f64 {
        let (cx, cy, cz) = (F2::splat(c.x), F2::splat(c.y), F2::splat(c.z));
        let mut r2 = [0.0f64; 2];
        for k in start / 2..end.div_ceil(2) {
            let p = &self.pairs[k];
            let mut m = [0.0f64; 2];
            for v in 0..3 {
                let x = F2::new(p[3 * v]) - cx;
                let y = F2::new(p[3 * v + 1]) - cy;
                let z = F2::new(p[3 * v + 2]) - cz;
                let d2 = (x * x + y * y + z * z).get();
                m = [m[0].max(d2[0]), m[1].max(d2[1])];
            }
            for (l, m) in m.into_iter().enumerate() {
                if (start..end).contains(&(2 * k + l)) {
                    r2[l] = r2[l].max(m);
                }
            }
        }
        r2[0].max(r2[1]).sqrt()
    }

    /// The winding number at `q`: exact near, dipoles far (module docs).
    pub fn winding(&self, q: DVec3, positions: &[DVec3]) -> f64 {
        let root = &self.root;
        let d = root.centre - q;
        let d2 = d.length_squared();
        let sum = if self.faces.is_empty() {
            0.0
        } else if d2 > root.far2 {
            root.normal.dot(d) / (d2 * d2.sqrt())
        } else if root.count > 0 {
            leaf_angle(&self.pairs, root.first as usize, root.count as usize, q)
        } else {
            self.below(root.first, q, positions)
        };
        sum / (4.0 * std::f64::consts::PI)
    }

    /// The solid angles of the triangles below `twins[at]`: each child tested at once,
    /// a far one summed as its dipole, a near leaf exactly, a near inner node's children
    /// visited in turn (a stack of them).
    fn below(&self, at: u32, q: DVec3, positions: &[DVec3]) -> f64 {
        let mut sum = 0.0;
        let mut stack = [0u32; 128];
        stack[0] = at;
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let t = &self.twins[stack[top] as usize];
            let x = F2::new(t.centre[0]) - F2::splat(q.x);
            let y = F2::new(t.centre[1]) - F2::splat(q.y);
            let z = F2::new(t.centre[2]) - F2::splat(q.z);
            let d2 = x * x + y * y + z * z;
            let n = (
                F2::new(t.normal[0]),
                F2::new(t.normal[1]),
                F2::new(t.normal[2]),
            );
            let dot = n.0 * x + n.1 * y + n.2 * z;
            let (dipole, d2) = ((dot / (d2 * d2.sqrt())).get(), d2.get());
            for l in 0..2 {
                if d2[l] > t.far2[l] {
                    sum += dipole[l];
                } else if t.count[l] > 0 {
                    sum += leaf_angle(&self.pairs, t.first[l] as usize, t.count[l] as usize, q);
                } else if top < stack.len() {
                    stack[top] = t.first[l];
                    top += 1;
                } else {
                    // Deeper than the stack (never for codes of 63 bits and leaves of 8):
                    // the subtree exactly.
                    sum += self.exact_below(&t.lane(l), q, positions);
                }
            }
        }
        sum
    }

    /// The exact solid angle of every triangle below `n`.
    fn exact_below(&self, n: &Node, q: DVec3, positions: &[DVec3]) -> f64 {
        if n.count > 0 {
            return self.faces[n.first as usize..(n.first + n.count) as usize]
                .iter()
                .map(|t| {
                    let [a, b, c] = vertices(positions, *t);
                    solid_angle(a - q, b - q, c - q)
                })
                .sum();
        }
        let t = &self.twins[n.first as usize];
        self.exact_below(&t.lane(0), q, positions) + self.exact_below(&t.lane(1), q, positions)
    }
}

/// The exact winding number at `q`: every triangle's solid angle, summed in order.
pub fn winding_exact(q: DVec3, positions: &[DVec3], triangles: &[[u32; 3]]) -> f64 {
    let sum: f64 = triangles
        .iter()
        .map(|t| {
            let [a, b, c] = vertices(positions, *t);
            solid_angle(a - q, b - q, c - q)
        })
        .sum();
    sum / (4.0 * std::f64::consts::PI)
}

/// `tan(π / 8)`, a hair less: a half angle `atan2(det, den)` with `den > 0` and
/// `|det| < SMALL_HALF den` is below `π / 8`, so [`LEAF`] of them sum to less than `π`.
const SMALL_HALF: f64 = 0.414;

/// The solid angles of a leaf's triangles seen from `q`, summed: triangles
/// `first..first + count` of the tree's order, whose corners are in `pairs` ([`Pair`]).
/// Each is `2 atan2(det, den)` ([`solid_angle`]), the arguments computed two triangles at a
/// time ([`pair_half_angles`]); the small ones (half angle below `π / 8`, as seen from most
/// of the near field) are summed as one angle, the argument of the product of their
/// `1 + i det / den` (at most [`LEAF`] of them: below `π` in all, so no turn is lost), with
/// one `atan2` for the leaf instead of one a triangle; the others each with their own.
#[inline]
fn leaf_angle(pairs: &[Pair], first: usize, count: usize, q: DVec3) -> f64 {
    const { assert!(LEAF <= 8) };
    let (mut det, mut den) = ([0.0; LEAF + 2], [0.0; LEAF + 2]);
    let (from, to) = (first / 2, (first + count).div_ceil(2));
    let q = q.to_array();
    for (k, p) in pairs[from..to].iter().enumerate() {
        let (a, b) = pair_half_angles(p, q);
        det[2 * k..2 * k + 2].copy_from_slice(&a);
        den[2 * k..2 * k + 2].copy_from_slice(&b);
    }
    let (mut sum, mut re, mut im) = (0.0, 1.0, 0.0);
    let skip = first % 2;
    for (&det, &den) in det[skip..skip + count].iter().zip(&den[skip..skip + count]) {
        if den > 0.0 && det.abs() < SMALL_HALF * den {
            let t = det / den;
            (re, im) = (re - im * t, re * t + im);
        } else {
            sum += 2.0 * det.atan2(den);
        }
    }
    sum + 2.0 * im.atan2(re)
}

/// Triangles' corners two a [`Pair`], in order.
fn pairs(corners: &[[DVec3; 3]]) -> Vec<Pair> {
    corners
        .chunks(2)
        .map(|two| {
            let mut p = [[0.0; 2]; 9];
            for lane in 0..2 {
                for (v, corner) in two[lane.min(two.len() - 1)].iter().enumerate() {
                    for axis in 0..3 {
                        p[3 * v + axis][lane] = corner[axis];
                    }
                }
            }
            p
        })
        .collect()
}

/// [`half_angle`] of both triangles of a block, lane by lane ([`F2`]): the same operations
/// in the same order, so the same values.
#[inline(always)]
fn pair_half_angles(p: &Pair, q: [f64; 3]) -> ([f64; 2], [f64; 2]) {
    let at = |k: usize| F2::new(p[k]) - F2::splat(q[k % 3]);
    let (a, b, c) = (
        [at(0), at(1), at(2)],
        [at(3), at(4), at(5)],
        [at(6), at(7), at(8)],
    );
    let dot = |u: [F2; 3], v: [F2; 3]| u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
    let (la, lb, lc) = (dot(a, a).sqrt(), dot(b, b).sqrt(), dot(c, c).sqrt());
    let cross = [
        b[1] * c[2] - c[1] * b[2],
        b[2] * c[0] - c[2] * b[0],
        b[0] * c[1] - c[0] * b[1],
    ];
    let det = dot(a, cross);
    let den = la * lb * lc + dot(a, b) * lc + dot(b, c) * la + dot(c, a) * lb;
    (det.get(), den.get())
}

/// The two arguments of a triangle's half solid angle, `atan2(det, den)` ([`solid_angle`]).
#[inline]
fn half_angle(a: DVec3, b: DVec3, c: DVec3) -> (f64, f64) {
    let (la, lb, lc) = (a.length(), b.length(), c.length());
    let det = a.dot(b.cross(c));
    let den = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
    (det, den)
}

/// The signed solid angle of the triangle `(a, b, c)` (positions relative to the viewer):
/// `2 atan2(a · (b × c), |a||b||c| + (a · b)|c| + (b · c)|a| + (c · a)|b|)`, zero for a
/// viewer on the triangle's plane.
#[inline]
pub fn solid_angle(a: DVec3, b: DVec3, c: DVec3) -> f64 {
    let (det, den) = half_angle(a, b, c);
    2.0 * det.atan2(den)
}

/// Area vector, area, area-weighted centroid sum and box of a leaf's triangles.
fn leaf_sums(positions: &[DVec3], faces: &[[u32; 3]]) -> (DVec3, f64, DVec3, (DVec3, DVec3)) {
    let mut normal = DVec3::ZERO;
    let mut area = 0.0;
    let mut weighted = DVec3::ZERO;
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for t in faces {
        let [a, b, c] = vertices(positions, *t);
        let n = 0.5 * (b - a).cross(c - a);
        let s = n.length();
        normal += n;
        area += s;
        weighted += s * (a + b + c) / 3.0;
        lo = lo.min(a).min(b).min(c);
        hi = hi.max(a).max(b).max(c);
    }
    (normal, area, weighted, (lo, hi))
}

/// Where the sorted range `start..end` (more than [`LEAF`] codes) splits: at the first
/// code with the highest bit in which the range's first and last codes differ, or in the
/// middle when they are equal (or the split would leave a side empty).
fn split(codes: &[u64], start: usize, end: usize) -> usize {
    let (first, last) = (codes[start], codes[end - 1]);
    let mid = start + (end - start) / 2;
    if first == last {
        return mid;
    }
    let bit = 63 - (first ^ last).leading_zeros();
    let prefix = first >> bit;
    let at = start + codes[start..end].partition_point(|c| c >> bit == prefix);
    if at == start || at == end { mid } else { at }
}

/// The 21 low bits of `x` spread to every third bit.
#[inline]
fn spread(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x1f00000000ffff;
    x = (x | x << 16) & 0x1f0000ff0000ff;
    x = (x | x << 8) & 0x100f00f00f00f00f;
    x = (x | x << 4) & 0x10c30c30c30c30c3;
    x = (x | x << 2) & 0x1249249249249249;
    x
}

/// Two `f64` lanes: one SSE2 register on x86-64, a pair elsewhere. Each operation is the
/// IEEE operation lane by lane (no fused multiply-add), so both give the same values as
/// scalar code. The intrinsics are `unsafe` to call only because they are
/// `#[target_feature(enable = "sse2")]` functions; SSE2 is part of every x86-64 CPU (the
/// target's baseline), and none of them reads or writes memory through a pointer.
#[derive(Clone, Copy)]
struct F2(
    #[cfg(target_arch = "x86_64")] x86::__m128d,
    #[cfg(not(target_arch = "x86_64"))] [f64; 2],
);

#[cfg(target_arch = "x86_64")]
use std::arch::x86_64 as x86;

#[cfg(target_arch = "x86_64")]
impl F2 {
    #[inline(always)]
    fn new(v: [f64; 2]) -> Self {
        // SAFETY: SSE2 is baseline on x86-64 (see the type's docs).
        F2(unsafe { x86::_mm_set_pd(v[1], v[0]) })
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        // SAFETY: as in `new`.
        F2(unsafe { x86::_mm_set1_pd(x) })
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        // SAFETY: as in `new`.
        F2(unsafe { x86::_mm_sqrt_pd(self.0) })
    }
    #[inline(always)]
    fn get(self) -> [f64; 2] {
        // SAFETY: as in `new`.
        unsafe {
            let hi = x86::_mm_unpackhi_pd(self.0, self.0);
            [x86::_mm_cvtsd_f64(self.0), x86::_mm_cvtsd_f64(hi)]
        }
    }
}

#[cfg(not(target_arch = "x86_64"))]
impl F2 {
    #[inline(always)]
    fn new(v: [f64; 2]) -> Self {
        F2(v)
    }
    #[inline(always)]
    fn splat(x: f64) -> Self {
        F2([x; 2])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        F2(self.0.map(f64::sqrt))
    }
    #[inline(always)]
    fn get(self) -> [f64; 2] {
        self.0
    }
}

/// `F2`'s arithmetic operators, lane by lane.
macro_rules! lanes {
    ($($op:ident $f:ident $sse:ident $sym:tt),*) => {$(
        impl std::ops::$op for F2 {
            type Output = F2;
            #[inline(always)]
            fn $f(self, o: F2) -> F2 {
                #[cfg(target_arch = "x86_64")]
                // SAFETY: as in `F2::new`.
                return F2(unsafe { x86::$sse(self.0, o.0) });
                #[cfg(not(target_arch = "x86_64"))]
                return F2([self.0[0] $sym o.0[0], self.0[1] $sym o.0[1]]);
            }
        }
    )*};
}
lanes!(Add add _mm_add_pd +, Sub sub _mm_sub_pd -, Mul mul _mm_mul_pd *, Div div _mm_div_pd /);

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// A UV sphere of radius `r` around `c`, outward: `n` rings of `2 n` segments.
    pub(super) fn sphere(r: f64, c: DVec3, n: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut p = vec![c + DVec3::new(0.0, 0.0, r)];
        for i in 1..n {
            let th = std::f64::consts::PI * i as f64 / n as f64;
            for j in 0..2 * n {
                let ph = std::f64::consts::PI * j as f64 / n as f64;
                p.push(c + r * DVec3::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()));
            }
        }
        p.push(c - DVec3::new(0.0, 0.0, r));
        let (m, south) = (2 * n, p.len() as u32 - 1);
        let at = |i: u32, j: u32| 1 + (i - 1) * m + j % m;
        let mut t = Vec::new();
        for j in 0..m {
            t.push([0, at(1, j), at(1, j + 1)]);
            t.push([south, at(n - 1, j + 1), at(n - 1, j)]);
        }
        for i in 1..n - 1 {
            for j in 0..m {
                t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        (p, t)
    }

    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    #[test]
    fn one_inside_a_closed_sphere_zero_outside_a_half_on_an_open_half() {
        let (p, t) = sphere(0.3, DVec3::ZERO, 24);
        let tree = WindingTree::build(&p, &t);
        for q in [
            DVec3::ZERO,
            DVec3::new(0.1, -0.2, 0.05),
            DVec3::new(0.0, 0.0, 0.28),
        ] {
            let w = tree.winding(q, &p);
            assert!((w - 1.0).abs() < 0.05, "inside at {q}: {w}");
            assert!((winding_exact(q, &p, &t) - 1.0).abs() < 1e-9);
        }
        for q in [
            DVec3::new(0.4, 0.0, 0.0),
            DVec3::splat(0.3),
            DVec3::new(0.0, 0.0, -2.0),
        ] {
            let w = tree.winding(q, &p);
            assert!(w.abs() < 0.05, "outside at {q}: {w}");
        }
        // Reversed faces: -1 inside.
        let flipped: Vec<[u32; 3]> = t.iter().map(|f| [f[0], f[2], f[1]]).collect();
        let w = WindingTree::build(&p, &flipped).winding(DVec3::ZERO, &p);
        assert!((w + 1.0).abs() < 0.05, "{w}");
        // The upper half only (the faces above the equator): a half at the centre.
        let upper: Vec<[u32; 3]> = t
            .iter()
            .copied()
            .filter(|f| f.iter().map(|&v| p[v as usize].z).sum::<f64>() > 0.0)
            .collect();
        let w = WindingTree::build(&p, &upper).winding(DVec3::ZERO, &p);
        assert!((w - 0.5).abs() < 0.05, "{w}");
        // Two nested outward spheres: 2 inside both (each shell off by up to 0.05), 1
        // between them.
        let (p2, t2) = sphere(0.15, DVec3::ZERO, 16);
        let base = p.len() as u32;
        let mut pp = p.clone();
        pp.extend(p2);
        let mut tt = t.clone();
        tt.extend(t2.iter().map(|f| f.map(|v| v + base)));
        let tree = WindingTree::build(&pp, &tt);
        assert!((tree.winding(DVec3::ZERO, &pp) - 2.0).abs() < 0.1);
        assert!((tree.winding(DVec3::new(0.22, 0.0, 0.0), &pp) - 1.0).abs() < 0.05);
    }

    #[test]
    fn the_far_field_stays_near_the_exact_sum() {
        let (p, t) = sphere(0.3, DVec3::new(0.05, 0.0, -0.02), 40);
        // Drop a few faces, so the sum is not an integer anywhere.
        let t: Vec<[u32; 3]> = t
            .into_iter()
            .enumerate()
            .filter(|(i, _)| i % 97 != 5)
            .map(|x| x.1)
            .collect();
        let tree = WindingTree::build(&p, &t);
        let mut r = uniform(11);
        let (mut worst, mut far_used) = (0.0f64, 0);
        for _ in 0..2000 {
            let q = DVec3::new(r(), r(), r()) * 0.9;
            let (a, e) = (tree.winding(q, &p), winding_exact(q, &p, &t));
            worst = worst.max((a - e).abs());
            far_used += usize::from(a != e);
        }
        assert!(worst < 0.05, "largest error {worst}");
        assert!(
            far_used > 1000,
            "the far field was used at {far_used} points"
        );
    }

    #[test]
    fn a_leaf_sums_its_solid_angles_with_one_atan2_as_each_with_its_own() {
        let mut r = uniform(5);
        let (mut batched, mut worst) = (0, 0.0f64);
        for n in 0..4000 {
            // Leaves of up to 8 triangles near the viewer (big angles) or farther (small).
            let spread = [0.01, 0.1, 1.0][n % 3];
            let centre = DVec3::new(r(), r(), r()) * 4.0 * spread;
            let corners: Vec<[DVec3; 3]> = (0..1 + n % LEAF)
                .map(|_| [(); 3].map(|_| centre + DVec3::new(r(), r(), r()) * spread))
                .collect();
            let q = DVec3::new(r(), r(), r()) * 0.02;
            let each: f64 = corners
                .iter()
                .map(|&[a, b, c]| solid_angle(a - q, b - q, c - q))
                .sum();
            // The leaf at the start of a block and (after another triangle) in its second lane.
            let one = leaf_angle(&pairs(&corners), 0, corners.len(), q);
            let shifted = [&[[centre; 3]], &corners[..]].concat();
            let two = leaf_angle(&pairs(&shifted), 1, corners.len(), q);
            assert_eq!(one.to_bits(), two.to_bits());
            worst = worst.max((one - each).abs());
            batched += usize::from(one.to_bits() != each.to_bits());
        }
        assert!(worst < 1e-12, "{worst}");
        assert!(batched > 1000, "the product was taken in {batched} leaves");
    }

    #[test]
    fn the_tree_does_not_depend_on_the_thread_count() {
        let (p, t) = sphere(0.3, DVec3::ZERO, 30);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let a = one.install(|| WindingTree::build(&p, &t));
        let b = WindingTree::build(&p, &t);
        assert_eq!(a.faces, b.faces);
        let q = DVec3::new(0.31, 0.01, 0.0);
        assert_eq!(a.winding(q, &p).to_bits(), b.winding(q, &p).to_bits());
    }
}
