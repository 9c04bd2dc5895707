//! Rays from both sides of sampled faces, and from scene viewpoints: what each one meets.
//!
//! A face side casts `k` rays from points spread over the face (kept away from its edges),
//! in cosine-weighted directions over that side's hemisphere, each pair of (point,
//! direction) stratified and turned by a hash of the face, so neighbouring faces look in
//! different directions. A ray meets nothing (it leaves the bounding sphere), or a face from
//! its front or from its back (as loaded), or a face at a grazing angle (no evidence). All
//! of it is a pure function of the mesh, so results do not depend on the thread count.

use crate::geometry::bvh::RayBvh;
use glam::DVec3;
use rayon::prelude::*;

/// Rays meeting a face closer than this to its plane (|cos| below it) tell nothing.
pub const GRAZING_COS: f64 = 0.05;

/// Rays start this far off the face (the mesh is in a unit frame).
const OFFSET: f64 = 1e-6;

/// What one ray met, packed into 32 bits: the kind in the top two bits, the face below.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Hit(u32);

const KIND_SHIFT: u32 = 30;
const FACE_MASK: u32 = (1 << KIND_SHIFT) - 1;

impl Hit {
    /// Nothing was met: the ray left the bounding sphere.
    pub const ESCAPE: Hit = Hit(1 << KIND_SHIFT);
    /// A face met at a grazing angle, or a ray that was not cast.
    pub const NOTHING: Hit = Hit(0);

    /// Face `f` met from its front (`front`) or back, as loaded.
    pub fn face(f: u32, front: bool) -> Hit {
        debug_assert!(f <= FACE_MASK);
        Hit((if front { 2 } else { 3 } << KIND_SHIFT) | f)
    }

    /// The face met and whether from its front, when a face was met.
    pub fn met(self) -> Option<(u32, bool)> {
        match self.0 >> KIND_SHIFT {
            2 => Some((self.0 & FACE_MASK, true)),
            3 => Some((self.0 & FACE_MASK, false)),
            _ => None,
        }
    }

    /// True when the ray left the bounding sphere.
    pub fn escaped(self) -> bool {
        self == Hit::ESCAPE
    }
}

/// The largest face count [`Hit`] can name.
pub const MAX_FACES: usize = FACE_MASK as usize;

/// The mesh rays are cast against: positions in a unit frame, triangles, the ray BVH.
pub struct Scene<'a> {
    /// Positions (bounding box centred, longest side 1).
    pub pos: &'a [DVec3],
    /// Triangles.
    pub tris: &'a [[u32; 3]],
    /// The ray BVH.
    pub bvh: &'a RayBvh,
}

impl Scene<'_> {
    /// The unit geometric normal of face `f` as loaded (zero for a degenerate face), made
    /// when needed rather than held (24 bytes a face of a big mesh).
    pub fn normal(&self, f: u32) -> DVec3 {
        let [a, b, c] = self.tris[f as usize].map(|v| self.pos[v as usize]);
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// What the ray from `origin` along unit `dir` meets first.
    pub fn cast(&self, origin: DVec3, dir: DVec3) -> Hit {
        match self.bvh.ray_hit(origin, dir, 0.0, 4.0) {
            None => Hit::ESCAPE,
            Some((g, _)) => {
                let cos = self.normal(g).dot(-dir);
                if cos.abs() < GRAZING_COS {
                    Hit::NOTHING
                } else {
                    Hit::face(g, cos > 0.0)
                }
            }
        }
    }
}

/// Rays from both sides of each face of `faces`, `k` per side: `faces.len() * 2 * k` hits,
/// face by face, the front side's `k` first.
pub fn from_faces(scene: &Scene, faces: &[u32], k: u32) -> Vec<Hit> {
    let k = k as usize;
    let mut hits = vec![Hit::NOTHING; faces.len() * 2 * k];
    hits.par_chunks_mut(2 * k)
        .zip(faces.par_iter())
        .for_each(|(out, &f)| face_rays(scene, f, k, out));
    hits
}

