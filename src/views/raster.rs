//! The z-buffer: for every pixel centre, the nearest face and its perspective-correct
//! barycentric coordinates, with triangles clipped at a near plane.
//!
//! One view is rasterised by one thread, faces in index order, and a pixel takes a face
//! only when it is strictly nearer, so the result is a pure function of the mesh and the
//! camera. Both sides of every face are drawn (meshes may be open).

use super::camera::Camera;
use glam::DVec3;

/// Nearest depth a face is drawn at (normalised units).
pub const NEAR: f64 = 1e-3;

/// The triangles a view is rasterised from.
pub struct Triangles<'a> {
    /// Vertex positions in the labels' frame.
    pub positions: &'a [DVec3],
    /// Triangles.
    pub triangles: &'a [[u32; 3]],
}

impl<'a> Triangles<'a> {
    /// Wraps a mesh.
    pub fn new(positions: &'a [DVec3], triangles: &'a [[u32; 3]]) -> Self {
        Triangles {
            positions,
            triangles,
        }
    }
}

/// What each pixel sees, row by row.
pub struct Raster {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Depth along the optical axis; infinite where nothing is seen.
    pub depth: Vec<f32>,
    /// The face seen; `u32::MAX` where nothing is.
    pub face: Vec<u32>,
    /// The weights of the face's second and third corners at the pixel centre (the first
    /// is `1 - b1 - b2`), perspective-correct.
    pub bary: Vec<[f32; 2]>,
}

/// A clipped vertex: camera-space position and weights of the face's corners.
#[derive(Clone, Copy)]
struct Clip {
    p: DVec3,
    w: DVec3,
}

/// Rasterises every face seen by `cam`.
pub fn rasterise(cam: &Camera, tris: &Triangles) -> Raster {
    let n = (cam.width * cam.height) as usize;
    let mut r = Raster {
        width: cam.width,
        height: cam.height,
        depth: vec![f32::INFINITY; n],
        face: vec![u32::MAX; n],
        bary: vec![[0.0; 2]; n],
    };
    let rot = cam.rotation();
    let t = DVec3::from_array(cam.t);
    let cs: Vec<DVec3> = tris.positions.iter().map(|&p| rot * p + t).collect();
    let mut poly = Vec::with_capacity(4);
    for (f, tri) in tris.triangles.iter().enumerate() {
        let [a, b, c] = tri.map(|v| cs[v as usize]);
        if a.z < NEAR && b.z < NEAR && c.z < NEAR {
            continue;
        }
        let corners = [
            Clip { p: a, w: DVec3::X },
            Clip { p: b, w: DVec3::Y },
            Clip { p: c, w: DVec3::Z },
        ];
        if a.z >= NEAR && b.z >= NEAR && c.z >= NEAR {
            draw(cam, &mut r, f as u32, corners);
            continue;
        }
        clip(
            [
                Clip { p: a, w: DVec3::X },
                Clip { p: b, w: DVec3::Y },
                Clip { p: c, w: DVec3::Z },
            ],
            &mut poly,
        );
        for k in 1..poly.len().saturating_sub(1) {
            draw(cam, &mut r, f as u32, [poly[0], poly[k], poly[k + 1]]);
        }
    }
    r
}

/// The part of a triangle in front of the near plane, as a polygon of up to 4 vertices.
fn clip(v: [Clip; 3], out: &mut Vec<Clip>) {
    out.clear();
    for i in 0..3 {
        let (p, q) = (v[i], v[(i + 1) % 3]);
        let (pin, qin) = (p.p.z >= NEAR, q.p.z >= NEAR);
        if pin {
            out.push(p);
        }
        if pin != qin {
            let s = (NEAR - p.p.z) / (q.p.z - p.p.z);
            out.push(Clip {
                p: p.p + (q.p - p.p) * s,
                w: p.w + (q.w - p.w) * s,
            });
        }
    }
}

/// Twice the signed area of `(a, b, p)` in the image plane.
fn edge(a: [f64; 2], b: [f64; 2], p: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Draws one clipped triangle of face `f` into `r`.
fn draw(cam: &Camera, r: &mut Raster, f: u32, v: [Clip; 3]) {
    let s = v.map(|c| {
        [
            cam.fx * c.p.x / c.p.z + cam.cx,
            cam.fy * c.p.y / c.p.z + cam.cy,
        ]
    });
    let iz = v.map(|c| 1.0 / c.p.z);
    let area = edge(s[0], s[1], s[2]);
    if !area.is_normal() {
        return;
    }
    let (w, h) = (r.width as f64, r.height as f64);
    let lo = |a: usize| s[0][a].min(s[1][a]).min(s[2][a]).ceil().max(0.0);
    let hi = |a: usize, m: f64| s[0][a].max(s[1][a]).max(s[2][a]).floor().min(m - 1.0);
    let (x0, x1, y0, y1) = (lo(0), hi(0, w), lo(1), hi(1, h));
    if !(x0 <= x1 && y0 <= y1) {
        return;
    }
    let inv = 1.0 / area;
    for y in y0 as u32..=y1 as u32 {
        for x in x0 as u32..=x1 as u32 {
            let p = [x as f64, y as f64];
            let l = [
                edge(s[1], s[2], p) * inv,
                edge(s[2], s[0], p) * inv,
                edge(s[0], s[1], p) * inv,
            ];
            if l[0] < 0.0 || l[1] < 0.0 || l[2] < 0.0 {
                continue;
            }
            let z_inv = l[0] * iz[0] + l[1] * iz[1] + l[2] * iz[2];
            let z = (1.0 / z_inv) as f32;
            let at = (y * r.width + x) as usize;
            if z < r.depth[at] {
                let b =
                    (v[0].w * (l[0] * iz[0]) + v[1].w * (l[1] * iz[1]) + v[2].w * (l[2] * iz[2]))
                        / z_inv;
                r.depth[at] = z;
                r.face[at] = f;
                r.bary[at] = [b.y as f32, b.z as f32];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_fills_the_pixels_it_covers_and_straddling_the_near_plane_is_clipped() {
        let pos = [
            DVec3::new(-0.5, -0.5, 0.0),
            DVec3::new(0.5, -0.5, 0.0),
            DVec3::new(0.5, 0.5, 0.0),
            DVec3::new(-0.5, 0.5, 0.0),
        ];
        let tris = [[0, 1, 2], [0, 2, 3]];
        let cam = Camera::look_at(DVec3::new(0.0, 0.0, 2.0), DVec3::ZERO, DVec3::Y, 60.0, 64);
        let r = rasterise(&cam, &Triangles::new(&pos, &tris));
        let centre = (32 * 64 + 32) as usize;
        assert!((r.depth[centre] - 2.0).abs() < 1e-6);
        assert!(r.face[0] == u32::MAX && r.face[centre] != u32::MAX);
        // A camera between the square's corners sees the part in front of it.
        let cam = Camera::look_at(DVec3::new(0.0, 0.0, 0.3), DVec3::Y, DVec3::Z, 90.0, 32);
        let r = rasterise(&cam, &Triangles::new(&pos, &tris));
        assert!(r.face.iter().any(|&f| f != u32::MAX));
        assert!(
            r.depth
                .iter()
                .all(|&d| d.is_infinite() || d >= NEAR as f32 * 0.999)
        );
    }
}
