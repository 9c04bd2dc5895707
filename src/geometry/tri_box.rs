//! Triangle–box overlap by the separating axis theorem (Akenine-Möller), touching counts, exact.
//!
//! [`TriangleTest`] prepares one triangle for tests against many boxes (the octree tests a
//! triangle against the children of a cell); [`triangle_overlaps_box`] is the one-off form.
//! The answer is exact: `f64` arithmetic with a rigorous error bound decides almost every
//! call, and the few that come within rounding of touching are decided again by exact
//! predicates (the `robust` crate's adaptive `orient2d` and `orient3d`).

use glam::DVec3;

/// A closed axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb3 {
    /// Minimum corner.
    pub min: DVec3,
    /// Maximum corner.
    pub max: DVec3,
}

impl Aabb3 {
    /// Box from its corners.
    pub fn new(min: DVec3, max: DVec3) -> Self {
        Self { min, max }
    }

    /// Centre of the box.
    pub fn center(&self) -> DVec3 {
        (self.min + self.max) * 0.5
    }
}

/// Returns true iff the closed triangle `(a, b, c)` and the closed box share at least
/// one point (touching counts); exact (see [`TriangleTest::overlaps`]).
#[inline]
pub fn triangle_overlaps_box(a: DVec3, b: DVec3, c: DVec3, bx: &Aabb3) -> bool {
    TriangleTest::new(a, b, c).overlaps(bx)
}

/// Unit roundoff of `f64`.
const EPS: f64 = f64::EPSILON * 0.5;

/// One triangle prepared for exact overlap tests against closed boxes.
#[derive(Clone, Copy, Debug)]
pub struct TriangleTest {
    v: [DVec3; 3],
    lo: DVec3,
    hi: DVec3,
    /// `(b - a) x (c - a)` as computed, and `n . a`.
    n: DVec3,
    nd: f64,
    /// Per component, `|e0_u e1_w| + |e0_w e1_u|`: the magnitude the normal came from.
    n_mag: DVec3,
    /// `n_mag . |a|`.
    n_mag_a: f64,
    /// Edges `e_j = v_{j+1} - v_j` as computed.
    e: [DVec3; 3],
    /// Per axis `u_i x e_j` (index `3 j + i`), the triangle's projection interval.
    proj: [[f64; 2]; 9],
    /// Largest coordinate magnitude of the vertices, and of the edge components.
    vmax: f64,
    emax: f64,
}

impl TriangleTest {
    /// Prepares triangle `(a, b, c)`.
    #[inline]
    pub fn new(a: DVec3, b: DVec3, c: DVec3) -> Self {
        let v = [a, b, c];
        let e = [b - a, c - b, a - c];
        let n = e[0].cross(c - a);
        let (x, y) = (e[0], c - a);
        let n_mag = DVec3::new(
            (x.y * y.z).abs() + (x.z * y.y).abs(),
            (x.z * y.x).abs() + (x.x * y.z).abs(),
            (x.x * y.y).abs() + (x.y * y.x).abs(),
        );
        let mut proj = [[0.0; 2]; 9];
        for (j, e) in e.iter().enumerate() {
            // Per axis u_i x e: (e_u p_w - e_w p_u) with (u, w) the next two axes after i; an
            // edge parallel to u_i has no axis, and an unbounded interval never separates
            // and is never a close call.
            let spans = [
                (
                    e.y == 0.0 && e.z == 0.0,
                    [a, b, c].map(|p| e.y * p.z - e.z * p.y),
                ),
                (
                    e.z == 0.0 && e.x == 0.0,
                    [a, b, c].map(|p| e.z * p.x - e.x * p.z),
                ),
                (
                    e.x == 0.0 && e.y == 0.0,
                    [a, b, c].map(|p| e.x * p.y - e.y * p.x),
                ),
            ];
            for (i, (parallel, [p0, p1, p2])) in spans.into_iter().enumerate() {
                proj[3 * j + i] = if parallel {
                    [f64::NEG_INFINITY, f64::INFINITY]
                } else {
                    [p0.min(p1).min(p2), p0.max(p1).max(p2)]
                };
            }
        }
        let abs_max = |p: &[DVec3; 3]| p[0].abs().max(p[1].abs()).max(p[2].abs()).max_element();
        Self {
            v,
            lo: a.min(b).min(c),
            hi: a.max(b).max(c),
            n,
            nd: n.dot(a),
            n_mag,
            n_mag_a: n_mag.dot(a.abs()),
            e,
            proj,
            vmax: abs_max(&v),
            emax: abs_max(&e),
        }
    }

