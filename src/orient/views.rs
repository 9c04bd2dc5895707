//! Casts the visibility rays and counts, per face, how often its front and its back are seen.
//!
//! The mesh is in a unit frame (bounding box centred, longest side 1), so the bounding
//! sphere has radius at most `sqrt(3) / 2`.
//! - Exterior views: `views` directions spread over the sphere (Fibonacci lattice); for
//!   each, an orthographic grid of `resolution^2` parallel rays covering the bounding
//!   sphere's disc. Rays arriving within ~3° of a face's plane do not vote (grazing).
//! - Interior viewpoints: centres of the largest empty cells of a depth-5 octree of the
//!   shape, inside its bounding box, in a fixed order; each casts `interior_rays` rays
//!   over the sphere. A viewpoint is accepted once at least 16 of its rays hit faces that
//!   are already decided and belong to closed (or nearly closed) parts, and 75% of those
//!   see their front: it then sits in the same free space as the exterior viewer, not
//!   inside a solid. Its votes are added and the test is repeated for the remaining
//!   viewpoints (three rounds), so nested free spaces are reached step by step. A viewpoint
//!   inside a solid sees decided faces from their back and is never accepted.
//!
//! Votes are integer counts added atomically, so results do not depend on thread count.

use super::parts::{Part, closed_parts};
use super::{OrientParams, OrientStats};
use crate::field::octree;
use crate::geometry::bvh::RayBvh;
use glam::DVec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicU32, Ordering};

/// Rays arriving closer than this to a face's plane (|cos| below it) do not vote.
const GRAZING_COS: f64 = 0.05;

/// `n` directions spread evenly over the unit sphere (Fibonacci lattice).
pub fn fibonacci_sphere(n: u32) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n)
        .map(|i| {
            let y = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - y * y).max(0.0).sqrt();
            let phi = golden * i as f64;
            DVec3::new(r * phi.cos(), y, r * phi.sin())
        })
        .collect()
}

/// One hit: the face and whether its front was seen.
type Hit = (u32, bool);

fn cast(bvh: &RayBvh, normals: &[DVec3], origin: DVec3, dir: DVec3, tmax: f32) -> Option<Hit> {
    let (f, _) = bvh.ray_hit(origin, dir, 0.0, tmax)?;
    let cos = normals[f as usize].dot(-dir);
    (cos.abs() >= GRAZING_COS).then_some((f, cos > 0.0))
}

/// Front and back counts per face.
pub fn vote(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    normals: &[DVec3],
    bvh: &RayBvh,
    parts: &[Part],
    params: &OrientParams,
    stats: &mut OrientStats,
) -> Vec<[u32; 2]> {
    let counts: Vec<[AtomicU32; 2]> = (0..tris.len())
        .map(|_| [AtomicU32::new(0), AtomicU32::new(0)])
        .collect();
    let add = |(f, front): Hit| {
        counts[f as usize][if front { 0 } else { 1 }].fetch_add(1, Ordering::Relaxed);
    };
    let radius = 0.5 * 3f64.sqrt() * 1.001;
    let res = params.resolution.max(1);
    let dirs = fibonacci_sphere(params.views);
    let jobs: Vec<(usize, u32)> = (0..dirs.len())
        .flat_map(|d| (0..res).map(move |row| (d, row)))
        .collect();
    jobs.par_iter().for_each(|&(d, row)| {
        let dir = dirs[d];
        let (u, v) = basis(dir);
        let step = 2.0 * radius / res as f64;
        let y = -radius + (row as f64 + 0.5) * step;
        for col in 0..res {
            let x = -radius + (col as f64 + 0.5) * step;
            if x * x + y * y > radius * radius {
                continue;
            }
            let origin = u * x + v * y - dir * radius;
            if let Some(h) = cast(bvh, normals, origin, dir, (2.0 * radius) as f32) {
                add(h);
            }
        }
    });
    let disc_rays = (0..res)
        .map(|r| {
            let step = 2.0 * radius / res as f64;
            let y = -radius + (r as f64 + 0.5) * step;
            (0..res)
                .filter(|&c| {
                    let x = -radius + (c as f64 + 0.5) * step;
                    x * x + y * y <= radius * radius
                })
                .count() as u64
        })
        .sum::<u64>();
    stats.rays += disc_rays * dirs.len() as u64;

    if params.interior && params.interior_viewpoints > 0 {
        interior(pos, tris, normals, bvh, parts, params, &counts, stats);
    }
    counts
        .iter()
        .map(|c| [c[0].load(Ordering::Relaxed), c[1].load(Ordering::Relaxed)])
        .collect()
}

