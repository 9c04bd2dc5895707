//! Closest point on a triangle to a point, with the feature (vertex, edge, face) it lies on.

use crate::geometry::exact::Expansion;
use glam::DVec3;

/// The part of a triangle a closest point lies on.
///
/// Vertices are numbered 0, 1, 2 as given; edge `i` runs from vertex `i` to
/// vertex `(i + 1) % 3`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Feature {
    /// The closest point is vertex `i`.
    Vertex(u8),
    /// The closest point is inside edge `i` (from vertex `i` to `(i + 1) % 3`).
    Edge(u8),
    /// The closest point is inside the face.
    Face,
}

/// Closest point on triangle `(a, b, c)` to `p`, the squared distance, and the feature
/// it lies on.
///
/// Ericson's Voronoi-region method ("Real-Time Collision Detection", 5.1.5): the region
/// tests are exact sign tests on dot products, so the feature is the true one except for
/// points within rounding of a region boundary, where the neighbouring features give the
/// same sign anyway. Degenerate triangles fall back to the closest of their edges.
#[inline(always)]
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, ap.length_squared(), Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, bp.length_squared(), Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let denom = d1 - d3;
        if denom > 0.0 {
            let q = a + ab * (d1 / denom);
            return (q, (p - q).length_squared(), Feature::Edge(0));
        }
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, cp.length_squared(), Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let denom = d2 - d6;
        if denom > 0.0 {
            let q = a + ac * (d2 / denom);
            return (q, (p - q).length_squared(), Feature::Edge(2));
        }
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let denom = (d4 - d3) + (d5 - d6);
        if denom > 0.0 {
            let q = b + (c - b) * ((d4 - d3) / denom);
            return (q, (p - q).length_squared(), Feature::Edge(1));
        }
    }
    let sum = va + vb + vc;
    if sum > 0.0 && va >= 0.0 && vb >= 0.0 && vc >= 0.0 {
        let v = vb / sum;
        let w = vc / sum;
        let q = a + ab * v + ac * w;
        let face = (q, (p - q).length_squared(), Feature::Face);
        if face_is_ill_conditioned(sum, [ab, ac], [ap, bp, cp]) {
            // A sliver: `v` and `w` may be far off, but `q` is still a point of the
            // triangle, so when the edges' closest point is clearly nearer (more than
            // rounding could make it), it is the closest.
            let edges = degenerate(p, a, b, c);
            return if edges.1 < face.1 * (1.0 - 1e-6) {
                edges
            } else {
                face
            };
        }
        return face;
    }
    degenerate(p, a, b, c)
}

/// True when the face region's barycentric weights may be off by more than a billionth:
/// `sum` (twice the squared area, up to rounding, from `va + vb + vc`) is within 10^9 times
/// a bound on its rounding error. Each of `va`, `vb`, `vc` is a difference of products of
/// dot products, within about `16 ε |ab| |ac| |xp| |yp|` of its exact value (`ε = 2^-53`);
/// `96 ε (|ab|² + |ac|²)(|ap|² + |bp|² + |cp|²)` bounds their sum. Only slivers (and points
/// very far from a small triangle) come here.
#[inline]
fn face_is_ill_conditioned(sum: f64, [ab, ac]: [DVec3; 2], [ap, bp, cp]: [DVec3; 3]) -> bool {
    const EPS: f64 = f64::EPSILON * 0.5;
    let sides = ab.length_squared() + ac.length_squared();
    let reach = ap.length_squared() + bp.length_squared() + cp.length_squared();
    sum <= 1e9 * 96.0 * EPS * sides * reach
}

/// Closest point for a triangle whose area is (numerically) zero: the best of its edges.
///
/// Inlined around the out-of-line search, which takes a fresh array of the points and
/// returns only the feature and the edge's parameter (two registers). Points passed or
/// returned by value go through memory, and would make the callers' points stack slots
/// that their loads wait on, on the hot paths too.
#[inline(always)]
fn degenerate(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64, Feature) {
    let (f, t) = degenerate_feature(&[p, a, b, c]);
    let q = match f {
        Feature::Vertex(0) => a,
        Feature::Vertex(1) => b,
        Feature::Vertex(_) => c,
        Feature::Edge(i) => {
            let (s, e) = [(a, b), (b, c), (c, a)][i as usize];
            s + (e - s) * t
        }
        Feature::Face => unreachable!("a degenerate triangle's closest point is on an edge"),
    };
    (q, (p - q).length_squared(), f)
}

