//! A shape's occupancy test and which way it is decided: ray parity on a closed mesh
//! ([`Occupancy`], unchanged), the generalised winding number on a soup or a mesh with small
//! holes ([`Winding`]), none where neither decides (open sheets, garments, a hemisphere).
//!
//! **Parity** first: a mesh whose edges are all used an even number of times
//! ([`crate::field::occupancy::is_closed`]) keeps the exact ray-parity test, so closed
//! meshes give the same occupancy as before the winding number existed.
//!
//! **Winding** otherwise, on the oriented mesh (orientation makes a soup's normals agree,
//! which the winding number needs): a point is inside iff the winding number `w`, rounded
//! to the nearest integer, is odd. On a closed mesh that is the parity of any ray's
//! crossings (an inner shell is a cavity, as with parity, whichever way it faces), and on a
//! soup or a mesh with small holes `w` stays near those integers away from the gaps.
//!
//! **Whether the winding number decides the shape** is a property of the mesh, not of the
//! sample sets asked for (a uniform grid far from an open sheet would see `w = 0` and call it
//! decided): [`PROBES`] points are drawn on the surface by area (one fixed random stream, so
//! the same mesh gets the same probes), and `w` is taken at both sides of each, [`OFFSET`]
//! along its face's normal. Just off a closed surface `w` is an integer on both sides
//! (`k` and `k + 1`); just off an open sheet it is near a half on both sides (it jumps by
//! exactly 1 across any oriented sheet). A probe is clear when `|w - round(w)| <=`
//! [`PROBE_TOLERANCE`], and the shape is decided by the winding number iff at least
//! [`DECIDED_SHARE`] of its probes are clear; then every point gets an occupancy, else no
//! point does (occupancy stays all or nothing per shape, as readers and `check` expect). A
//! point near a hole's mouth, where `w` is near a half, gets the rounded value: the null
//! share would be tiny (the mouths are small, or the shape would not be decided) and a
//! trainer needs a value at every point of a shape it trains occupancy on. Measured
//! (schemas/README.md): a null for `w` within 0.1 of a half would hit no sample of the
//! tests' soups and 3 to 11 of about 27,000 samples farther than 1e-3 from the surface of
//! each holed shape, all of which the rounding gives the clean shape's occupancy.

use crate::field::occupancy::Occupancy;
use crate::geometry::vertices;
use crate::geometry::winding::WindingTree;
use crate::mesh::sample::{AreaSampler, Rng};
use glam::DVec3;
use rayon::prelude::*;

/// Surface points the winding number is probed at (each on both sides).
pub const PROBES: usize = 1024;
/// How far off the surface a probe is (cube units).
pub const OFFSET: f64 = 1e-3;
/// A probe is clear when its winding number is within this of an integer.
pub const PROBE_TOLERANCE: f64 = 0.1;
/// The share of clear probes a shape needs to be decided by the winding number.
pub const DECIDED_SHARE: f64 = 0.99;

/// How a shape's occupancy was decided (the shapes table's `occupancy_method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OccupancyMethod {
    /// Ray parity on a closed mesh.
    Parity,
    /// The rounded generalised winding number.
    Winding,
}

impl OccupancyMethod {
    /// `parity` or `winding`, as the shapes table spells it.
    pub fn name(self) -> &'static str {
        match self {
            OccupancyMethod::Parity => "parity",
            OccupancyMethod::Winding => "winding",
        }
    }

    /// The method a shapes table's value names.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "parity" => Some(OccupancyMethod::Parity),
            "winding" => Some(OccupancyMethod::Winding),
            _ => None,
        }
    }
}

/// The winding-number inside test of one mesh.
pub struct Winding<'a> {
    positions: &'a [DVec3],
    tree: WindingTree,
}

impl<'a> Winding<'a> {
    /// The winding numbers of `(positions, triangles)` (no decision: see [`Winding::clear_share`]).
    pub fn new(positions: &'a [DVec3], triangles: &[[u32; 3]]) -> Self {
        Self {
            positions,
            tree: WindingTree::build(positions, triangles),
        }
    }

    /// The generalised winding number at `p`.
    pub fn winding(&self, p: DVec3) -> f64 {
        self.tree.winding(p, self.positions)
    }

    /// Whether `p` is inside: the rounded winding number is odd.
    pub fn inside(&self, p: DVec3) -> bool {
        (self.winding(p).round() as i64).rem_euclid(2) == 1
    }

    /// The share of the probes (module docs) whose winding number is within
    /// [`PROBE_TOLERANCE`] of an integer; 0 for a mesh without area.
    pub fn clear_share(&self, triangles: &[[u32; 3]]) -> f64 {
        let probes = probes(self.positions, triangles);
        if probes.is_empty() {
            return 0.0;
        }
        let clear = probes
            .par_iter()
            .filter(|&&p| {
                let w = self.winding(p);
                (w - w.round()).abs() <= PROBE_TOLERANCE
            })
            .count();
        clear as f64 / probes.len() as f64
    }
}

/// The probe points of a mesh: [`PROBES`] surface points by area, each [`OFFSET`] off its
/// face on both sides (faces without a normal give none).
pub fn probes(positions: &[DVec3], triangles: &[[u32; 3]]) -> Vec<DVec3> {
    let sampler = AreaSampler::new(positions, triangles);
    let mut rng = Rng::from_names(&["gen-dataset winding probes"]);
    let mut out = Vec::with_capacity(2 * PROBES);
    for _ in 0..PROBES {
        let Some((p, t)) = sampler.point(&mut rng) else {
            break;
        };
        let [a, b, c] = vertices(positions, triangles[t as usize]);
        let n = (b - a).cross(c - a).normalize_or_zero();
        if n != DVec3::ZERO {
            out.extend([p + OFFSET * n, p - OFFSET * n]);
        }
    }
    out
}

/// A shape's inside test, by the method that decided it.
pub enum InsideTest<'a> {
    /// Ray parity (closed mesh; boxed, it is the larger).
    Parity(Box<Occupancy<'a>>),
    /// The rounded winding number.
    Winding(Winding<'a>),
}

impl<'a> InsideTest<'a> {
    /// The test of `(positions, triangles)` (the oriented mesh): parity when it is closed,
    /// the winding number when that decides it (module docs), else None (no occupancy).
    pub fn build(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Option<Self> {
        if let Some(o) = Occupancy::build(positions, triangles) {
            return Some(InsideTest::Parity(Box::new(o)));
        }
        let w = Winding::new(positions, triangles);
        (w.clear_share(triangles) >= DECIDED_SHARE).then_some(InsideTest::Winding(w))
    }

    /// Which way it was decided.
    pub fn method(&self) -> OccupancyMethod {
        match self {
            InsideTest::Parity(_) => OccupancyMethod::Parity,
            InsideTest::Winding(_) => OccupancyMethod::Winding,
        }
    }

    /// Whether `p` is inside.
    #[inline]
    pub fn inside(&self, p: DVec3) -> bool {
        match self {
            InsideTest::Parity(o) => o.inside(p),
            InsideTest::Winding(w) => w.inside(p),
        }
    }
}
