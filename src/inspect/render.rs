//! Shaded pictures of a triangle mesh by ray casting with the project's BVH (orthographic views).

use crate::geometry::bvh::RayBvh;
use crate::geometry::vertices;
use crate::inspect::picture::Picture;
use crate::mesh::Mesh;
use glam::DVec3;
use rayon::prelude::*;

/// A camera direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum View {
    /// Looking along `-z` (x to the right, y up).
    Front,
    /// Looking along `-x` (-z to the right, y up).
    Side,
    /// Looking from `(+1, +1, +1)` towards the centre (three-quarter view, y up).
    Oblique,
}

impl View {
    /// Every view, in file order.
    pub const ALL: [View; 3] = [View::Front, View::Side, View::Oblique];

    /// Name used in file names.
    pub fn name(self) -> &'static str {
        match self {
            View::Front => "front",
            View::Side => "side",
            View::Oblique => "oblique",
        }
    }

    /// (direction of sight, right, up), unit and orthogonal.
    fn frame(self) -> (DVec3, DVec3, DVec3) {
        match self {
            View::Front => (DVec3::NEG_Z, DVec3::X, DVec3::Y),
            View::Side => (DVec3::NEG_X, DVec3::NEG_Z, DVec3::Y),
            View::Oblique => {
                let d = DVec3::new(-1.0, -1.0, -1.0).normalize();
                let right = d.cross(DVec3::Y).normalize();
                (d, right, right.cross(d))
            }
        }
    }
}

/// Background colour of renders.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Base colour of faces seen from their front (normal towards the camera).
pub const FRONT_COLOUR: [f64; 3] = [0.55, 0.66, 0.85];
/// Base colour of faces seen from their back (shows the orientation of open surfaces).
pub const BACK_COLOUR: [f64; 3] = [0.90, 0.62, 0.38];

/// A mesh prepared for rendering.
pub struct Renderer {
    positions: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
    bvh: RayBvh,
    centre: DVec3,
    radius: f64,
}

impl Renderer {
    /// Prepares `mesh` (any frame); `None` when it has no triangles.
    pub fn new(mesh: &Mesh) -> Option<Self> {
        let (lo, hi) = mesh.bounds()?;
        let positions: Vec<DVec3> = mesh
            .positions
            .iter()
            .map(|p| DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64))
            .collect();
        let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
        let bvh = RayBvh::build(&positions, &mesh.triangles);
        Some(Self {
            positions,
            triangles: mesh.triangles.clone(),
            bvh,
            centre: (lo + hi) * 0.5,
            radius: ((hi - lo).length() * 0.5).max(1e-9),
        })
    }

    /// A `size` x `size` shaded picture from `view`: the bounding sphere fills the frame.
    pub fn render(&self, view: View, size: u32) -> Picture {
        let (dir, right, up) = view.frame();
        let light = (-dir + 0.6 * up - 0.4 * right).normalize();
        let half = self.radius * 1.05;
        let rows: Vec<Vec<[u8; 3]>> = (0..size)
            .into_par_iter()
            .map(|y| {
                (0..size)
                    .map(|x| {
                        let u = ((x as f64 + 0.5) / size as f64 * 2.0 - 1.0) * half;
                        let v = (1.0 - (y as f64 + 0.5) / size as f64 * 2.0) * half;
                        let origin = self.centre + right * u + up * v - dir * (2.0 * half);
                        self.shade(origin, dir, light, (4.0 * half) as f32)
                    })
                    .collect()
            })
            .collect();
        let mut pic = Picture::new(size, size, BACKGROUND);
        for (y, row) in rows.iter().enumerate() {
            for (x, c) in row.iter().enumerate() {
                pic.set(x as u32, y as u32, *c);
            }
        }
        pic
    }

    fn shade(&self, origin: DVec3, dir: DVec3, light: DVec3, tmax: f32) -> [u8; 3] {
        let Some((t, _)) = self.bvh.ray_hit(origin, dir, 0.0, tmax) else {
            return BACKGROUND;
        };
        let [a, b, c] = vertices(&self.positions, self.triangles[t as usize]);
        let n = (b - a).cross(c - a).normalize_or_zero();
        let facing = n.dot(-dir) >= 0.0;
        let base = if facing { FRONT_COLOUR } else { BACK_COLOUR };
        let k = 0.25 + 0.75 * n.dot(light).abs();
        base.map(|c| (255.0 * (c * k).clamp(0.0, 1.0)).round() as u8)
    }
}
