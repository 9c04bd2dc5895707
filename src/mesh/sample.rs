//! Area-weighted random points on a mesh's surface, and the seeded generator they come from.
//!
//! Every random stream is seeded from names (the shape id and the set), never from the
//! thread count, rank or run: the same shape gives the same points everywhere. The
//! generator is xoshiro256++ (Blackman and Vigna) seeded with the SHA-256 of the names;
//! a triangle is chosen with probability proportional to its area (binary search in the
//! cumulative areas), and a point in it uniformly (`sqrt` parametrisation).

use crate::geometry::vertices;
use glam::DVec3;
use sha2::{Digest, Sha256};

/// A seeded pseudo-random generator (xoshiro256++).
#[derive(Clone, Debug)]
pub struct Rng {
    s: [u64; 4],
}

impl Rng {
    /// A generator seeded with the SHA-256 of `names` (each followed by a zero byte).
    pub fn from_names(names: &[&str]) -> Self {
        let mut h = Sha256::new();
        for n in names {
            h.update(n.as_bytes());
            h.update([0u8]);
        }
        let d = h.finalize();
        let word = |i: usize| u64::from_le_bytes(d[8 * i..8 * i + 8].try_into().expect("8 bytes"));
        let mut s = [word(0), word(1), word(2), word(3)];
        if s == [0; 4] {
            s[0] = 1; // xoshiro's one forbidden state; SHA-256 will not give it, but be sure
        }
        Self { s }
    }

    /// The next 64 random bits.
    #[inline]
    pub fn next_u64(&mut self) -> u64 {
        let s = &mut self.s;
        let out = (s[0].wrapping_add(s[3])).rotate_left(23).wrapping_add(s[0]);
        let t = s[1] << 17;
        s[2] ^= s[0];
        s[3] ^= s[1];
        s[1] ^= s[2];
        s[0] ^= s[3];
        s[2] ^= t;
        s[3] = s[3].rotate_left(45);
        out
    }

    /// Uniform in `[0, 1)`, 53 random bits.
    #[inline]
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller; one value per call, so the stream never depends on
    /// how many values were asked for before).
    #[inline]
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln is finite
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// Points on a mesh's surface with the triangle each lies on.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SurfacePoints {
    /// Positions, in the mesh's coordinates.
    pub points: Vec<DVec3>,
    /// Index of the triangle each point lies on.
    pub faces: Vec<u32>,
}

/// Draws points on a mesh with probability proportional to area.
#[derive(Clone, Debug)]
pub struct AreaSampler<'a> {
    positions: &'a [DVec3],
    triangles: &'a [[u32; 3]],
    /// `cumulative[t]`: the summed areas of triangles `0..=t`.
    cumulative: Vec<f64>,
}

impl<'a> AreaSampler<'a> {
    /// A sampler over `triangles` of `positions`.
    pub fn new(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Self {
        let mut sum = 0.0;
        let cumulative = triangles
            .iter()
            .map(|t| {
                let [a, b, c] = vertices(positions, *t);
                sum += 0.5 * (b - a).cross(c - a).length();
                sum
            })
            .collect();
        Self {
            positions,
            triangles,
            cumulative,
        }
    }

    /// The total area.
    pub fn area(&self) -> f64 {
        self.cumulative.last().copied().unwrap_or(0.0)
    }

    /// One point: a triangle by area, then a uniform point in it. None when the mesh has
    /// no area.
    #[inline]
    pub fn point(&self, rng: &mut Rng) -> Option<(DVec3, u32)> {
        let total = self.area();
        if total.is_nan() || total <= 0.0 {
            return None;
        }
        let x = rng.uniform() * total;
        // The first triangle whose cumulative area exceeds x (a zero-area triangle has an
        // empty interval and is never chosen).
        let t = self
            .cumulative
            .partition_point(|&c| c <= x)
            .min(self.triangles.len() - 1);
        let [a, b, c] = vertices(self.positions, self.triangles[t]);
        let r = rng.uniform().sqrt();
        let s = rng.uniform();
        let p = a * (1.0 - r) + b * (r * (1.0 - s)) + c * (r * s);
        Some((p, t as u32))
    }

    /// `n` points drawn from `rng` (none when the mesh has no area).
    pub fn sample(&self, n: usize, rng: &mut Rng) -> SurfacePoints {
        let mut out = SurfacePoints {
            points: Vec::with_capacity(n),
            faces: Vec::with_capacity(n),
        };
        for _ in 0..n {
            let Some((p, t)) = self.point(rng) else {
                break;
            };
            out.points.push(p);
            out.faces.push(t);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeded_by_names_only() {
        let a: Vec<u64> = {
            let mut r = Rng::from_names(&["spot.obj", "300"]);
            (0..4).map(|_| r.next_u64()).collect()
        };
        let mut r = Rng::from_names(&["spot.obj", "300"]);
        assert_eq!(a, (0..4).map(|_| r.next_u64()).collect::<Vec<_>>());
        let mut other = Rng::from_names(&["spot.obj", "3000"]);
        assert_ne!(a[0], other.next_u64());
        // "ab" + "c" and "a" + "bc" are different seeds.
        let mut x = Rng::from_names(&["ab", "c"]);
        let mut y = Rng::from_names(&["a", "bc"]);
        assert_ne!(x.next_u64(), y.next_u64());
    }

    #[test]
    fn uniform_and_normal_moments() {
        let mut r = Rng::from_names(&["moments"]);
        let n = 200_000;
        let u: Vec<f64> = (0..n).map(|_| r.uniform()).collect();
        assert!(u.iter().all(|&x| (0.0..1.0).contains(&x)));
        let mean = u.iter().sum::<f64>() / n as f64;
        assert!((mean - 0.5).abs() < 0.005, "{mean}");
        let g: Vec<f64> = (0..n).map(|_| r.normal()).collect();
        let m = g.iter().sum::<f64>() / n as f64;
        let var = g.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n as f64;
        assert!(m.abs() < 0.01 && (var - 1.0).abs() < 0.02, "{m} {var}");
    }

    #[test]
    fn points_lie_on_their_triangle_and_follow_area() {
        // Two triangles with areas 1 : 9 (the second has sides three times as long).
        let p = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.1, 0.0, 0.0),
            DVec3::new(0.0, 0.1, 0.0),
            DVec3::new(0.0, 0.0, 0.2),
            DVec3::new(0.3, 0.0, 0.2),
            DVec3::new(0.0, 0.3, 0.2),
        ];
        let tris = [[0, 1, 2], [3, 4, 5]];
        let s = AreaSampler::new(&p, &tris);
        let mut rng = Rng::from_names(&["two triangles"]);
        let pts = s.sample(50_000, &mut rng);
        let mut counts = [0f64; 2];
        for (q, &f) in pts.points.iter().zip(&pts.faces) {
            counts[f as usize] += 1.0;
            let [a, b, c] = vertices(&p, tris[f as usize]);
            let (_, d2, _) = crate::geometry::closest_point_on_triangle(*q, a, b, c);
            assert!(d2.sqrt() < 1e-12);
        }
        let n = counts[0] + counts[1];
        let expect = [n * 0.1, n * 0.9];
        let chi2: f64 = (0..2)
            .map(|i| (counts[i] - expect[i]).powi(2) / expect[i])
            .sum();
        assert!(chi2 < 10.83, "chi-square {chi2} (1 dof, p = 0.001)");
        assert!(
            AreaSampler::new(&p, &[])
                .sample(3, &mut rng)
                .points
                .is_empty()
        );
    }
}
