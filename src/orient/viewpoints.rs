//! Where the observer of a scene stands: points of the room air, whose rays see faces from
//! the side that faces the room.
//!
//! Candidates are the centres of the largest empty cells of a coarse (depth 5) octree of the
//! scene, inside its bounding box, largest first. A candidate is accepted when the faces it
//! sees that carry clear authored normals are seen from the side those normals point to
//! (at least [`MIN_EVIDENCE`] such hits and [`AGREEMENT`] of them), so a point inside a
//! wardrobe or behind a wall is not taken for the room. A scene without authored normals
//! has nothing to check against: there a candidate is accepted when at most half its rays
//! leave the scene (it stands among the scene's surfaces, not beside them).

use super::rays::{self, Hit, Scene};
use crate::field::octree;
use glam::DVec3;
use rayon::prelude::*;

/// Hits on faces with authored normals a viewpoint needs before it is judged.
pub const MIN_EVIDENCE: usize = 16;

/// The share of those hits that must see the authored front.
pub const AGREEMENT: f64 = 0.75;

/// Depth of the octree whose empty cells give the candidates.
const DEPTH: u8 = 5;

/// What a scene's viewpoints saw.
#[derive(Default)]
pub struct Observed {
    /// The hits of each accepted viewpoint.
    pub hits: Vec<Vec<Hit>>,
    /// Rays cast from all candidates.
    pub rays: u64,
}

/// Casts `rays_each` rays from up to `max_viewpoints` candidates and keeps the accepted ones.
pub fn observe(scene: &Scene, authored: &[i8], max_viewpoints: u32, rays_each: u32) -> Observed {
    let candidates = candidates(scene.pos, scene.tris, max_viewpoints as usize);
    let dirs = rays::fibonacci_sphere(rays_each.max(1));
    let hits: Vec<Vec<Hit>> = candidates
        .par_iter()
        .map(|&c| rays::from_point(scene, c, &dirs))
        .collect();
    let any_authored = authored.iter().any(|&a| a != 0);
    Observed {
        rays: (candidates.len() * dirs.len()) as u64,
        hits: hits
            .into_iter()
            .filter(|h| accept(h, authored, any_authored))
            .collect(),
    }
}

/// Centres of the largest empty leaves of a coarse octree, inside the mesh's bounds.
fn candidates(pos: &[DVec3], tris: &[[u32; 3]], max: usize) -> Vec<DVec3> {
    let Ok(tree) = octree::build(pos, tris, DEPTH) else {
        return Vec::new();
    };
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in pos {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let mut cells: Vec<(u8, DVec3)> = tree
        .empty
        .iter()
        .filter(|e| e.level >= 2)
        .map(|e| {
            let b = octree::cell_box(e.min.map(u32::from), e.level, DEPTH);
            (e.level, b.center())
        })
        .filter(|(_, c)| c.cmpgt(lo).all() && c.cmplt(hi).all())
        .collect();
    cells.sort_by_key(|c| c.0);
    cells.truncate(max);
    cells.into_iter().map(|c| c.1).collect()
}

/// Whether a candidate's hits show it stands in the room air (see the module comment).
/// `authored[f]`: +1 when face `f`'s authored normal agrees with its winding, -1 when it
/// disagrees, 0 when it has none (or an unclear one).
fn accept(hits: &[Hit], authored: &[i8], any_authored: bool) -> bool {
    if !any_authored {
        let escaped = hits.iter().filter(|h| h.escaped()).count();
        return escaped * 2 <= hits.len();
    }
    let (mut evidence, mut agree) = (0usize, 0usize);
    for (f, front) in hits.iter().filter_map(|h| h.met()) {
        let a = authored[f as usize];
        if a != 0 {
            evidence += 1;
            agree += usize::from(front == (a > 0));
        }
    }
    evidence >= MIN_EVIDENCE && agree as f64 >= AGREEMENT * evidence as f64
}

/// Points of a scene's room air, for cameras: the candidates (centres of the largest
/// empty cells of a coarse octree, inside the scene's bounds, largest first) that the
/// acceptance rule takes for the room, judged with the faces' winding as their authored
/// side (the mesh has been oriented, so its faces front the free space they are seen
/// from). At most `max` points, in candidate order; `rays_each` rays judge each one.
pub fn room_points(pos: &[DVec3], tris: &[[u32; 3]], max: usize, rays_each: u32) -> Vec<DVec3> {
    let candidates = candidates(pos, tris, max.saturating_mul(4));
    if candidates.is_empty() {
        return candidates;
    }
    let bvh = crate::geometry::bvh::RayBvh::build(pos, tris);
    let scene = Scene {
        pos,
        tris,
        bvh: &bvh,
    };
    let dirs = rays::fibonacci_sphere(rays_each.max(1));
    let winding = vec![1i8; tris.len()];
    let keep: Vec<bool> = candidates
        .par_iter()
        .map(|&c| accept(&rays::from_point(&scene, c, &dirs), &winding, true))
        .collect();
    candidates
        .into_iter()
        .zip(keep)
        .filter_map(|(c, k)| k.then_some(c))
        .take(max)
        .collect()
}