    /// The triangle's exact bounding box: its minimum and maximum corners.
    #[inline]
    pub fn bounds(&self) -> (DVec3, DVec3) {
        (self.lo, self.hi)
    }

    /// True iff the closed triangle and the closed box share at least one point.
    ///
    /// The separating axis test: 3 box normals, the triangle normal and 9 edge cross
    /// products. The box normals compare coordinates, which is exact. The other ten axes
    /// are evaluated in `f64` with a rigorous bound on the rounding error of each
    /// (below); only when an axis comes within its bound of deciding and no other axis
    /// separates beyond its bound is the call decided by exact predicates. Degenerate
    /// triangles (segments, points) are decided correctly too: their zero axes never
    /// separate, and the remaining axes are complete for them.
    ///
    /// Error bounds, with `ε = 2^-53`, `B` the box's largest coordinate magnitude, `V`
    /// the triangle's and `E` its edges': an edge axis `u_i x e_j` projects a vertex
    /// within `6 ε E V` of its exact value and the box centre and radius within `14 ε E B`,
    /// so the axis margin is within `32 ε E (V + B)`; the normal's components are within
    /// `6 ε m` of exact (`m` their magnitudes, `n_mag`), so the plane margin is within
    /// `21 ε m . (|a| + B)` and the filter uses `32 ε m . (|a| + B)`. Both carry a margin
    /// over the first-order bound, which covers the rounding of the bounds themselves.
    ///
    /// Exactness holds while no product of coordinate differences overflows or
    /// underflows (coordinates between about 1e-90 and 1e90 in magnitude, or zero).
    #[inline]
    pub fn overlaps(&self, bx: &Aabb3) -> bool {
        let (lo, hi) = (self.lo, self.hi);
        if lo.x > bx.max.x
            || hi.x < bx.min.x
            || lo.y > bx.max.y
            || hi.y < bx.min.y
            || lo.z > bx.max.z
            || hi.z < bx.min.z
        {
            return false;
        }
        match self.filtered(bx) {
            Some(overlaps) => overlaps,
            None => exact(self.v, bx),
        }
    }

    /// The triangle normal and the edge axes in `f64`: `Some(answer)` when every axis is
    /// decided beyond its error bound (or one separates beyond it), `None` when rounding
    /// could change the answer.
    #[inline]
    fn filtered(&self, bx: &Aabb3) -> Option<bool> {
        let c = bx.center();
        let h = (bx.max - bx.min) * 0.5;
        let b = bx.min.abs().max(bx.max.abs());
        if !(self.vmax + b.max_element()).is_finite() {
            return None;
        }
        let mut undecided = false;

        // Triangle normal: plane against box. Tested before the edge axes because it is
        // the axis that most often separates a box its bounding box reaches (the answer
        // does not depend on the order: it is "no axis separates").
        if self.n_mag != DVec3::ZERO {
            let r = h.dot(self.n.abs());
            let d = (self.n.dot(c) - self.nd).abs() - r;
            let bound = 32.0 * EPS * (self.n_mag_a + self.n_mag.dot(b));
            if d > bound {
                return Some(false);
            }
            undecided |= d >= -bound;
        }

        // Nine edge cross-product axes u_i x e_j: the largest margin of each edge's three
        // separates when above the bound, and is a close call when within it.
        let bound = 32.0 * EPS * self.emax * (self.vmax + b.max_element());
        for (j, e) in self.e.iter().enumerate() {
            let ea = e.abs();
            let p = &self.proj[3 * j..3 * j + 3];
            let m0 = margin(p[0], e.y * c.z - e.z * c.y, h.z * ea.y + h.y * ea.z);
            let m1 = margin(p[1], e.z * c.x - e.x * c.z, h.x * ea.z + h.z * ea.x);
            let m2 = margin(p[2], e.x * c.y - e.y * c.x, h.y * ea.x + h.x * ea.y);
            let m = larger(larger(m0, m1), m2);
            if m > bound {
                return Some(false);
            }
            undecided |= m >= -bound || m.is_nan();
        }
        if undecided { None } else { Some(true) }
    }
}

