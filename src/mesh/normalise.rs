//! Maps a mesh into the unit cube `[-0.5, 0.5]^3` and records the transform.

use crate::geometry::exact::sum_sign;
use crate::mesh::Mesh;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;

/// How source coordinates are mapped into the cube.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Normalisation {
    /// Centre the shape's bounding box and scale it uniformly so that its longest side
    /// spans `1 - 2 * margin` of the cube.
    Fit {
        /// Free space left on each side, as a fraction of the cube side, in `[0, 0.5)`.
        margin: f64,
    },
    /// One box for the whole dataset, in source units: its centre goes to the origin and
    /// its longest side spans the cube (a non-cubic box is padded to a cube about its
    /// centre). Geometry outside the box is cut off by the cube.
    Box {
        /// Minimum corner in source units.
        min: [f64; 3],
        /// Maximum corner in source units.
        max: [f64; 3],
    },
}

/// The default margin of [`Normalisation::Fit`]: the shape's longest side spans 0.9 of
/// the cube, so every shape keeps at least a 5% band of empty space around it.
pub const DEFAULT_MARGIN: f64 = 0.05;

impl Default for Normalisation {
    fn default() -> Self {
        Normalisation::Fit {
            margin: DEFAULT_MARGIN,
        }
    }
}

/// `p_normalised = scale * p_source + offset`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    /// Uniform scale factor.
    pub scale: f64,
    /// Translation applied after scaling.
    pub offset: [f64; 3],
}

impl Default for Transform {
    /// The identity.
    fn default() -> Self {
        Transform {
            scale: 1.0,
            offset: [0.0; 3],
        }
    }
}

impl Transform {
    /// Applies the transform to a source point.
    pub fn apply(&self, p: [f32; 3]) -> DVec3 {
        DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * self.scale
            + DVec3::from_array(self.offset)
    }

    /// Maps a normalised point back to source coordinates.
    pub fn invert(&self, p: DVec3) -> DVec3 {
        (p - DVec3::from_array(self.offset)) / self.scale
    }
}

/// Errors of normalisation.
#[derive(Debug, thiserror::Error)]
pub enum NormaliseError {
    /// The mesh has no triangles, so it has no bounding box.
    #[error("the mesh has no triangles to normalise")]
    Empty,
    /// Every vertex sits at one point, so no scale exists.
    #[error("the mesh's bounding box has zero size (every vertex at one point)")]
    ZeroSize,
    /// A bad parameter.
    #[error("{0}")]
    Parameter(String),
}

/// A mesh in normalised coordinates, with the transform that put it there.
#[derive(Clone, Debug)]
pub struct Normalised {
    /// Vertex positions in the cube's coordinates.
    pub positions: Vec<DVec3>,
    /// Triangles, as in the source mesh.
    pub triangles: Vec<[u32; 3]>,
    /// The transform from source to normalised coordinates.
    pub transform: Transform,
    /// Vertices outside the cube: in source coordinates, outside the fixed box padded to
    /// a cube about its centre (only possible with a fixed box; rounding alone never
    /// counts).
    pub vertices_outside: usize,
}

/// Computes the transform for `mesh` under `mode`.
pub fn transform_for(mesh: &Mesh, mode: &Normalisation) -> Result<Transform, NormaliseError> {
    transform_within(fit_bounds(mesh, mode), mode)
}

/// The mesh's bounds where `mode` needs them (`Fit`); `None` otherwise or without triangles.
fn fit_bounds(mesh: &Mesh, mode: &Normalisation) -> Option<([f64; 3], [f64; 3])> {
    match mode {
        Normalisation::Fit { .. } => mesh.bounds(),
        Normalisation::Box { .. } => None,
    }
}

