//! Where the cameras stand: intrinsics in pixels and world-to-camera `[R|t]` in the OpenCV
//! convention (x right, y down, z forward), in the labels' normalised frame.
//!
//! A pixel's centre is at integer `(u, v)` (column, row), so `cx = cy = (size - 1) / 2`;
//! a point `X` of the normalised frame is seen at `(u, v, 1) ~ K (R X + t)`. The frame's up
//! is `+y` (ShapeNet's, 3D-FRONT's). Around a shape the cameras follow 3D-R2N2: random
//! azimuth, elevation drawn from a range, one field of view and one distance that frame the
//! unit cube, or a fixed ring; every draw is seeded from the shape id. In a scene they stand
//! at points of the room air ([`crate::orient::viewpoints::room_points`]) and look across it.

use crate::geometry::bvh::RayBvh;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};

/// A pinhole camera: `K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]` in pixels, and the
/// world-to-camera rotation `r` (rows: the camera's x, y, z axes in the world) and
/// translation `t`, OpenCV convention.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Focal lengths in pixels.
    pub fx: f64,
    /// Focal lengths in pixels.
    pub fy: f64,
    /// Principal point (pixel centres at integers).
    pub cx: f64,
    /// Principal point.
    pub cy: f64,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// World-to-camera rotation, row-major.
    pub r: [[f64; 3]; 3],
    /// World-to-camera translation.
    pub t: [f64; 3],
}

impl Camera {
    /// The camera at `eye` looking at `target` with world up `up` (not parallel to the
    /// line of sight), vertical field of view `fov_deg`, square images of `size` pixels.
    pub fn look_at(eye: DVec3, target: DVec3, up: DVec3, fov_deg: f64, size: u32) -> Camera {
        let z = (target - eye).normalize();
        let x = z.cross(up).normalize();
        let y = z.cross(x);
        let r = [x.to_array(), y.to_array(), z.to_array()];
        let rot = DMat3::from_cols(x, y, z).transpose();
        let t = -(rot * eye);
        let f = (size as f64 / 2.0) / (fov_deg.to_radians() / 2.0).tan();
        let c = (size as f64 - 1.0) / 2.0;
        Camera {
            fx: f,
            fy: f,
            cx: c,
            cy: c,
            width: size,
            height: size,
            r,
            t: t.to_array(),
        }
    }

    /// The rotation as a matrix.
    pub fn rotation(&self) -> DMat3 {
        DMat3::from_cols_array_2d(&self.r).transpose()
    }

    /// `X` in camera coordinates (`R X + t`).
    pub fn to_camera(&self, x: DVec3) -> DVec3 {
        self.rotation() * x + DVec3::from_array(self.t)
    }

    /// The camera centre in the world (`-R^T t`).
    pub fn centre(&self) -> DVec3 {
        -(self.rotation().transpose() * DVec3::from_array(self.t))
    }

    /// `K` row-major.
    pub fn k(&self) -> [f64; 9] {
        [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]
    }

    /// `[R|t]` row-major (3 x 4).
    pub fn rt(&self) -> [f64; 12] {
        let (r, t) = (self.r, self.t);
        [
            r[0][0], r[0][1], r[0][2], t[0], r[1][0], r[1][1], r[1][2], t[1], r[2][0], r[2][1],
            r[2][2], t[2],
        ]
    }

    /// The same camera for an image `s` times larger (supersampling): pixel centres of the
    /// large image at integers too.
    pub fn scaled(&self, s: u32) -> Camera {
        let f = s as f64;
        Camera {
            fx: self.fx * f,
            fy: self.fy * f,
            cx: (self.cx + 0.5) * f - 0.5,
            cy: (self.cy + 0.5) * f - 0.5,
            width: self.width * s,
            height: self.height * s,
            ..*self
        }
    }
}

/// Where cameras stand around a shape (degrees and normalised units).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSpec {
    /// Azimuth range, drawn uniformly (0: looking from `+z` towards `-z`; 90: from `+x`).
    pub azimuth: [f64; 2],
    /// Elevation range above the horizontal plane, drawn uniformly.
    pub elevation: [f64; 2],
    /// Vertical (and horizontal) field of view.
    pub fov: f64,
    /// Distance of the camera from the cube's centre; 0: the distance at which the cube's
    /// bounding sphere just fits the field of view.
    pub distance: f64,
    /// A fixed ring instead of random draws: azimuths evenly spaced from `azimuth[0]`,
    /// elevation the middle of the range.
    pub ring: bool,
    /// Field of view of cameras in a scene (they stand in the room).
    pub scene_fov: f64,
}