/// The feature of the closest point to `p` of a degenerate triangle `(a, b, c)`, and for an
/// edge its parameter `t` (the point `s + (e - s) t`, `s` and `e` the edge's ends): from them
/// [`degenerate`] rebuilds the same point and squared distance.
#[cold]
#[inline(never)]
fn degenerate_feature(&[p, a, b, c]: &[DVec3; 4]) -> (Feature, f64) {
    let verts = [a, b, c];
    let mut best = ((p - a).length_squared(), Feature::Vertex(0), 0.0);
    for i in 0..3 {
        let s = verts[i];
        let e = verts[(i + 1) % 3];
        let d = e - s;
        let len2 = d.length_squared();
        let (q, f, t) = if len2 > 0.0 {
            let t = ((p - s).dot(d) / len2).clamp(0.0, 1.0);
            if t <= 0.0 {
                (s, Feature::Vertex(i as u8), 0.0)
            } else if t >= 1.0 {
                (e, Feature::Vertex(((i + 1) % 3) as u8), 0.0)
            } else {
                (s + d * t, Feature::Edge(i as u8), t)
            }
        } else {
            (s, Feature::Vertex(i as u8), 0.0)
        };
        let d2 = (p - q).length_squared();
        if d2 < best.0 {
            best = (d2, f, t);
        }
    }
    (best.1, best.2)
}

/// The feature of triangle `(a, b, c)` that the exact closest point to `p` lies on, when
/// `f64` arithmetic can certify it: Ericson's region tests with a rigorous bound on the
/// rounding error of each (`None` when a test is within its bound, i.e. `p` is within
/// rounding of a region boundary; [`ExactDistance`] then decides).
///
/// Bounds, with `ε = 2^-53` and `M` the largest magnitude of the computed differences
/// `b - a`, `c - a`, `p - a`, `p - b`, `p - c`: each dot product `d_i` is within `32 ε M²`
/// of its exact value, `d4 - d3` and `d5 - d6` within `72 ε M²`, the products `va`, `vb`,
/// `vc` within `512 ε M⁴` (about twice the first-order bounds).
pub fn certified_feature(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<Feature> {
    const EPS: f64 = f64::EPSILON * 0.5;
    let (ab, ac, ap, bp, cp) = (b - a, c - a, p - a, p - b, p - c);
    let m = [ab, ac, ap, bp, cp]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs().max_element()));
    let (b2, b2d, b4) = (
        32.0 * EPS * m * m,
        72.0 * EPS * m * m,
        512.0 * EPS * m.powi(4),
    );
    if !b4.is_finite() {
        return None;
    }
    // Three-valued tests: Some(true) / Some(false) when certain.
    let le0 = |x: f64, bound: f64| {
        if x <= -bound {
            Some(true)
        } else if x > bound {
            Some(false)
        } else {
            None
        }
    };
    let ge0 = |x: f64, bound: f64| le0(-x, bound);
    let all = |tests: &[Option<bool>]| -> Option<bool> {
        if tests.contains(&Some(false)) {
            Some(false)
        } else if tests.iter().all(|&t| t == Some(true)) {
            Some(true)
        } else {
            None
        }
    };
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    let vc = d1 * d4 - d3 * d2;
    let vb = d5 * d2 - d1 * d6;
    let va = d3 * d6 - d5 * d4;
    let regions = [
        (Feature::Vertex(0), all(&[le0(d1, b2), le0(d2, b2)])),
        (Feature::Vertex(1), all(&[ge0(d3, b2), le0(d4 - d3, b2d)])),
        (
            Feature::Edge(0),
            all(&[le0(vc, b4), ge0(d1, b2), le0(d3, b2)]),
        ),
        (Feature::Vertex(2), all(&[ge0(d6, b2), le0(d5 - d6, b2d)])),
        (
            Feature::Edge(2),
            all(&[le0(vb, b4), ge0(d2, b2), le0(d6, b2)]),
        ),
        (
            Feature::Edge(1),
            all(&[le0(va, b4), ge0(d4 - d3, b2d), ge0(d5 - d6, b2d)]),
        ),
    ];
    for (feature, inside) in regions {
        if inside? {
            return Some(feature);
        }
    }
    // The face region: va, vb, vc > 0 certainly (the triangle is not degenerate).
    all(&[ge0(va, b4), ge0(vb, b4), ge0(vc, b4)])?.then_some(Feature::Face)
}

/// The exact squared distance from a point to a closed triangle, `num / den`, and the
/// feature the closest point lies on, decided exactly ([`Expansion`] arithmetic on the
/// `f64` inputs). Slow (hundreds of operations on expansions): for ties and near-ties
/// only.
#[derive(Clone, Debug)]
pub struct ExactDistance {
    /// The feature the exact closest point lies on (Ericson's regions, decided exactly;
    /// a point on a region boundary goes to the first region in his order, whose closest
    /// point is the same).
    pub feature: Feature,
    num: Expansion,
    den: Expansion,
}