/// The transform under `mode`, given the mesh's `bounds` (used by `Fit` only; `None`: no
/// triangles).
fn transform_within(
    bounds: Option<([f64; 3], [f64; 3])>,
    mode: &Normalisation,
) -> Result<Transform, NormaliseError> {
    match *mode {
        Normalisation::Fit { margin } => {
            if !(0.0..0.5).contains(&margin) {
                return Err(NormaliseError::Parameter(format!(
                    "margin {margin} is outside [0, 0.5)"
                )));
            }
            let (lo, hi) = bounds.ok_or(NormaliseError::Empty)?;
            let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
            let extent = (hi - lo).max_element();
            if extent.is_nan() || extent <= 0.0 {
                return Err(NormaliseError::ZeroSize);
            }
            let scale = (1.0 - 2.0 * margin) / extent;
            let centre = (lo + hi) * 0.5;
            Ok(Transform {
                scale,
                offset: (-centre * scale).to_array(),
            })
        }
        Normalisation::Box { min, max } => box_transform(min, max),
    }
}

/// The transform that maps the fixed box `[min, max]` onto the cube.
pub fn box_transform(min: [f64; 3], max: [f64; 3]) -> Result<Transform, NormaliseError> {
    let (lo, hi) = (DVec3::from_array(min), DVec3::from_array(max));
    let extent = (hi - lo).max_element();
    if extent.is_nan() || extent <= 0.0 || !extent.is_finite() || (hi - lo).min_element() < 0.0 {
        return Err(NormaliseError::Parameter(format!(
            "box {min:?}..{max:?} is empty, inverted or not finite"
        )));
    }
    let scale = 1.0 / extent;
    let centre = (lo + hi) * 0.5;
    Ok(Transform {
        scale,
        offset: (-centre * scale).to_array(),
    })
}

/// Normalises `mesh` under `mode`.
///
/// Rounding never moves a vertex across the cube's boundary: a vertex inside the cube's
/// preimage in source coordinates (the fitted bounds, or the fixed box padded to a cube
/// about its centre) lands in the closed cube, one exactly on that preimage's boundary
/// lands exactly on the cube's, and one outside stays outside or on the boundary. The
/// test is exact ([`SourceCube`]); only the coordinates it moves differ from
/// `transform.apply` (by a few units in the last place). `vertices_outside` counts the
/// vertices truly outside the preimage (only possible with a fixed box).
pub fn normalise(mesh: &Mesh, mode: &Normalisation) -> Result<Normalised, NormaliseError> {
    // The bounds once, for the transform and the cube.
    let bounds = fit_bounds(mesh, mode);
    let transform = transform_within(bounds, mode)?;
    let cube = match *mode {
        // With margin 0 the bounds are the cube's preimage: the extreme vertices land on
        // the boundary. With a margin every vertex is strictly inside the preimage.
        Normalisation::Fit { margin } => match bounds {
            Some((lo, hi)) if margin == 0.0 => Some(SourceCube::new(lo, hi)),
            _ => None,
        },
        Normalisation::Box { min, max } => Some(SourceCube::new(min, max)),
    };
    // Each vertex on its own, in parallel (order kept by the indexed collect).
    let placed: Vec<(DVec3, bool)> = mesh
        .positions
        .par_iter()
        .map(|&p| {
            let q = transform.apply(p);
            let Some(cube) = &cube else {
                return (q.clamp(DVec3::splat(-0.5), DVec3::splat(0.5)), false);
            };
            let mut outside = false;
            let q = DVec3::from_array(std::array::from_fn(|a| {
                let (x, side) = cube.place(a, p[a] as f64, q[a], transform);
                outside |= side != Ordering::Equal;
                x
            }));
            (q, outside)
        })
        .collect();
    let vertices_outside = placed.par_iter().filter(|v| v.1).count();
    let positions: Vec<DVec3> = placed.into_par_iter().map(|v| v.0).collect();
    Ok(Normalised {
        positions,
        triangles: mesh.triangles.clone(),
        transform,
        vertices_outside,
    })
}

/// The preimage of the cube in source coordinates: per axis `[c - E/2, c + E/2]` with
/// `c = (min + max) / 2` and `E` the longest side of the box `[min, max]`, all exact.
#[derive(Clone, Copy, Debug)]
pub struct SourceCube {
    min: [f64; 3],
    max: [f64; 3],
    /// The axis whose side is `E`.
    longest: usize,
}

