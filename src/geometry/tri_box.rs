//! Triangle–box overlap by the separating axis theorem (Akenine-Möller), touching counts.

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
/// one point (touching counts).
///
/// The 13 axes of Akenine-Möller's test (3 box normals, the triangle normal, 9 edge
/// cross products) are evaluated in `f64` on coordinates relative to the box centre;
/// an axis separates only if the projections are strictly apart. Degenerate
/// triangles (segments, points) are handled: their zero axes never separate, and the
/// remaining axes still decide correctly for segments and points.
#[inline]
pub fn triangle_overlaps_box(a: DVec3, b: DVec3, c: DVec3, bx: &Aabb3) -> bool {
    let center = bx.center();
    let h = (bx.max - bx.min) * 0.5;
    let v0 = a - center;
    let v1 = b - center;
    let v2 = c - center;

    // Box normals: the triangle's bounding box against the box.
    let mn = v0.min(v1).min(v2);
    let mx = v0.max(v1).max(v2);
    if mn.x > h.x || mx.x < -h.x || mn.y > h.y || mx.y < -h.y || mn.z > h.z || mx.z < -h.z {
        return false;
    }

    let e0 = v1 - v0;
    let e1 = v2 - v1;
    let e2 = v0 - v2;

    // Triangle normal: plane against box. Tested before the edge axes because it is the
    // axis that most often separates a box its bounding box reaches (the answer does not
    // depend on the order: it is "no axis separates").
    let n = e0.cross(e1);
    let r = h.x * n.x.abs() + h.y * n.y.abs() + h.z * n.z.abs();
    let d = n.dot(v0);
    if d > r || d < -r {
        return false;
    }

    // Nine edge cross-product axes: a_ij = unit_i x e_j.
    for e in [e0, e1, e2] {
        // axis x × e = (0, -e.z, e.y)
        if separated(DVec3::new(0.0, -e.z, e.y), v0, v1, v2, h) {
            return false;
        }
        // axis y × e = (e.z, 0, -e.x)
        if separated(DVec3::new(e.z, 0.0, -e.x), v0, v1, v2, h) {
            return false;
        }
        // axis z × e = (-e.y, e.x, 0)
        if separated(DVec3::new(-e.y, e.x, 0.0), v0, v1, v2, h) {
            return false;
        }
    }

    true
}

#[inline(always)]
fn separated(axis: DVec3, v0: DVec3, v1: DVec3, v2: DVec3, h: DVec3) -> bool {
    let p0 = axis.dot(v0);
    let p1 = axis.dot(v1);
    let p2 = axis.dot(v2);
    let r = h.x * axis.x.abs() + h.y * axis.y.abs() + h.z * axis.z.abs();
    let lo = p0.min(p1).min(p2);
    let hi = p0.max(p1).max(p2);
    lo > r || hi < -r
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
