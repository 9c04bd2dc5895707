//! Point sets beyond the octree corners, for the paper's other trainers and its baselines:
//! surface point clouds, and query points (uniform grid, random, near-surface) with their
//! 3PSDF label, signed local distance, unsigned distance to the mesh and occupancy.
//!
//! Every set is drawn from its own random stream, seeded from the shape id and the set's
//! name (never the thread count, rank or run), and positions are rounded to `f32` before
//! anything is measured at them, so what a reader loads is exactly where the values hold.
//! Values are computed in parallel over fixed chunks and gathered in order.

use crate::field::inside::InsideTest;
use crate::field::label::{NULL, sdf_f32};
use crate::field::query::{QueryField, Scratch};
use crate::geometry::bvh::ClosestBvh;
use crate::mesh::sample::{AreaSampler, Rng};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The largest grid of `uniform:R`.
pub const MAX_UNIFORM: u32 = 256;
/// The most points of one `random:N`, `near-surface:N` or surface set.
pub const MAX_POINTS: u64 = 100_000_000;

/// One set of query points (`--samples`).
#[derive(Clone, Debug, PartialEq)]
pub enum SampleSpec {
    /// `uniform:R`: the centres of the `R^3` cells of a grid over the cube, rows ordered
    /// with x fastest, then y, then z.
    Uniform {
        /// Cells per side.
        res: u32,
    },
    /// `random:N`: uniform in the cube.
    Random {
        /// Points.
        n: u64,
    },
    /// `near-surface:N:SIGMA[/SIGMA...][:SHARE/SHARE...]`: points on the surface (by area)
    /// plus an isotropic Gaussian offset of standard deviation `SIGMA` (cube units); the
    /// sigmas share the points by the given weights (equal when left out).
    NearSurface {
        /// Points in all.
        n: u64,
        /// Standard deviations.
        sigmas: Vec<f64>,
        /// Relative shares of the sigmas, as written (empty: equal).
        shares: Vec<f64>,
    },
}

impl SampleSpec {
    /// `uniform`, `random` or `near-surface`.
    pub fn kind(&self) -> &'static str {
        match self {
            SampleSpec::Uniform { .. } => "uniform",
            SampleSpec::Random { .. } => "random",
            SampleSpec::NearSurface { .. } => "near-surface",
        }
    }

    /// The number of points of the set.
    pub fn count(&self) -> u64 {
        match self {
            SampleSpec::Uniform { res } => (*res as u64).pow(3),
            SampleSpec::Random { n } | SampleSpec::NearSurface { n, .. } => *n,
        }
    }

    /// For `near-surface`: the points of each sigma, by largest remainder over the shares
    /// (ties to the first sigma), summing to `n`.
    pub fn split(&self) -> Vec<(f64, u64)> {
        let SampleSpec::NearSurface { n, sigmas, shares } = self else {
            return Vec::new();
        };
        let w: Vec<f64> = if shares.is_empty() {
            vec![1.0; sigmas.len()]
        } else {
            shares.clone()
        };
        let total: f64 = w.iter().sum();
        let exact: Vec<f64> = w.iter().map(|x| *n as f64 * x / total).collect();
        let mut counts: Vec<u64> = exact.iter().map(|x| x.floor() as u64).collect();
        let mut left = n - counts.iter().sum::<u64>();
        let mut order: Vec<usize> = (0..w.len()).collect();
        order.sort_by(|&a, &b| {
            let (ra, rb) = (exact[a] - exact[a].floor(), exact[b] - exact[b].floor());
            rb.total_cmp(&ra).then(a.cmp(&b))
        });
        for &i in order.iter().cycle() {
            if left == 0 {
                break;
            }
            counts[i] += 1;
            left -= 1;
        }
        sigmas.iter().copied().zip(counts).collect()
    }
}

impl fmt::Display for SampleSpec {
    /// The canonical spelling, which names the set in the samples table.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let join = |v: &[f64]| {
            v.iter()
                .map(|x| x.to_string())
                .collect::<Vec<_>>()
                .join("/")
        };
        match self {
            SampleSpec::Uniform { res } => write!(f, "uniform:{res}"),
            SampleSpec::Random { n } => write!(f, "random:{n}"),
            SampleSpec::NearSurface { n, sigmas, shares } => {
                write!(f, "near-surface:{n}:{}", join(sigmas))?;
                if !shares.is_empty() {
                    write!(f, ":{}", join(shares))?;
                }
                Ok(())
            }
        }
    }
}

fn count_of(s: &str, what: &str, max: u64) -> Result<u64, String> {
    let n: u64 = s
        .parse()
        .map_err(|_| format!("{what} {s:?} is not a whole number"))?;
    if n == 0 || n > max {
        return Err(format!("{what} {n} is outside 1..={max}"));
    }
    Ok(n)
}

