//! A BVH over a mesh's triangles (obvhs) with closest-point and ray queries.
//!
//! obvhs builds the tree and casts rays; the closest-point search is written here over
//! its public nodes: best-first descent, nearer child first, pruning every node whose
//! box is farther than the best distance found so far. Distances are exact `f64` on the
//! mesh's own positions; the `f32` boxes of obvhs are widened by [`BOX_SLACK`] so that
//! rounding never prunes the true closest triangle.

use crate::geometry::bvh_blocks;
use crate::geometry::vertices;
use crate::geometry::{Feature, closest_point_on_triangle};
use glam::{DVec3, Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    aabb::Aabb,
    bvh2::{
        Bvh2,
        builder::{build_bvh2, build_bvh2_from_tris},
    },
    ray::{Ray, RayHit},
    triangle::Triangle,
};
use rayon::prelude::*;
use std::time::Duration;

/// Widening of the `f32` node boxes in the distance bound, in cube units.
pub const BOX_SLACK: f64 = 1e-6;

/// A BVH over the triangles of one mesh, for closest-point queries (rays: [`RayBvh`]).
pub struct ClosestBvh {
    bvh: Bvh2,
}

impl ClosestBvh {
    /// Builds the BVH of `triangles` over `positions` (block by block for a big mesh,
    /// which bounds the build's memory; ties go to the lowest index, so the closest points
    /// do not depend on the tree).
    pub fn build(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        if triangles.len() > BLOCKED_FACES {
            let bvh = bvh_blocks::build(triangles.len(), |i| {
                obvhs_triangle(positions, &triangles[i]).aabb()
            });
            return Self { bvh };
        }
        Self::whole(positions, triangles)
    }

    /// The tree over the whole mesh at once (obvhs's fast build from the triangles).
    fn whole(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        let tris = obvhs_triangles(positions, triangles);
        let bvh = if tris.is_empty() {
            Bvh2::default()
        } else {
            let mut build_time = Duration::ZERO;
            build_bvh2_from_tris(&tris, BvhBuildParams::fast_build(), &mut build_time)
        };
        Self { bvh }
    }

    /// The closest point of the mesh to `p`: triangle, point, squared distance and the
    /// feature it lies on; ties go to the lowest triangle index. `None` for an empty mesh.
    pub fn closest(
        &self,
        p: DVec3,
        positions: &[DVec3],
        triangles: &[[u32; 3]],
    ) -> Option<(u32, DVec3, f64, Feature)> {
        let nodes = &self.bvh.nodes;
        if nodes.is_empty() {
            return None;
        }
        let mut best: Option<(f64, u32, DVec3, Feature)> = None;
        let mut stack: Vec<(f64, u32)> = Vec::with_capacity(64);
        stack.push((0.0, 0));
        while let Some((bound, n)) = stack.pop() {
            if best.is_some_and(|(bd, ..)| bound > bd) {
                continue;
            }
            let node = &nodes[n as usize];
            if node.is_leaf() {
                for slot in node.first_index..node.first_index + node.prim_count {
                    let t = self.bvh.primitive_indices[slot as usize];
                    let [a, b, c] = vertices(positions, triangles[t as usize]);
                    let (q, d2, f) = closest_point_on_triangle(p, a, b, c);
                    let better = match best {
                        None => true,
                        Some((bd, bt, ..)) => d2 < bd || (d2 == bd && t < bt),
                    };
                    if better {
                        best = Some((d2, t, q, f));
                    }
                }
                continue;
            }
            let l = node.first_index;
            let (dl, dr) = (
                box_dist2(p, &nodes[l as usize]),
                box_dist2(p, &nodes[l as usize + 1]),
            );
            // Push the farther child first so the nearer one is searched first.
            if dl <= dr {
                stack.push((dr, l + 1));
                stack.push((dl, l));
            } else {
                stack.push((dl, l));
                stack.push((dr, l + 1));
            }
        }
        best.map(|(d2, t, q, f)| (t, q, d2, f))
    }
}