impl Default for CameraSpec {
    fn default() -> Self {
        CameraSpec {
            azimuth: [0.0, 360.0],
            elevation: [25.0, 30.0],
            fov: 30.0,
            distance: 0.0,
            ring: false,
            scene_fov: 60.0,
        }
    }
}

/// Farthest camera distance: depth maps hold at most `65535 / DEPTH_SCALE`.
pub const MAX_DISTANCE: f64 = 5.5;

impl CameraSpec {
    /// Checks the ranges.
    pub fn validate(&self) -> Result<(), String> {
        let [e0, e1] = self.elevation;
        if !(e0.is_finite() && e1.is_finite() && e0 <= e1 && e0 > -89.0 && e1 < 89.0) {
            return Err(format!(
                "view elevation {e0},{e1} must be a range inside (-89, 89) degrees"
            ));
        }
        if !self.azimuth.iter().all(|a| a.is_finite()) || self.azimuth[0] > self.azimuth[1] {
            return Err(format!("view azimuth {:?} must be a range", self.azimuth));
        }
        for (name, f) in [("fov", self.fov), ("scene fov", self.scene_fov)] {
            if !(1.0..=150.0).contains(&f) {
                return Err(format!("view {name} {f} is outside [1, 150] degrees"));
            }
        }
        // 0 asks for the fitted distance; NaN or a negative one must not fall back to it.
        if !(self.distance.is_finite() && self.distance >= 0.0) {
            return Err(format!(
                "view distance {:?} is not 0 (fit the cube) or a distance in (0.9, {MAX_DISTANCE}]",
                self.distance
            ));
        }
        let d = self.distance();
        if !(d.is_finite() && d > 0.9 && d <= MAX_DISTANCE) {
            return Err(format!(
                "view distance {d:?} is outside (0.9, {MAX_DISTANCE}] (it must stand outside the \
                 cube's bounding sphere and within the depth maps' range)"
            ));
        }
        Ok(())
    }

    /// The camera distance (see [`CameraSpec::distance`]).
    pub fn distance(&self) -> f64 {
        if self.distance > 0.0 {
            self.distance
        } else {
            (3f64.sqrt() / 2.0) / (self.fov.to_radians() / 2.0).sin()
        }
    }
}

/// A 64-bit seed from `key`: the first 8 bytes of its SHA-256.
fn seed(key: &str) -> u64 {
    use sha2::{Digest, Sha256};
    let h = Sha256::digest(key.as_bytes());
    u64::from_le_bytes(std::array::from_fn(|i| h[i]))
}

/// A small deterministic generator (splitmix64).
pub struct Rng(u64);

impl Rng {
    /// Seeded from `key`.
    pub fn new(key: &str) -> Rng {
        Rng(seed(key))
    }

