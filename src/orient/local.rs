//! Look-out rays: which side of a face opens onto the outside.
//!
//! From a point just off the face's centroid on each side, rays spread over that side's
//! hemisphere are cast; a side scores one point per ray that escapes the shape's
//! bounding sphere. Used for open parts that no view ray saw.

use super::views::fibonacci_sphere;
use crate::geometry::bvh::RayBvh;
use glam::DVec3;
use rayon::prelude::*;

/// Rays per side.
pub const RAYS: u32 = 24;

/// Looks out from both sides of each face of `sample` (face, +1 kept or -1 flipped: read
/// with that winding):
/// the sum over faces of (front-side score - back-side score), and the rays cast. The
/// score of a side counts rays that escape the bounding sphere or meet a face of
/// `decided` (+1 keep, -1 flip, 0 not decided) from the front it is decided to have.
pub fn look_out(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    normals: &[DVec3],
    bvh: &RayBvh,
    sample: &[(u32, i8)],
    decided: &[i8],
) -> (i64, u64) {
    let sphere = fibonacci_sphere(2 * RAYS);
    let total: i64 = sample
        .par_iter()
        .map(|&(f, s)| {
            let [a, b, c] = tris[f as usize].map(|v| pos[v as usize]);
            let centre = (a + b + c) / 3.0;
            let n = normals[f as usize];
            let mut score = [0i64; 2];
            for (side, sign) in [(0usize, 1.0f64), (1, -1.0)] {
                let origin = centre + n * (sign * 1e-6);
                for &d in &sphere {
                    if d.dot(n) * sign <= 0.05 {
                        continue;
                    }
                    match bvh.ray_hit(origin, d, 0.0, 2.0) {
                        None => score[side] += 1,
                        Some((g, _)) => {
                            let dg = decided[g as usize];
                            let cos = normals[g as usize].dot(-d);
                            if dg != 0 && (cos > 0.0) == (dg > 0) {
                                score[side] += 1;
                            }
                        }
                    }
                }
            }
            s as i64 * (score[0] - score[1])
        })
        .sum();
    (total, sample.len() as u64 * 2 * RAYS as u64)
}
