//! The materials' textures decoded (PNG and JPEG, with the `image` crate) and sampled
//! bilinearly with repeat wrapping, in linear colour.

use crate::mesh::{Material, TextureRef};
use rayon::prelude::*;
use std::sync::OnceLock;

/// A decoded texture: sRGB-encoded RGBA8 texels, rows top to bottom.
pub struct Texture {
    width: u32,
    height: u32,
    texels: Vec<[u8; 4]>,
}

/// sRGB-encoded 8-bit value to linear.
pub fn srgb_to_linear(v: u8) -> f32 {
    static LUT: OnceLock<[f32; 256]> = OnceLock::new();
    LUT.get_or_init(|| {
        std::array::from_fn(|i| {
            let c = i as f32 / 255.0;
            if c <= 0.04045 {
                c / 12.92
            } else {
                ((c + 0.055) / 1.055).powf(2.4)
            }
        })
    })[v as usize]
}

/// Linear value in [0, 1] to sRGB-encoded 8 bits.
pub fn linear_to_srgb(c: f32) -> u8 {
    let c = c.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

impl Texture {
    /// Decodes PNG or JPEG bytes.
    pub fn decode(bytes: &[u8]) -> Result<Texture, String> {
        let img = image::load_from_memory(bytes).map_err(|e| e.to_string())?;
        let rgba = img.to_rgba8();
        let (width, height) = rgba.dimensions();
        if width == 0 || height == 0 {
            return Err("the image is empty".into());
        }
        let texels = rgba.pixels().map(|p| p.0).collect();
        Ok(Texture {
            width,
            height,
            texels,
        })
    }

    /// The linear RGBA colour at `uv` (OBJ convention: v up), bilinear, repeating.
    pub fn sample(&self, uv: [f32; 2]) -> [f32; 4] {
        let (w, h) = (self.width as i64, self.height as i64);
        let x = uv[0] as f64 * w as f64 - 0.5;
        let y = (1.0 - uv[1] as f64) * h as f64 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
        let at = |xi: i64, yi: i64| {
            let t = self.texels[(yi.rem_euclid(h) * w + xi.rem_euclid(w)) as usize];
            [
                srgb_to_linear(t[0]),
                srgb_to_linear(t[1]),
                srgb_to_linear(t[2]),
                t[3] as f32 / 255.0,
            ]
        };
        let (x0, y0) = (x0 as i64, y0 as i64);
        let (a, b, c, d) = (
            at(x0, y0),
            at(x0 + 1, y0),
            at(x0, y0 + 1),
            at(x0 + 1, y0 + 1),
        );
        std::array::from_fn(|i| {
            let top = a[i] + (b[i] - a[i]) * fx;
            let bottom = c[i] + (d[i] - c[i]) * fx;
            top + (bottom - top) * fy
        })
    }
}

/// What a texture reference is called in messages.
pub fn describe(t: &TextureRef) -> String {
    match t {
        TextureRef::File(p) => p.display().to_string(),
        TextureRef::Embedded { bytes, mime } => format!(
            "embedded {} ({} bytes)",
            mime.as_deref().unwrap_or("image"),
            bytes.len()
        ),
    }
}

/// Reads and decodes one texture.
fn read(t: &TextureRef) -> Result<Texture, String> {
    match t {
        TextureRef::File(p) => {
            let bytes = std::fs::read(p).map_err(|e| format!("cannot read ({e})"))?;
            Texture::decode(&bytes)
        }
        TextureRef::Embedded { bytes, .. } => Texture::decode(bytes),
    }
}

/// Every material's texture decoded (in parallel, each distinct one once); a texture that
/// cannot be read or decoded leaves its material untextured, with a warning.
pub fn decode_all(materials: &[Material]) -> (Textures, Vec<String>) {
    let mut distinct: Vec<&TextureRef> = Vec::new();
    for t in materials.iter().filter_map(|m| m.texture.as_ref()) {
        if !distinct.contains(&t) {
            distinct.push(t);
        }
    }
    let decoded: Vec<Result<std::sync::Arc<Texture>, String>> = distinct
        .par_iter()
        .map(|t| read(t).map(std::sync::Arc::new))
        .collect();
    let mut warnings = Vec::new();
    let out = materials
        .iter()
        .map(|m| {
            let t = m.texture.as_ref()?;
            let i = distinct.iter().position(|d| *d == t)?;
            match &decoded[i] {
                Ok(tex) => Some(tex.clone()),
                Err(e) => {
                    let w = format!(
                        "material '{}': texture {}: {e}; its base colour is used",
                        m.name,
                        describe(t)
                    );
                    if !warnings.contains(&w) {
                        warnings.push(w);
                    }
                    None
                }
            }
        })
        .collect();
    (out, warnings)
}

/// Each material's decoded texture, if it has one that could be read.
pub type Textures = Vec<Option<std::sync::Arc<Texture>>>;