    /// The next value in `[0, 1)`.
    pub fn next_f64(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[lo, hi]`.
    pub fn range(&mut self, [lo, hi]: [f64; 2]) -> f64 {
        lo + (hi - lo) * self.next_f64()
    }
}

/// The point at `distance` from the origin seen at azimuth and elevation (degrees).
fn orbit(azimuth: f64, elevation: f64, distance: f64) -> DVec3 {
    let (a, e) = (azimuth.to_radians(), elevation.to_radians());
    DVec3::new(e.cos() * a.sin(), e.sin(), e.cos() * a.cos()) * distance
}

/// The cameras around a shape: `count` of them looking at the cube's centre.
pub fn object_cameras(shape_id: &str, p: &super::ViewParams) -> Vec<Camera> {
    let s = &p.cameras;
    let mut rng = Rng::new(&format!("views:{shape_id}"));
    (0..p.count)
        .map(|i| {
            let (az, el) = if s.ring {
                let step = 360.0 / p.count as f64;
                (
                    s.azimuth[0] + step * i as f64,
                    (s.elevation[0] + s.elevation[1]) / 2.0,
                )
            } else {
                (rng.range(s.azimuth), rng.range(s.elevation))
            };
            let eye = orbit(az, el, s.distance());
            Camera::look_at(eye, DVec3::ZERO, DVec3::Y, s.fov, p.size)
        })
        .collect()
}

/// Directions tried for a scene camera's line of sight.
const SCENE_HEADINGS: usize = 16;

/// The cameras of a scene: each stands at a point of the room air (the points taken in
/// turn) and looks, pitched down by half the elevation range, along the heading (of
/// 16 headings, turned by a seeded offset) with the most room before the surface its
/// central ray meets (headings that meet none are not taken). A scene with no such point is viewed like a shape.
pub fn scene_cameras(
    shape_id: &str,
    pos: &[DVec3],
    tris: &[[u32; 3]],
    p: &super::ViewParams,
) -> Vec<Camera> {
    let points = crate::orient::viewpoints::room_points(pos, tris, p.count as usize, 256);
    if points.is_empty() {
        return object_cameras(shape_id, p);
    }
    let bvh = RayBvh::build(pos, tris);
    let mut rng = Rng::new(&format!("views:{shape_id}"));
    (0..p.count as usize)
        .map(|i| {
            let eye = points[i % points.len()];
            let pitch = -rng.range(p.cameras.elevation).to_radians() / 2.0;
            let offset = rng.next_f64();
            let dir_at = |k: usize| {
                let a = std::f64::consts::TAU * (k as f64 + offset) / SCENE_HEADINGS as f64;
                DVec3::new(pitch.cos() * a.sin(), pitch.sin(), pitch.cos() * a.cos())
            };
            // A heading whose ray leaves the scene (an open side) looks at nothing.
            let room = |d: DVec3| bvh.ray_hit(eye, d, 0.0, 8.0).map_or(0.0, |h| h.1);
            let best = (0..SCENE_HEADINGS)
                .map(|k| (room(dir_at(k)), k))
                .fold((f32::NEG_INFINITY, 0), |a, b| if b.0 > a.0 { b } else { a });
            Camera::look_at(
                eye,
                eye + dir_at(best.1),
                DVec3::Y,
                p.cameras.scene_fov,
                p.size,
            )
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_distance_that_is_not_a_number_or_negative_is_refused_not_fitted() {
        let spec = |distance: f64| CameraSpec {
            distance,
            ..CameraSpec::default()
        };
        assert!(spec(0.0).validate().is_ok(), "0 fits the cube");
        assert!(spec(2.0).validate().is_ok());
        for d in [f64::NAN, -3.0, f64::INFINITY, f64::NEG_INFINITY] {
            let e = spec(d).validate().expect_err("refused");
            assert!(
                e.contains("view distance") && e.contains(&d.to_string()),
                "{e}"
            );
        }
        let e = spec(1e308).validate().expect_err("too far");
        assert!(e.contains("view distance 1e308 is outside"), "{e}");
    }

    #[test]
    fn a_point_ahead_projects_to_the_principal_point() {
        let c = Camera::look_at(DVec3::new(0.0, 0.0, 3.0), DVec3::ZERO, DVec3::Y, 30.0, 101);
        let p = c.to_camera(DVec3::ZERO);
        assert!((p - DVec3::new(0.0, 0.0, 3.0)).length() < 1e-12);
        // World +x is image right, world +y is image up (smaller v).
        let q = c.to_camera(DVec3::new(0.1, 0.1, 0.0));
        assert!(q.x > 0.0 && q.y < 0.0);
        assert!((c.centre() - DVec3::new(0.0, 0.0, 3.0)).length() < 1e-12);
        assert_eq!(c.cx, 50.0);
        let s = c.scaled(2);
        assert_eq!((s.cx, s.width), (100.5, 202));
    }

    #[test]
    fn cameras_are_seeded_from_the_shape_id() {
        let p = super::super::ViewParams::default();
        let a = object_cameras("a", &p);
        assert_eq!(a, object_cameras("a", &p));
        assert_ne!(a, object_cameras("b", &p));
        for c in &a {
            let e = c.centre();
            let el = (e.y / e.length()).asin().to_degrees();
            assert!((24.999..=30.001).contains(&el), "{el}");
            assert!((e.length() - p.cameras.distance()).abs() < 1e-9);
        }
    }
}
