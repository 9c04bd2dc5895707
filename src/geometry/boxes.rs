//! The triangles of an axis-aligned box: corner numbering and outward winding, defined once.

use glam::DVec3;

/// Corner `i` (0..8) of the box `[lo, hi]`: bit 0 of `i` picks `hi.x`, bit 1 `hi.y`, bit 2 `hi.z`.
pub fn box_corner(i: u32, lo: DVec3, hi: DVec3) -> DVec3 {
    let pick = |b: u32, l: f64, h: f64| if i >> b & 1 == 1 { h } else { l };
    DVec3::new(
        pick(0, lo.x, hi.x),
        pick(1, lo.y, hi.y),
        pick(2, lo.z, hi.z),
    )
}

/// The 12 triangles of a box over corners numbered as in [`box_corner`], wound
/// counter-clockwise seen from outside (normals point out).
pub fn box_triangles() -> [[u32; 3]; 12] {
    const QUADS: [[u32; 4]; 6] = [
        [0, 2, 3, 1],
        [4, 5, 7, 6],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 4, 6, 2],
        [1, 3, 7, 5],
    ];
    let mut t = [[0; 3]; 12];
    for (f, q) in QUADS.iter().enumerate() {
        t[2 * f] = [q[0], q[1], q[2]];
        t[2 * f + 1] = [q[0], q[2], q[3]];
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_face_normal_points_away_from_the_centre() {
        let (lo, hi) = (DVec3::splat(-1.0), DVec3::new(1.0, 2.0, 3.0));
        let c = (lo + hi) / 2.0;
        for t in box_triangles() {
            let [a, b, d] = t.map(|i| box_corner(i, lo, hi));
            let n = (b - a).cross(d - a);
            assert!(n.dot((a + b + d) / 3.0 - c) > 0.0, "{t:?}");
        }
    }
}