/// A BVH for casting rays: a compressed wide BVH (obvhs CWBVH, SIMD traversal) when many rays
/// will be cast, a binary BVH built the fastest way when the build would cost more than the
/// rays (few rays into a large mesh), built block by block when the mesh is big
/// ([`BLOCKED_FACES`]).
pub struct RayBvh {
    tree: RayTree,
}

/// The tree and the `f32` triangles its rays test.
enum RayTree {
    /// No triangles: every ray misses.
    Empty,
    Wide(obvhs::cwbvh::CwBvh, Vec<Triangle>),
    Binary(Bvh2, Vec<Triangle>),
    /// Built block by block for a big mesh: its triangles by reference into `f32`
    /// vertices, in the order of the tree's leaves (see [`Compact`]).
    Blocked(Bvh2, Compact),
}

/// A big mesh's triangles for the rays, at 12 bytes a face and 12 a vertex (not obvhs's 48
/// a face): the `f32` vertices and the faces in leaf order. A triangle made from them is
/// bit for bit the one obvhs would hold.
struct Compact {
    vertices: Vec<Vec3>,
    faces: Vec<[u32; 3]>,
}

impl Compact {
    #[inline]
    fn triangle(&self, slot: usize) -> Triangle {
        let [v0, v1, v2] = self.faces[slot].map(|v| Vec3A::from(self.vertices[v as usize]));
        Triangle { v0, v1, v2 }
    }
}

/// Meshes with more faces than this get the block-by-block ray tree when few rays are cast.
pub const BLOCKED_FACES: usize = 2 * bvh_blocks::BLOCK;

impl RayBvh {
    /// Builds the ray BVH of `triangles` over `positions`, for many rays.
    pub fn build(positions: &[DVec3], triangles: &[[u32; 3]]) -> Self {
        Self::build_for_rays(positions, triangles, u64::MAX)
    }

    /// Builds the ray BVH of `triangles` over `positions` for about `rays` rays: the wide
    /// tree when there are at least as many rays as triangles, else the binary one (its
    /// build is several times faster, which is what counts then), block by block for a mesh
    /// of more than [`BLOCKED_FACES`] triangles.
    ///
    /// The tree is built from the triangles' boxes (what obvhs's builders read of a
    /// triangle when they do not split it), and the `f32` triangles the rays test are made
    /// once the builder's scratch is freed, so the two are never held together.
    pub fn build_for_rays(positions: &[DVec3], triangles: &[[u32; 3]], rays: u64) -> Self {
        let tree = if triangles.is_empty() {
            RayTree::Empty
        } else if triangles.len() > BLOCKED_FACES && rays < triangles.len() as u64 {
            Self::blocked(positions, triangles)
        } else {
            Self::whole(positions, triangles, rays)
        };
        Self { tree }
    }

    /// The tree over the whole mesh at once: wide for at least as many rays as triangles.
    fn whole(positions: &[DVec3], triangles: &[[u32; 3]], rays: u64) -> RayTree {
        let boxes: Vec<Aabb> = triangles
            .par_iter()
            .map(|t| obvhs_triangle(positions, t).aabb())
            .collect();
        let mut build_time = Duration::ZERO;
        let fastest = BvhBuildParams::fastest_build();
        let fast = BvhBuildParams::fast_build();
        // Neither splits triangles, so the boxes are all the builders need.
        debug_assert!(!fastest.pre_split && !fast.pre_split);
        if rays < boxes.len() as u64 {
            let tree = build_bvh2(&boxes, fastest, &mut build_time);
            drop(boxes);
            RayTree::Binary(tree, obvhs_triangles(positions, triangles))
        } else {
            let tree = obvhs::cwbvh::builder::build_cwbvh(&boxes, fast, &mut build_time);
            drop(boxes);
            RayTree::Wide(tree, obvhs_triangles(positions, triangles))
        }
    }

