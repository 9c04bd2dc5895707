//! Closest point on a triangle to a point, with the feature (vertex, edge, face) it lies on.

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
#[inline]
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
        return (q, (p - q).length_squared(), Feature::Face);
    }
    degenerate(p, a, b, c)
}

/// Closest point for a triangle whose area is (numerically) zero: the best of its edges.
fn degenerate(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, f64, Feature) {
    let verts = [a, b, c];
    let mut best = (a, (p - a).length_squared(), Feature::Vertex(0));
    for i in 0..3 {
        let s = verts[i];
        let e = verts[(i + 1) % 3];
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

#[cfg(test)]
mod tests {
    use super::*;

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
}