impl SourceCube {
    /// The cube about the box `[min, max]` (the longest side found exactly).
    pub fn new(min: [f64; 3], max: [f64; 3]) -> Self {
        let mut longest = 0;
        for a in 1..3 {
            // side a > side longest, exactly: max_a - min_a - max_l + min_l > 0.
            if sum_sign(&[max[a], -min[a], -max[longest], min[longest]]) == Ordering::Greater {
                longest = a;
            }
        }
        Self { min, max, longest }
    }

    /// Where source coordinate `x` on axis `a` lies: `Less` below the cube, `Greater`
    /// above, `Equal` inside; and whether exactly on the boundary (`Some(±1)`).
    fn classify(&self, a: usize, x: f64) -> (Ordering, Option<f64>) {
        let l = self.longest;
        // t = 2x - min_a - max_a against E = max_l - min_l.
        let t = [2.0 * x, -self.min[a], -self.max[a]];
        let above = sum_sign(&[t[0], t[1], t[2], -self.max[l], self.min[l]]);
        let below = sum_sign(&[t[0], t[1], t[2], self.max[l], -self.min[l]]);
        match (above, below) {
            (Ordering::Greater, _) => (Ordering::Greater, None),
            (Ordering::Equal, _) => (Ordering::Equal, Some(0.5)),
            (_, Ordering::Less) => (Ordering::Less, None),
            (_, Ordering::Equal) => (Ordering::Equal, Some(-0.5)),
            _ => (Ordering::Equal, None),
        }
    }

    /// The cube coordinate of source coordinate `x` on axis `a` whose transformed value
    /// is `q`, moved onto or across the boundary where rounding put it on the wrong side;
    /// and which side of the cube the source coordinate is on (`Equal`: inside).
    fn place(&self, a: usize, x: f64, q: f64, t: Transform) -> (f64, Ordering) {
        // Clearly inside: the rounding of `scale * x + offset` is far below this margin.
        let tol = 8.0 * f64::EPSILON * ((t.scale * x).abs() + t.offset[a].abs() + 1.0);
        if q.abs() < 0.5 - tol {
            return (q, Ordering::Equal);
        }
        match self.classify(a, x) {
            (Ordering::Equal, Some(b)) => (b, Ordering::Equal),
            (Ordering::Equal, None) => (q.clamp(-0.5, 0.5), Ordering::Equal),
            (Ordering::Greater, _) => (q.max(0.5), Ordering::Greater),
            (_, _) => (q.min(-0.5), Ordering::Less),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_centres_and_scales() {
        let mesh = Mesh {
            positions: vec![[1.0, 2.0, 3.0], [5.0, 2.0, 3.0], [1.0, 4.0, 4.0]],
            triangles: vec![[0, 1, 2]],
            ..Default::default()
        };
        let n = normalise(&mesh, &Normalisation::Fit { margin: 0.1 }).unwrap();
        assert!((n.transform.scale - 0.8 / 4.0).abs() < 1e-15);
        assert!((n.positions[0] - DVec3::new(-0.4, -0.2, -0.1)).length() < 1e-12);
        assert!((n.positions[1] - DVec3::new(0.4, -0.2, -0.1)).length() < 1e-12);
        let back = n.transform.invert(n.positions[2]);
        assert!((back - DVec3::new(1.0, 4.0, 4.0)).length() < 1e-12);
        assert_eq!(n.vertices_outside, 0);
    }

    #[test]
    fn fixed_box_counts_outside_vertices() {
        let mesh = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            ..Default::default()
        };
        let mode = Normalisation::Box {
            min: [-1.0, -1.0, -1.0],
            max: [1.0, 1.0, 1.0],
        };
        let n = normalise(&mesh, &mode).unwrap();
        assert_eq!(n.transform.scale, 0.5);
        assert_eq!(n.vertices_outside, 1);
        assert!(box_transform([0.0; 3], [0.0; 3]).is_err());
    }
}