    /// The first triangle hit by the ray `origin + t * dir`, `t` in `(tmin, tmax)`:
    /// the triangle index and `t`.
    pub fn ray_hit(&self, origin: DVec3, dir: DVec3, tmin: f32, tmax: f32) -> Option<(u32, f32)> {
        let ray = Ray::new(origin.as_vec3a(), dir.as_vec3a(), tmin, tmax);
        let mut hit = RayHit::none();
        let (found, prim) = match &self.tree {
            RayTree::Empty => return None,
            RayTree::Blocked(b, c) => {
                let found = b.ray_traverse(ray, &mut hit, |r, slot| c.triangle(slot).intersect(r));
                (found, &b.primitive_indices)
            }
            RayTree::Wide(b, tris) => {
                let prim = &b.primitive_indices;
                let found =
                    b.ray_traverse(ray, &mut hit, |r, id| tris[prim[id] as usize].intersect(r));
                (found, prim)
            }
            RayTree::Binary(b, tris) => {
                let prim = &b.primitive_indices;
                let found =
                    b.ray_traverse(ray, &mut hit, |r, id| tris[prim[id] as usize].intersect(r));
                (found, prim)
            }
        };
        found.then(|| (prim[hit.primitive_id as usize], hit.t))
    }

    /// The block-by-block tree of a big mesh, with its triangles compact in leaf order.
    fn blocked(positions: &[DVec3], triangles: &[[u32; 3]]) -> RayTree {
        let bvh = bvh_blocks::build(triangles.len(), |i| {
            obvhs_triangle(positions, &triangles[i]).aabb()
        });
        let vertices = positions.par_iter().map(|p| p.as_vec3()).collect();
        let faces = bvh
            .primitive_indices
            .par_iter()
            .map(|&t| triangles[t as usize])
            .collect();
        RayTree::Blocked(bvh, Compact { vertices, faces })
    }
}

/// The mesh's triangles as obvhs primitives (`f32`).
fn obvhs_triangles(positions: &[DVec3], triangles: &[[u32; 3]]) -> Vec<Triangle> {
    triangles
        .par_iter()
        .map(|t| obvhs_triangle(positions, t))
        .collect()
}

/// One triangle as an obvhs primitive (`f32`).
#[inline]
fn obvhs_triangle(positions: &[DVec3], t: &[u32; 3]) -> Triangle {
    let [v0, v1, v2] = t.map(|v| positions[v as usize].as_vec3a());
    Triangle { v0, v1, v2 }
}