fn positives(s: &str, what: &str) -> Result<Vec<f64>, String> {
    s.split('/')
        .map(|x| match x.trim().parse::<f64>() {
            Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
            _ => Err(format!("{what} {x:?} is not a positive number")),
        })
        .collect()
}

impl std::str::FromStr for SampleSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let usage = "expected uniform:R, random:N or near-surface:N:SIGMA[/SIGMA...][:SHARE/SHARE...] \
                     (e.g. near-surface:100000:0.08/0.02/0.003:1/49/50)";
        let parts: Vec<&str> = s.trim().split(':').collect();
        match parts.as_slice() {
            ["uniform", r] => {
                let res = count_of(r, "uniform grid size", MAX_UNIFORM as u64)? as u32;
                Ok(SampleSpec::Uniform { res })
            }
            ["random", n] => Ok(SampleSpec::Random {
                n: count_of(n, "random point count", MAX_POINTS)?,
            }),
            ["near-surface", n, sigmas, rest @ ..] if rest.len() <= 1 => {
                let n = count_of(n, "near-surface point count", MAX_POINTS)?;
                let sigmas = positives(sigmas, "sigma")?;
                let shares = match rest.first() {
                    Some(w) => positives(w, "share")?,
                    None => Vec::new(),
                };
                if !shares.is_empty() && shares.len() != sigmas.len() {
                    return Err(format!(
                        "{s}: {} shares for {} sigmas (give one share per sigma)",
                        shares.len(),
                        sigmas.len()
                    ));
                }
                Ok(SampleSpec::NearSurface { n, sigmas, shares })
            }
            _ => Err(format!("{s:?}: {usage}")),
        }
    }
}

impl Serialize for SampleSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> Deserialize<'de> for SampleSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

/// A shape's surface point cloud of one size.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfaceSet {
    /// The number of points asked for (the set's name).
    pub set: u32,
    /// Positions (cube coordinates, rounded to `f32`).
    pub points: Vec<[f32; 3]>,
    /// The unit normal of the (oriented) face each point lies on.
    pub normals: Vec<[f32; 3]>,
    /// The index of that face in the cleaned, oriented mesh.
    pub faces: Vec<u32>,
}

/// Query points of one set with every value measured at them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SampleSet {
    /// The set's canonical name ([`SampleSpec`]'s display).
    pub set: String,
    /// Positions (cube coordinates, `f32`).
    pub points: Vec<[f32; 3]>,
    /// For near-surface points: the sigma of the offset; None otherwise.
    pub sigma: Option<Vec<f32>>,
    /// 3PSDF label (0 inside, 1 outside, 2 null).
    pub label: Vec<u8>,
    /// Signed local distance; NaN iff null.
    pub sdf: Vec<f32>,
    /// Unsigned distance to the whole mesh.
    pub udf: Vec<f32>,
    /// 1 inside, 0 outside; None for a shape whose occupancy nothing decides
    /// ([`crate::field::inside`]).
    pub occupancy: Option<Vec<u8>>,
}

/// What the sets of one shape are measured against.
pub struct Measure<'a> {
    /// Positions of the cleaned, oriented mesh in the cube.
    pub positions: &'a [DVec3],
    /// Its triangles.
    pub triangles: &'a [[u32; 3]],
    /// 3PSDF labels at any point.
    pub field: &'a QueryField<'a>,
    /// Closest points on the whole mesh.
    pub bvh: &'a ClosestBvh,
    /// The inside test (parity or winding number); None for a shape neither decides.
    pub occupancy: Option<&'a InsideTest<'a>>,
}

#[inline]
fn round(p: DVec3) -> [f32; 3] {
    p.as_vec3().to_array()
}

/// Points per random stream: each block of a set has its own stream, seeded from the
/// shape id, the set and the block's number, so blocks are drawn in parallel and the
/// points do not depend on the thread count.
const BLOCK: u64 = 8192;

/// `n` values drawn block by block in parallel: block `b` draws `min(BLOCK, n - b BLOCK)`
/// values with `draw` from the stream of `names` + `b`.
fn blocks<T: Send>(
    n: u64,
    names: &[&str],
    draw: impl Fn(&mut Rng, u64) -> Vec<T> + Sync,
) -> Vec<T> {
    let count = n.div_ceil(BLOCK);
    let parts: Vec<Vec<T>> = (0..count)
        .into_par_iter()
        .map(|b| {
            let block = b.to_string();
            let mut all = names.to_vec();
            all.push(&block);
            let mut rng = Rng::from_names(&all);
            draw(&mut rng, BLOCK.min(n - b * BLOCK))
        })
        .collect();
    parts.into_iter().flatten().collect()
}