type Vec3E = [Expansion; 3];

fn sub3(a: DVec3, b: DVec3) -> Vec3E {
    std::array::from_fn(|i| Expansion::diff(a[i], b[i]))
}

fn dot3(u: &Vec3E, v: &Vec3E) -> Expansion {
    u[0].mul(&v[0]).add(&u[1].mul(&v[1])).add(&u[2].mul(&v[2]))
}

fn cross3(u: &Vec3E, v: &Vec3E) -> Vec3E {
    std::array::from_fn(|i| {
        let (j, k) = ((i + 1) % 3, (i + 2) % 3);
        u[j].mul(&v[k]).sub(&u[k].mul(&v[j]))
    })
}

/// `|p - s|^2 - ((p - s) . e)^2 / |e|^2` as `|(p - s) x e|^2 / |e|^2`.
fn segment_interior(ps: &Vec3E, e: &Vec3E) -> (Expansion, Expansion) {
    let c = cross3(ps, e);
    (dot3(&c, &c), dot3(e, e))
}

fn point_dist(ps: &Vec3E) -> (Expansion, Expansion) {
    (dot3(ps, ps), Expansion::from(1.0))
}

impl ExactDistance {
    /// The exact distance from `p` to triangle `(a, b, c)`.
    pub fn of(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Self {
        use std::cmp::Ordering::{Equal, Greater, Less};
        let (ab, ac) = (sub3(b, a), sub3(c, a));
        let (ap, bp, cp) = (sub3(p, a), sub3(p, b), sub3(p, c));
        let n = cross3(&ab, &ac);
        if n.iter().all(|x| x.sign() == Equal) {
            return Self::degenerate(p, [a, b, c]);
        }
        let (d1, d2) = (dot3(&ab, &ap), dot3(&ac, &ap));
        let (d3, d4) = (dot3(&ab, &bp), dot3(&ac, &bp));
        let (d5, d6) = (dot3(&ab, &cp), dot3(&ac, &cp));
        let le0 = |x: &Expansion| x.sign() != Greater;
        let ge0 = |x: &Expansion| x.sign() != Less;
        let feature = if le0(&d1) && le0(&d2) {
            Feature::Vertex(0)
        } else if ge0(&d3) && le0(&d4.sub(&d3)) {
            Feature::Vertex(1)
        } else if le0(&d1.mul(&d4).sub(&d3.mul(&d2))) && ge0(&d1) && le0(&d3) {
            Feature::Edge(0)
        } else if ge0(&d6) && le0(&d5.sub(&d6)) {
            Feature::Vertex(2)
        } else if le0(&d5.mul(&d2).sub(&d1.mul(&d6))) && ge0(&d2) && le0(&d6) {
            Feature::Edge(2)
        } else if le0(&d3.mul(&d6).sub(&d5.mul(&d4))) && ge0(&d4.sub(&d3)) && ge0(&d5.sub(&d6)) {
            Feature::Edge(1)
        } else {
            Feature::Face
        };
        Self::on_feature(p, [a, b, c], feature)
    }

    /// The exact distance from `p` to `feature` of triangle `v` (the feature its closest
    /// point lies on, known already: from [`certified_feature`] or [`ExactDistance::of`]).
    pub fn on_feature(p: DVec3, v: [DVec3; 3], feature: Feature) -> Self {
        let (num, den) = match feature {
            Feature::Vertex(i) => point_dist(&sub3(p, v[i as usize])),
            Feature::Edge(i) => {
                let (s, e) = (v[i as usize], v[(i as usize + 1) % 3]);
                segment_interior(&sub3(p, s), &sub3(e, s))
            }
            Feature::Face => {
                // (n . (p - a))^2 / |n|^2.
                let n = cross3(&sub3(v[1], v[0]), &sub3(v[2], v[0]));
                let h = dot3(&n, &sub3(p, v[0]));
                (h.mul(&h), dot3(&n, &n))
            }
        };
        Self { feature, num, den }
    }

    /// A triangle of zero area (exactly): the closest of its edges.
    fn degenerate(p: DVec3, v: [DVec3; 3]) -> Self {
        let mut best: Option<Self> = None;
        for i in 0..3 {
            let (s, e) = (v[i], v[(i + 1) % 3]);
            let (ps, es) = (sub3(p, s), sub3(e, s));
            let t = dot3(&ps, &es);
            let len2 = dot3(&es, &es);
            let cand = if t.sign() != std::cmp::Ordering::Greater {
                let (num, den) = point_dist(&ps);
                Self {
                    feature: Feature::Vertex(i as u8),
                    num,
                    den,
                }
            } else if t.sub(&len2).sign() != std::cmp::Ordering::Less {
                let (num, den) = point_dist(&sub3(p, e));
                let feature = Feature::Vertex(((i + 1) % 3) as u8);
                Self { feature, num, den }
            } else {
                let (num, den) = segment_interior(&ps, &es);
                Self {
                    feature: Feature::Edge(i as u8),
                    num,
                    den,
                }
            };
            if best.as_ref().is_none_or(|b| cand.compare(b).is_lt()) {
                best = Some(cand);
            }
        }
        best.expect("three edges")
    }

    /// Compares two exact distances.
    pub fn compare(&self, other: &Self) -> std::cmp::Ordering {
        self.num
            .mul(&other.den)
            .sub(&other.num.mul(&self.den))
            .sign()
    }
}

/// The exact side of `p` relative to `n` at the exact closest point `q` on `feature` of
/// triangle `v`: the sign of `n . (p - q)`, with `n` taken exactly as given (its `f64`
/// components) for a vertex or an edge, and the exact normal `(b - a) x (c - a)` for the
/// face. `Equal` when `p - q` is perpendicular to `n`, or `p` is on the feature.
pub fn exact_side(p: DVec3, v: [DVec3; 3], feature: Feature, n: DVec3) -> std::cmp::Ordering {
    let nx: Vec3E = std::array::from_fn(|i| Expansion::from(n[i]));
    match feature {
        Feature::Vertex(i) => dot3(&nx, &sub3(p, v[i as usize])).sign(),
        Feature::Edge(i) => {
            let (s, e) = (v[i as usize], v[(i as usize + 1) % 3]);
            let (ps, es) = (sub3(p, s), sub3(e, s));
            // n . (p - s) |e|^2 - (n . e) ((p - s) . e), over |e|^2 > 0.
            dot3(&nx, &ps)
                .mul(&dot3(&es, &es))
                .sub(&dot3(&nx, &es).mul(&dot3(&ps, &es)))
                .sign()
        }
        Feature::Face => {
            let normal = cross3(&sub3(v[1], v[0]), &sub3(v[2], v[0]));
            dot3(&normal, &sub3(p, v[0])).sign()
        }
    }
}

impl ExactDistance {
    /// True iff the distance is exactly zero.
    pub fn is_zero(&self) -> bool {
        self.num.sign() == std::cmp::Ordering::Equal
    }