fn box_dist2(p: DVec3, node: &obvhs::bvh2::node::Bvh2Node) -> f64 {
    let a = node.aabb();
    let lo: Vec3A = a.min;
    let hi: Vec3A = a.max;
    let lo = lo.as_dvec3() - DVec3::splat(BOX_SLACK);
    let hi = hi.as_dvec3() + DVec3::splat(BOX_SLACK);
    let d = (lo - p).max(p - hi).max(DVec3::ZERO);
    d.length_squared()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic numbers uniform in `[-0.5, 0.5)`.
    fn uniform(mut seed: u64) -> impl FnMut() -> f64 {
        move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        }
    }

    /// A bumpy grid of `2 n^2` triangles over the unit square.
    fn bumpy_grid(n: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let mut pos = Vec::new();
        for y in 0..=n {
            for x in 0..=n {
                let (fx, fy) = (x as f64 / n as f64 - 0.5, y as f64 / n as f64 - 0.5);
                pos.push(DVec3::new(
                    fx,
                    fy,
                    0.1 * (7.0 * fx).sin() * (5.0 * fy).cos(),
                ));
            }
        }
        let mut tris = Vec::new();
        for y in 0..n {
            for x in 0..n {
                let v = y * (n + 1) + x;
                tris.push([v, v + 1, v + n + 2]);
                tris.push([v, v + n + 2, v + n + 1]);
            }
        }
        (pos, tris)
    }

    #[test]
    fn the_blocked_ray_tree_meets_what_the_whole_tree_meets() {
        let (pos, tris) = bumpy_grid(300);
        assert!(tris.len() > BLOCKED_FACES);
        let whole = RayBvh {
            tree: RayBvh::whole(&pos, &tris, 0),
        };
        let blocked = RayBvh::build_for_rays(&pos, &tris, 1000);
        assert!(matches!(whole.tree, RayTree::Binary(..)));
        assert!(matches!(blocked.tree, RayTree::Blocked(..)));
        let mut r = uniform(3);
        let (mut met, mut same) = (0, 0);
        for _ in 0..20_000 {
            let o = DVec3::new(r(), r(), 0.3 * r());
            let d = DVec3::new(r(), r(), r()).normalize();
            let (a, b) = (
                whole.ray_hit(o, d, 0.0, 4.0),
                blocked.ray_hit(o, d, 0.0, 4.0),
            );
            assert_eq!(
                a.map(|h| h.1),
                b.map(|h| h.1),
                "the same distance from {o} along {d}"
            );
            met += usize::from(a.is_some());
            same += usize::from(a == b);
        }
        assert!(met > 5_000, "{met}");
        // Different faces only where two are met at exactly the same distance.
        assert!(same + met / 1000 >= 20_000, "{same} of 20000 the same");
    }

    #[test]
    fn the_blocked_closest_tree_finds_what_the_whole_tree_finds() {
        let (pos, tris) = bumpy_grid(300);
        let (whole, blocked) = (
            ClosestBvh::whole(&pos, &tris),
            ClosestBvh::build(&pos, &tris),
        );
        // Two different trees (obvhs collapses to 8 per leaf, the blocks to 4).
        assert_ne!(blocked.bvh.nodes.len(), whole.bvh.nodes.len());
        let mut r = uniform(9);
        for _ in 0..3000 {
            let p = DVec3::new(r(), r(), 0.4 * r());
            let (a, b) = (
                whole.closest(p, &pos, &tris),
                blocked.closest(p, &pos, &tris),
            );
            assert_eq!(a, b, "at {p}");
        }
    }

    #[test]
    fn closest_matches_brute_force() {
        let (pos, tris) = bumpy_grid(12);
        let bvh = ClosestBvh::build(&pos, &tris);
        let mut r = uniform(1);
        for _ in 0..200 {
            let p = DVec3::new(r(), r(), r());
            let (t, _, d2, _) = bvh.closest(p, &pos, &tris).unwrap();
            let mut bd = f64::INFINITY;
            let mut bt = 0;
            for (i, tri) in tris.iter().enumerate() {
                let [a, b, c] = vertices(&pos, *tri);
                let (_, d, _) = closest_point_on_triangle(p, a, b, c);
                if d < bd {
                    bd = d;
                    bt = i as u32;
                }
            }
            assert_eq!(d2, bd);
            assert_eq!(t, bt);
        }
        let rays = RayBvh::build(&pos, &tris);
        let hit = rays.ray_hit(
            DVec3::new(0.01, 0.02, 1.0),
            DVec3::new(0.0, 0.0, -1.0),
            0.0,
            10.0,
        );
        // Straight down onto the grid near its centre: hit at t = 1 - height there.
        let (t, dist) = hit.expect("the grid is below the origin");
        let [a, b, c] = vertices(&pos, tris[t as usize]);
        let z = 1.0 - dist as f64;
        let q = DVec3::new(0.01, 0.02, z);
        let (_, d2, _) = closest_point_on_triangle(q, a, b, c);
        assert!(d2 < 1e-10, "the hit point lies on the triangle hit ({d2})");
        assert!(
            rays.ray_hit(DVec3::new(0.0, 0.0, 1.0), DVec3::Z, 0.0, 10.0)
                .is_none()
        );
    }
}