/// The surface point cloud of `n` points of shape `shape_id` on the mesh
/// `(positions, triangles)` with unit face normals `face_normals`.
pub fn surface_set(
    shape_id: &str,
    n: u32,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    face_normals: &[DVec3],
) -> SurfaceSet {
    let sampler = AreaSampler::new(positions, triangles);
    let name = n.to_string();
    let pts = blocks(
        n as u64,
        &["gen-dataset surface", shape_id, &name],
        |rng, k| (0..k).filter_map(|_| sampler.point(rng)).collect(),
    );
    SurfaceSet {
        set: n,
        points: pts.iter().map(|&(p, _)| round(p)).collect(),
        normals: pts
            .iter()
            .map(|&(_, f)| round(face_normals[f as usize]))
            .collect(),
        faces: pts.iter().map(|&(_, f)| f).collect(),
    }
}

/// The positions of set `spec` of shape `shape_id` on the mesh `(positions, triangles)`
/// (rounded to `f32`) and, for near-surface sets, each point's sigma.
pub fn positions(
    shape_id: &str,
    spec: &SampleSpec,
    positions: &[DVec3],
    triangles: &[[u32; 3]],
) -> (Vec<[f32; 3]>, Option<Vec<f32>>) {
    let name = spec.to_string();
    let names = ["gen-dataset samples", shape_id, &name];
    match spec {
        SampleSpec::Uniform { res } => {
            let r = *res as usize;
            let c = |i: usize| ((i as f64 + 0.5) / r as f64 - 0.5) as f32;
            let mut out = Vec::with_capacity(r * r * r);
            for k in 0..r {
                for j in 0..r {
                    for i in 0..r {
                        out.push([c(i), c(j), c(k)]);
                    }
                }
            }
            (out, None)
        }
        SampleSpec::Random { n } => {
            let pts = blocks(*n, &names, |rng, k| {
                let mut u = || (rng.uniform() - 0.5) as f32;
                (0..k).map(|_| [u(), u(), u()]).collect()
            });
            (pts, None)
        }
        SampleSpec::NearSurface { .. } => {
            let sampler = AreaSampler::new(positions, triangles);
            let mut out = Vec::with_capacity(spec.count() as usize);
            let mut sig = Vec::with_capacity(spec.count() as usize);
            for (g, (sigma, count)) in spec.split().into_iter().enumerate() {
                let group = g.to_string();
                let pts = blocks(count, &[names[0], names[1], names[2], &group], |rng, k| {
                    (0..k)
                        .filter_map(|_| {
                            let (base, _) = sampler.point(rng)?;
                            let off = DVec3::new(rng.normal(), rng.normal(), rng.normal());
                            Some(round(base + off * sigma))
                        })
                        .collect()
                });
                sig.extend(std::iter::repeat_n(sigma as f32, pts.len()));
                out.extend(pts);
            }
            (out, Some(sig))
        }
    }
}

/// Points per parallel chunk: the output does not depend on it, only the load balance.
const CHUNK: usize = 2048;

/// The points' indices in Morton order of their positions (10 bits per axis), so that
/// nearby points are measured one after the other and the mesh's structures stay in
/// cache; ties keep the index order.
fn morton_order(points: &[[f32; 3]]) -> Vec<u32> {
    let spread = |x: f32| -> u64 {
        let q = (((x as f64 + 0.5) * 1024.0).clamp(0.0, 1023.0)) as u64;
        let mut v = 0u64;
        for b in 0..10 {
            v |= ((q >> b) & 1) << (3 * b);
        }
        v
    };
    let mut keyed: Vec<(u64, u32)> = points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            (
                spread(p[0]) | spread(p[1]) << 1 | spread(p[2]) << 2,
                i as u32,
            )
        })
        .collect();
    keyed.par_sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

/// What is measured at one point: label, signed local distance, unsigned distance and
/// occupancy.
type Values = (u8, f32, f32, u8);

/// The [`Values`] at one point.
#[inline]
fn measure(p: DVec3, m: &Measure<'_>, scratch: &mut Scratch) -> Values {
    let (label, sdf, udf) = match m.field.signed(p, scratch) {
        Some(s) => {
            // Near the surface the local closest point bounds the search to a few cells.
            let d = m
                .field
                .unsigned_within(p, &s, scratch)
                .unwrap_or_else(|| global(p, m));
            (s.label(), sdf_f32(s.sdf), d)
        }
        None => (NULL, f32::NAN, global(p, m)),
    };
    let occ = m.occupancy.map_or(0, |o| o.inside(p) as u8);
    (label, sdf, udf as f32, occ)
}

/// The distance from `p` to the whole mesh, through the BVH.
fn global(p: DVec3, m: &Measure<'_>) -> f64 {
    m.bvh
        .closest(p, m.positions, m.triangles)
        .map_or(f64::INFINITY, |(_, _, d2, _)| d2.sqrt())
}