fn face_rays(scene: &Scene, f: u32, k: usize, out: &mut [Hit]) {
    let n = scene.normal(f);
    if n == DVec3::ZERO {
        return;
    }
    let [a, b, c] = scene.tris[f as usize].map(|v| scene.pos[v as usize]);
    let (u, v) = basis(n);
    let h = hash(f);
    for side in 0..2 {
        let sign = if side == 0 { 1.0 } else { -1.0 };
        for i in 0..k {
            let r1 = (i as f64 + frac(h, 0)) / k as f64;
            let r2 = frac(h.wrapping_add(i as u64 * 0x9E37_79B9_7F4A_7C15), side + 1);
            // Cosine-weighted direction about the side's normal.
            let (rad, phi) = (r1.sqrt(), std::f64::consts::TAU * r2);
            let local = DVec3::new(rad * phi.cos(), rad * phi.sin(), (1.0 - r1).max(0.0).sqrt());
            let dir = (u * local.x + v * local.y + n * (local.z * sign)).normalize();
            // A point of the face away from its edges (barycentric, shrunk to 80%).
            let s = frac(h.rotate_left(17).wrapping_add(i as u64), side + 3).sqrt();
            let t = frac(h.rotate_left(31).wrapping_add(i as u64), side + 5);
            let w = [1.0 - s, s * (1.0 - t), s * t].map(|x| 0.8 * x + 0.2 / 3.0);
            let p = a * w[0] + b * w[1] + c * w[2] + n * (OFFSET * sign);
            out[side * k + i] = scene.cast(p, dir);
        }
    }
}

/// Rays from `point` over the whole sphere along `dirs`.
pub fn from_point(scene: &Scene, point: DVec3, dirs: &[DVec3]) -> Vec<Hit> {
    dirs.iter().map(|&d| scene.cast(point, d)).collect()
}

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

/// Two unit vectors completing `d` to an orthonormal basis.
fn basis(d: DVec3) -> (DVec3, DVec3) {
    let a = if d.x.abs() < 0.9 { DVec3::X } else { DVec3::Y };
    let u = d.cross(a).normalize();
    (u, d.cross(u))
}

/// A well-mixed 64-bit hash of a face index (splitmix64).
fn hash(f: u32) -> u64 {
    mix(f as u64)
}

/// The splitmix64 step.
fn mix(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A number in [0, 1) from `h`, a different one for each `salt`.
fn frac(h: u64, salt: usize) -> f64 {
    let z = mix(h ^ (salt as u64 + 1).wrapping_mul(0xD6E8_FEB8_6659_FD93));
    (z >> 11) as f64 / (1u64 << 53) as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hits_pack_face_and_side() {
        assert_eq!(Hit::face(12345, true).met(), Some((12345, true)));
        assert_eq!(Hit::face(7, false).met(), Some((7, false)));
        assert!(Hit::ESCAPE.escaped() && Hit::ESCAPE.met().is_none());
        assert!(!Hit::NOTHING.escaped() && Hit::NOTHING.met().is_none());
    }

    #[test]
    fn a_lone_triangle_sees_out_on_both_sides() {
        let pos = [
            DVec3::new(-0.5, -0.5, 0.0),
            DVec3::new(0.5, -0.5, 0.0),
            DVec3::new(0.0, 0.5, 0.0),
        ];
        let tris = [[0, 1, 2]];
        let bvh = RayBvh::build(&pos, &tris);
        let scene = Scene {
            pos: &pos,
            tris: &tris,
            bvh: &bvh,
        };
        let hits = from_faces(&scene, &[0], 8);
        assert_eq!(hits.len(), 16);
        assert!(hits.iter().all(|h| h.escaped()), "{hits:?}");
    }

    #[test]
    fn directions_cover_the_hemisphere() {
        let fib = fibonacci_sphere(64);
        assert!(fib.iter().all(|v| (v.length() - 1.0).abs() < 1e-12));
        let mean: DVec3 = fib.iter().copied().sum::<DVec3>() / 64.0;
        assert!(mean.length() < 0.05);
    }
}