    /// The distance, rounded (from the exact square).
    pub fn approx(&self) -> f64 {
        (self.num.approx() / self.den.approx()).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_needle_s_closest_point_is_its_true_one() {
        // Three nearly collinear vertices along y = z (x off by f32 units in the last
        // place): the face region's weights come from cancellation.
        let a = DVec3::new(-0.2500000298023224, -0.5, -0.5);
        let b = DVec3::new(-0.25, 0.0, 0.0);
        let c = DVec3::new(-0.2499999850988388, 0.5, 0.5);
        for p in [
            DVec3::new(-0.25, 0.25, 0.0),
            DVec3::new(-0.3, -0.1, 0.2),
            DVec3::new(0.1, 0.4, 0.3),
        ] {
            let (_, d2, _) = closest_point_on_triangle(p, a, b, c);
            let (d, exact) = (d2.sqrt(), ExactDistance::of(p, a, b, c).approx());
            assert!(
                (d - exact).abs() <= 1e-12 * exact,
                "{p}: {d} vs exact {exact}"
            );
        }
    }

    const A: DVec3 = DVec3::new(0.0, 0.0, 0.0);
    const B: DVec3 = DVec3::new(1.0, 0.0, 0.0);
    const C: DVec3 = DVec3::new(0.0, 1.0, 0.0);

    #[test]
    fn regions() {
        let cases = [
            (
                DVec3::new(0.2, 0.2, 1.0),
                Feature::Face,
                DVec3::new(0.2, 0.2, 0.0),
            ),
            (DVec3::new(-1.0, -1.0, 0.5), Feature::Vertex(0), A),
            (DVec3::new(2.0, -0.5, 0.0), Feature::Vertex(1), B),
            (DVec3::new(-0.5, 2.0, 0.0), Feature::Vertex(2), C),
            (
                DVec3::new(0.5, -1.0, 0.0),
                Feature::Edge(0),
                DVec3::new(0.5, 0.0, 0.0),
            ),
            (
                DVec3::new(1.0, 1.0, 0.0),
                Feature::Edge(1),
                DVec3::new(0.5, 0.5, 0.0),
            ),
            (
                DVec3::new(-1.0, 0.5, 0.0),
                Feature::Edge(2),
                DVec3::new(0.0, 0.5, 0.0),
            ),
        ];
        for (p, f, q) in cases {
            let (got, d2, feat) = closest_point_on_triangle(p, A, B, C);
            assert_eq!(feat, f, "feature for {p}");
            assert!((got - q).length() < 1e-12, "point for {p}: {got} vs {q}");
            assert!((d2 - (p - q).length_squared()).abs() < 1e-12);
        }
    }

    #[test]
    fn matches_dense_sampling() {
        // Compare against a brute-force minimum over a fine barycentric grid.
        let a = DVec3::new(0.1, -0.3, 0.2);
        let b = DVec3::new(0.9, 0.1, -0.4);
        let c = DVec3::new(-0.2, 0.8, 0.5);
        let n = 300;
        for p in [
            DVec3::new(0.3, 0.3, 0.9),
            DVec3::new(-1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(0.4, -0.8, 0.0),
        ] {
            let (_, d2, _) = closest_point_on_triangle(p, a, b, c);
            let mut best = f64::INFINITY;
            for i in 0..=n {
                for j in 0..=(n - i) {
                    let u = i as f64 / n as f64;
                    let v = j as f64 / n as f64;
                    let q = a + (b - a) * u + (c - a) * v;
                    best = best.min((p - q).length_squared());
                }
            }
            assert!(d2 <= best + 1e-12);
            assert!(best.sqrt() - d2.sqrt() < 5e-3);
        }
    }

    #[test]
    fn degenerate_triangle() {
        let (q, d2, f) =
            closest_point_on_triangle(DVec3::new(0.5, 1.0, 0.0), A, B, DVec3::new(2.0, 0.0, 0.0));
        assert!((q - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-12);
        assert!((d2 - 1.0).abs() < 1e-12);
        assert!(matches!(f, Feature::Edge(_)));
    }

    /// The search over the edges, returning the point itself (what `degenerate` did before it
    /// rebuilt the point from the feature and parameter).
    fn edges_directly(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64, Feature) {
        let verts = [a, b, c];
        let mut best = (a, (p - a).length_squared(), Feature::Vertex(0));
        for i in 0..3 {
            let (s, e) = (verts[i], verts[(i + 1) % 3]);
            let d = e - s;
            let len2 = d.length_squared();
            let (q, f) = if len2 > 0.0 {
                let t = ((p - s).dot(d) / len2).clamp(0.0, 1.0);
                if t <= 0.0 {
                    (s, Feature::Vertex(i as u8))
                } else if t >= 1.0 {
                    (e, Feature::Vertex(((i + 1) % 3) as u8))
                } else {
                    (s + d * t, Feature::Edge(i as u8))
                }
            } else {
                (s, Feature::Vertex(i as u8))
            };
            let d2 = (p - q).length_squared();
            if d2 < best.1 {
                best = (q, d2, f);
            }
        }
        best
    }

    #[test]
    fn a_degenerate_triangle_s_point_is_rebuilt_bit_for_bit_on_every_edge() {
        // Collinear triangles in every vertex order, and ones with repeated vertices; points
        // all around them, so that every edge and vertex is the closest somewhere.
        let (u, v, w) = (
            DVec3::new(0.1, 0.2, 0.3),
            DVec3::new(0.7, -0.1, 0.9),
            DVec3::new(1.3, -0.4, 1.5),
        );
        let orders = [
            [u, v, w],
            [v, w, u],
            [w, u, v],
            [u, w, v],
            [u, u, w],
            [u, w, w],
            [v, v, v],
        ];
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 4.0 - 1.5
        };
        let mut features = std::collections::HashSet::new();
        for [a, b, c] in orders {
            for _ in 0..2000 {
                let p = DVec3::new(next(), next(), next());
                let (q, d2, f) = degenerate(p, a, b, c);
                let (q0, d0, f0) = edges_directly(p, a, b, c);
                assert_eq!(f, f0, "{p} to {a} {b} {c}");
                assert_eq!(
                    q.to_array().map(f64::to_bits),
                    q0.to_array().map(f64::to_bits)
                );
                assert_eq!(d2.to_bits(), d0.to_bits());
                features.insert(f);
            }
        }
        for f in [Feature::Edge(0), Feature::Edge(1), Feature::Edge(2)] {
            assert!(features.contains(&f), "{f:?} never closest");
        }
    }
}