fn basis(d: DVec3) -> (DVec3, DVec3) {
    let a = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let u = d.cross(a).normalize();
    (u, d.cross(u))
}

#[allow(clippy::too_many_arguments)] // the mesh, its BVH, parts and the shared vote counters
fn interior(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    normals: &[DVec3],
    bvh: &RayBvh,
    parts: &[Part],
    params: &OrientParams,
    counts: &[[AtomicU32; 2]],
    stats: &mut OrientStats,
) {
    // Candidate viewpoints: centres of the largest empty leaves of a coarse octree, inside
    // the bounding box (the unit frame fits the octree's cube).
    let Ok(tree) = octree::build(pos, tris, 5) else {
        return;
    };
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in pos {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let mut cells: Vec<_> = tree
        .empty
        .iter()
        .filter(|e| e.level >= 2)
        .map(|e| {
            let b = octree::cell_box(e.min.map(u32::from), e.level, 5);
            (e.level, b.center())
        })
        .filter(|(_, c)| c.cmpgt(lo).all() && c.cmplt(hi).all())
        .collect();
    cells.sort_by_key(|c| c.0);
    cells.truncate(params.interior_viewpoints as usize);
    if cells.is_empty() {
        return;
    }
    let closed = closed_parts(parts, tris.len());
    let dirs = fibonacci_sphere(params.interior_rays.max(1));
    let hits: Vec<Vec<Hit>> = cells
        .par_iter()
        .map(|(_, c)| {
            dirs.iter()
                .filter_map(|&d| cast(bvh, normals, *c, d, 4.0))
                .collect()
        })
        .collect();
    stats.rays += (cells.len() * dirs.len()) as u64;
    let mut pending: Vec<usize> = (0..cells.len()).collect();
    for _round in 0..3 {
        let decided = |f: u32| {
            let c = &counts[f as usize];
            let (a, b) = (c[0].load(Ordering::Relaxed), c[1].load(Ordering::Relaxed));
            (a != b).then_some(a > b)
        };
        let mut accepted = Vec::new();
        pending.retain(|&v| {
            let (mut agree, mut evidence) = (0u32, 0u32);
            for &(f, front) in &hits[v] {
                if !closed[f as usize] {
                    continue;
                }
                if let Some(keep) = decided(f) {
                    evidence += 1;
                    // Seen from the side the decision will turn to face outwards?
                    agree += (front == keep) as u32;
                }
            }
            if evidence >= 16 && agree * 4 >= evidence * 3 {
                accepted.push(v);
                false
            } else {
                true
            }
        });
        if accepted.is_empty() {
            break;
        }
        for v in accepted {
            stats.interior_viewpoints += 1;
            for &(f, front) in &hits[v] {
                counts[f as usize][if front { 0 } else { 1 }].fetch_add(1, Ordering::Relaxed);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fibonacci_directions_are_unit_and_spread() {
        let d = fibonacci_sphere(64);
        assert!(d.iter().all(|v| (v.length() - 1.0).abs() < 1e-12));
        let mean: DVec3 = d.iter().copied().sum::<DVec3>() / 64.0;
        assert!(mean.length() < 0.05);
    }
}