/// Set `spec` of shape `shape_id`: its positions and every value at them.
pub fn sample_set(shape_id: &str, spec: &SampleSpec, m: &Measure<'_>) -> SampleSet {
    let (points, sigma) = positions(shape_id, spec, m.positions, m.triangles);
    measure_set(spec, points, sigma, m)
}

/// Set `spec` from its [`positions`]: every value at them, in parallel.
pub fn measure_set(
    spec: &SampleSpec,
    points: Vec<[f32; 3]>,
    sigma: Option<Vec<f32>>,
    m: &Measure<'_>,
) -> SampleSet {
    let order = morton_order(&points);
    let measured: Vec<Vec<(u32, Values)>> = order
        .par_chunks(CHUNK)
        .map(|chunk| {
            let mut scratch = Scratch::default();
            chunk
                .iter()
                .map(|&i| {
                    let q = points[i as usize];
                    let p = DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64);
                    (i, measure(p, m, &mut scratch))
                })
                .collect()
        })
        .collect();
    let n = points.len();
    let mut label = vec![NULL; n];
    let mut sdf = vec![f32::NAN; n];
    let mut udf = vec![0f32; n];
    let mut occ = vec![0u8; n];
    for (i, (l, s, u, o)) in measured.into_iter().flatten() {
        let i = i as usize;
        (label[i], sdf[i], udf[i], occ[i]) = (l, s, u, o);
    }
    SampleSet {
        set: spec.to_string(),
        points,
        sigma,
        label,
        sdf,
        udf,
        occupancy: m.occupancy.map(|_| occ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn specs_parse_print_and_split() {
        let s: SampleSpec = "near-surface:100000:0.08/0.02/0.003:1/49/50"
            .parse()
            .unwrap();
        assert_eq!(s.to_string(), "near-surface:100000:0.08/0.02/0.003:1/49/50");
        assert_eq!(s.split(), vec![(0.08, 1000), (0.02, 49000), (0.003, 50000)]);
        let e: SampleSpec = "near-surface:10:0.1/0.2/0.3".parse().unwrap();
        assert_eq!(
            e.split().iter().map(|x| x.1).collect::<Vec<_>>(),
            vec![4, 3, 3]
        );
        assert_eq!(
            "uniform:64".parse::<SampleSpec>().unwrap().count(),
            64 * 64 * 64
        );
        assert_eq!(
            "random:7".parse::<SampleSpec>().unwrap().to_string(),
            "random:7"
        );
        for bad in [
            "uniform:0",
            "uniform:257",
            "random:-3",
            "random",
            "near-surface:10",
            "near-surface:10:0.1/-1",
            "near-surface:10:0.1/0.2:1",
            "near-surface:10:0.1:1:2",
            "gauss:10",
            "--samples",
        ] {
            assert!(bad.parse::<SampleSpec>().is_err(), "{bad}");
        }
        let json = serde_json::to_string(&vec![s.clone()]).unwrap();
        assert_eq!(json, r#"["near-surface:100000:0.08/0.02/0.003:1/49/50"]"#);
        let back: Vec<SampleSpec> = serde_json::from_str(&json).unwrap();
        assert_eq!(back, vec![s]);
    }

    #[test]
    fn near_surface_offsets_have_their_sigmas_on_every_axis() {
        // A triangle a millionth across: every point is its offset, to 1e-6.
        let p = [
            DVec3::ZERO,
            DVec3::new(1e-6, 0.0, 0.0),
            DVec3::new(0.0, 1e-6, 0.0),
        ];
        let t = [[0u32, 1, 2]];
        let spec: SampleSpec = "near-surface:90000:0.08/0.02/0.003".parse().unwrap();
        let (pts, sig) = positions("dot", &spec, &p, &t);
        let sig = sig.unwrap();
        assert_eq!(pts.len(), 90_000);
        for want in [0.08f32, 0.02, 0.003] {
            let group: Vec<&[f32; 3]> = pts
                .iter()
                .zip(&sig)
                .filter(|(_, s)| **s == want)
                .map(|x| x.0)
                .collect();
            assert_eq!(group.len(), 30_000);
            for axis in 0..3 {
                let v: Vec<f64> = group.iter().map(|q| q[axis] as f64).collect();
                let mean = v.iter().sum::<f64>() / v.len() as f64;
                let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
                let sd = var.sqrt();
                assert!(
                    (sd / want as f64 - 1.0).abs() < 0.03,
                    "sigma {want} axis {axis}: {sd}"
                );
                assert!(
                    mean.abs() < 0.05 * want as f64,
                    "sigma {want} axis {axis}: mean {mean}"
                );
            }
        }
        // The same points again, and others for another shape.
        assert_eq!(positions("dot", &spec, &p, &t).0, pts);
        assert_ne!(positions("other", &spec, &p, &t).0, pts);
    }
}