/// How far the triangle's projection interval `[lo, hi]` lies from the box's,
/// `[pc - r, pc + r]`: positive when they are apart (the axis separates).
#[inline(always)]
fn margin([lo, hi]: [f64; 2], pc: f64, r: f64) -> f64 {
    larger(lo - pc, pc - hi) - r
}

/// The larger of `a` and `b` by one comparison (`f64::max` also orders NaN, which costs
/// more in this hot loop): NaN, which only an overflow can make, when `b` is NaN, so that
/// the caller sends it to the exact test.
#[inline(always)]
fn larger(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

/// The exact test, for a triangle whose bounding box meets the box (the box normals do
/// not separate): the triangle normal and the edge axes decided by exact predicates.
///
/// Per axis `u_i` (x, y, z), the edge axes are the 2D separating axes of the triangle
/// and the box projected along `u_i`: edge `j` separates iff the projected box lies
/// strictly on the far side of the line through the projected edge (away from the
/// third vertex; either side when the projection is a segment). That is the edge axis
/// of the full test restricted to one side; the other side is never needed, because two
/// disjoint convex polygons are always separated by the supporting line of an edge of
/// one of them with that polygon on its own side (the rectangle's edges are the box
/// normals, already tested). Each side is an `orient2d` sign at the extreme corner of
/// the projected box; the plane is two `orient3d` signs at the extreme corners.
fn exact(v: [DVec3; 3], bx: &Aabb3) -> bool {
    // Sign of the normal's component i: the orientation of the triangle projected along it.
    let s: [f64; 3] = std::array::from_fn(|i| {
        let (u, w) = ((i + 1) % 3, (i + 2) % 3);
        orient(v[0], v[1], v[2], u, w)
    });
    if s.iter().any(|&x| x != 0.0) {
        // f(x) = n . (x - a) has the sign of -orient3d(a, b, c, x); its largest and
        // smallest values over the box are at these corners.
        let pick = |hi: bool| {
            DVec3::from_array(std::array::from_fn(|i| {
                if (s[i] > 0.0) == hi {
                    bx.max[i]
                } else {
                    bx.min[i]
                }
            }))
        };
        if orient3d(v, pick(true)) > 0.0 || orient3d(v, pick(false)) < 0.0 {
            return false;
        }
    }
    for (i, &side) in s.iter().enumerate() {
        let (u, w) = ((i + 1) % 3, (i + 2) % 3);
        for j in 0..3 {
            let (p, q) = (v[j], v[(j + 1) % 3]);
            if q[u] == p[u] && q[w] == p[w] {
                continue; // the edge projects to a point: no axis
            }
            // g(x) = orient2d(p, q, x) = (q - p) x (x - p): with eu = q_u - p_u and
            // ew = q_w - p_w, g grows with x_w when eu > 0 and falls with x_u when ew > 0,
            // so its maximum and minimum over the projected box are at these corners. The
            // triangle lies on the side sign(g(third vertex)) = side.
            let corner = |max: bool| {
                let mut x = DVec3::ZERO;
                x[w] = if (q[u] > p[u]) == max {
                    bx.max[w]
                } else {
                    bx.min[w]
                };
                x[u] = if (q[w] > p[w]) == max {
                    bx.min[u]
                } else {
                    bx.max[u]
                };
                x
            };
            let below = side >= 0.0 && orient(p, q, corner(true), u, w) < 0.0;
            let above = side <= 0.0 && orient(p, q, corner(false), u, w) > 0.0;
            if below || above {
                return false;
            }
        }
    }
    true
}

/// `orient2d` of three points projected onto coordinates `(u, w)`: positive when they
/// turn counter-clockwise, zero when collinear; the sign is exact.
#[inline]
fn orient(a: DVec3, b: DVec3, c: DVec3, u: usize, w: usize) -> f64 {
    let p = |v: DVec3| robust::Coord { x: v[u], y: v[w] };
    robust::orient2d(p(a), p(b), p(c))
}

/// Shewchuk's `orient3d(a, b, c, d)`: positive when `d` lies below the plane of
/// `a, b, c` (they turn counter-clockwise seen from above), so its sign is that of
/// `-((b - a) x (c - a)) . (d - a)`; exact.
#[inline]
fn orient3d(v: [DVec3; 3], d: DVec3) -> f64 {
    let p = |v: DVec3| robust::Coord3D {
        x: v.x,
        y: v.y,
        z: v.z,
    };
    robust::orient3d(p(v[0]), p(v[1]), p(v[2]), p(d))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb3 {
        Aabb3::new(DVec3::ZERO, DVec3::ONE)
    }

    #[test]
    fn inside_and_far() {
        let b = unit();
        let t = |x: f64| {
            triangle_overlaps_box(
                DVec3::new(x, 0.2, 0.2),
                DVec3::new(x + 0.1, 0.3, 0.2),
                DVec3::new(x, 0.3, 0.4),
                &b,
            )
        };
        assert!(t(0.5));
        assert!(!t(1.5));
        assert!(!t(-0.5));
    }

    #[test]
    fn touching_counts() {
        let b = unit();
        // A triangle lying in the plane x = 1 touches the box face.
        assert!(triangle_overlaps_box(
            DVec3::new(1.0, 0.2, 0.2),
            DVec3::new(1.0, 0.8, 0.2),
            DVec3::new(1.0, 0.5, 0.8),
            &b
        ));
        // A vertex exactly on the box corner.
        assert!(triangle_overlaps_box(
            DVec3::new(1.0, 1.0, 1.0),
            DVec3::new(2.0, 1.0, 1.0),
            DVec3::new(1.0, 2.0, 1.0),
            &b
        ));
        // Just beyond.
        assert!(!triangle_overlaps_box(
            DVec3::new(1.0 + 1e-9, 0.2, 0.2),
            DVec3::new(1.0 + 1e-9, 0.8, 0.2),
            DVec3::new(1.0 + 1e-9, 0.5, 0.8),
            &b
        ));
    }

    #[test]
    fn large_triangle_crossing_box_without_vertices_inside() {
        let b = unit();
        assert!(triangle_overlaps_box(
            DVec3::new(-10.0, -10.0, 0.5),
            DVec3::new(10.0, -10.0, 0.5),
            DVec3::new(0.0, 10.0, 0.5),
            &b
        ));
    }

    #[test]
    fn diagonal_triangle_missing_corner() {
        // Plane x + y + z = 3.1 misses the unit box (max of x+y+z is 3).
        let b = unit();
        assert!(!triangle_overlaps_box(
            DVec3::new(3.1, 0.0, 0.0),
            DVec3::new(0.0, 3.1, 0.0),
            DVec3::new(0.0, 0.0, 3.1),
            &b
        ));
        // Plane x + y + z = 3 touches the corner (1, 1, 1).
        assert!(triangle_overlaps_box(
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(0.0, 3.0, 0.0),
            DVec3::new(0.0, 0.0, 3.0),
            &b
        ));
    }

    #[test]
    fn sliver_beyond_box_edge_is_separated() {
        // A sliver near the box edge whose bounding box overlaps the box and whose
        // plane cuts it, but an edge cross-product axis separates.
        let b = unit();
        assert!(!triangle_overlaps_box(
            DVec3::new(1.5, 0.6, -1.0),
            DVec3::new(0.6, 1.5, -1.0),
            DVec3::new(1.05, 1.05, 2.0),
            &b
        ));
    }
}
