//! A raster turned into maps: RGBA shaded with the faces' materials and textures under a
//! fixed light, depth along the optical axis, and unit normals in the labels' frame.
//!
//! Colour: the material's base colour (linear) times its texture at the pixel's UV
//! (decoded from sRGB), times `AMBIENT + (1 - AMBIENT) * max(0, n . l)` for a light fixed to
//! the camera (from the upper left, behind the viewer), written sRGB-encoded; alpha is the
//! silhouette (255 where a face is seen, 0 elsewhere; with supersampling, the covered share
//! of the 2x2 samples). Normals are geometric face normals turned towards the camera.

use super::camera::Camera;
use super::raster::{self, Raster, Triangles};
use super::texture::{Texture, linear_to_srgb};
use super::{DEPTH_SCALE, View, ViewError, ViewMesh, ViewParams, encode};
use crate::geometry::vertices;
use crate::mesh::Material;
use glam::DVec3;
use std::sync::Arc;

/// The unlit share of the light.
pub const AMBIENT: f32 = 0.35;

/// The light's direction (towards the light) in camera coordinates: up, left, behind.
const LIGHT: [f64; 3] = [-0.4, -0.6, -1.0];

/// Renders one view's maps.
pub fn view(
    cam: &Camera,
    tris: &Triangles,
    mesh: &ViewMesh,
    textures: &[Option<Arc<Texture>>],
    p: &ViewParams,
) -> Result<View, ViewError> {
    let r = raster::rasterise(cam, tris);
    let shader = Shader::new(cam, mesh, textures);
    let (w, h) = (cam.width, cam.height);
    let image = if !p.maps.rgb {
        None
    } else if p.supersample {
        let big = raster::rasterise(&cam.scaled(2), tris);
        Some(encode::rgba8(w, h, &downsample(&shader.rgba(&big), w, h))?)
    } else {
        Some(encode::rgba8(w, h, &shader.rgba(&r))?)
    };
    let depth = if p.maps.depth {
        let d: Vec<u16> = r
            .depth
            .iter()
            .map(|&z| {
                if z.is_finite() {
                    (z as f64 * DEPTH_SCALE).round().clamp(1.0, 65535.0) as u16
                } else {
                    0
                }
            })
            .collect();
        Some(encode::gray16(w, h, &d)?)
    } else {
        None
    };
    let normal = if p.maps.normal {
        Some(encode::rgb8(w, h, &shader.normals(&r))?)
    } else {
        None
    };
    Ok(View {
        camera: *cam,
        image,
        depth,
        normal,
    })
}

/// Averages 2x2 blocks of an RGBA8 image twice the size: alpha is the mean, colour the
/// mean over the covered samples.
fn downsample(big: &[u8], w: u32, h: u32) -> Vec<u8> {
    let (w, h) = (w as usize, h as usize);
    let mut out = vec![0u8; w * h * 4];
    for y in 0..h {
        for x in 0..w {
            let (mut c, mut a) = ([0u32; 3], 0u32);
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let at = ((2 * y + dy) * 2 * w + 2 * x + dx) * 4;
                let s = &big[at..at + 4];
                if s[3] > 0 {
                    for i in 0..3 {
                        c[i] += s[i] as u32;
                    }
                    a += s[3] as u32;
                }
            }
            let o = &mut out[(y * w + x) * 4..][..4];
            let n = (a / 255).max(1);
            for i in 0..3 {
                o[i] = ((c[i] + n / 2) / n) as u8;
            }
            o[3] = ((a + 2) / 4) as u8;
        }
    }
    out
}

/// Per-face shading inputs of one view.
struct Shader<'a> {
    mesh: &'a ViewMesh<'a>,
    textures: &'a [Option<Arc<Texture>>],
    neutral: Material,
    eye: DVec3,
    light: DVec3,
}

impl<'a> Shader<'a> {
    fn new(cam: &Camera, mesh: &'a ViewMesh<'a>, textures: &'a [Option<Arc<Texture>>]) -> Self {
        Shader {
            mesh,
            textures,
            neutral: Material::neutral(),
            eye: cam.centre(),
            light: cam.rotation().transpose() * DVec3::from_array(LIGHT).normalize(),
        }
    }

    /// Face `f`'s unit normal turned towards the camera as seen at `p`.
    fn normal(&self, f: usize, bary: [f32; 2]) -> DVec3 {
        let t = self.mesh.triangles[f];
        let [a, b, c] = vertices(self.mesh.positions, t);
        let n = (b - a).cross(c - a).normalize_or_zero();
        let (u, v) = (bary[0] as f64, bary[1] as f64);
        let p = a * (1.0 - u - v) + b * u + c * v;
        if n.dot(self.eye - p) < 0.0 { -n } else { n }
    }

    /// The linear colour of face `f` at `bary`, unlit.
    fn albedo(&self, f: usize, bary: [f32; 2]) -> [f32; 4] {
        let faces = self.mesh.faces;
        let m = faces.material.get(f).map(|&m| m as usize);
        let material = m
            .and_then(|m| faces.materials.get(m))
            .unwrap_or(&self.neutral);
        let mut c = material.base_color;
        let tex = m
            .and_then(|m| self.textures.get(m))
            .and_then(Option::as_ref);
        if let (Some(tex), Some(uv)) = (tex, faces.uvs.get(f)) {
            let (u, v) = (bary[0], bary[1]);
            let w = 1.0 - u - v;
            let st = [0, 1].map(|i| uv[0][i] * w + uv[1][i] * u + uv[2][i] * v);
            let t = tex.sample(st);
            for i in 0..4 {
                c[i] *= t[i];
            }
        }
        c
    }

    /// The shaded RGBA8 image of a raster.
    fn rgba(&self, r: &Raster) -> Vec<u8> {
        let mut out = vec![0u8; r.face.len() * 4];
        for (i, &f) in r.face.iter().enumerate() {
            if f == u32::MAX {
                continue;
            }
            let (f, b) = (f as usize, r.bary[i]);
            let lit = AMBIENT + (1.0 - AMBIENT) * self.normal(f, b).dot(self.light).max(0.0) as f32;
            let c = self.albedo(f, b);
            let o = &mut out[i * 4..i * 4 + 4];
            for k in 0..3 {
                o[k] = linear_to_srgb(c[k] * lit);
            }
            o[3] = 255;
        }
        out
    }

    /// The RGB8 normal map of a raster: `(n + 1) / 2 * 255`, black where nothing is seen.
    fn normals(&self, r: &Raster) -> Vec<u8> {
        let mut out = vec![0u8; r.face.len() * 3];
        for (i, &f) in r.face.iter().enumerate() {
            if f == u32::MAX {
                continue;
            }
            let n = self.normal(f as usize, r.bary[i]);
            for (k, x) in n.to_array().into_iter().enumerate() {
                out[i * 3 + k] = ((x + 1.0) * 127.5).round().clamp(0.0, 255.0) as u8;
            }
        }
        out
    }
}
