//! The materials' textures decoded (PNG with the `png` crate, JPEG with `zune-jpeg`: the two
//! decoders the `image` crate itself uses for these formats, without its other formats and
//! colour management, which cost a fresh build about a minute of CPU; issue 40) and sampled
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
    /// Decodes PNG or JPEG bytes (told apart by their signatures).
    pub fn decode(bytes: &[u8]) -> Result<Texture, String> {
        let (width, height, texels) = if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
            decode_png(bytes)?
        } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
            decode_jpeg(bytes)?
        } else {
            return Err("not a PNG or JPEG image".into());
        };
        if width == 0 || height == 0 {
            return Err("the image is empty".into());
        }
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

/// A PNG of any colour type and bit depth as RGBA8: palettes and low bit depths expanded,
/// 16-bit samples cut to their high byte, grey repeated, a missing alpha opaque.
fn decode_png(bytes: &[u8]) -> Result<(u32, u32, Vec<[u8; 4]>), String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::normalize_to_color8());
    let mut reader = decoder.read_info().map_err(|e| e.to_string())?;
    let size = reader
        .output_buffer_size()
        .ok_or("the image is too large to decode")?;
    let mut buf = vec![0u8; size];
    let frame = reader.next_frame(&mut buf).map_err(|e| e.to_string())?;
    let buf = &buf[..frame.buffer_size()];
    let texels = match frame.color_type {
        png::ColorType::Grayscale => buf.iter().map(|&g| [g, g, g, 255]).collect(),
        png::ColorType::GrayscaleAlpha => buf
            .chunks_exact(2)
            .map(|p| [p[0], p[0], p[0], p[1]])
            .collect(),
        png::ColorType::Rgb => buf
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2], 255])
            .collect(),
        png::ColorType::Rgba => buf
            .chunks_exact(4)
            .map(|p| [p[0], p[1], p[2], p[3]])
            .collect(),
        png::ColorType::Indexed => return Err("a palette the decoder did not expand".into()),
    };
    Ok((frame.width, frame.height, texels))
}

/// A baseline or progressive JPEG as opaque RGBA8 (grey and YCbCr are tested; other colour
/// spaces are converted to RGB by zune-jpeg).
fn decode_jpeg(bytes: &[u8]) -> Result<(u32, u32, Vec<[u8; 4]>), String> {
    use zune_core::{bytestream::ZCursor, colorspace::ColorSpace, options::DecoderOptions};
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::RGB);
    let mut decoder = zune_jpeg::JpegDecoder::new_with_options(ZCursor::new(bytes), options);
    let rgb = decoder.decode().map_err(|e| e.to_string())?;
    let (w, h) = decoder.dimensions().ok_or("no image size")?;
    if rgb.len() != w * h * 3 {
        return Err(format!("{} bytes decoded for {w}x{h} RGB", rgb.len()));
    }
    let texels = rgb
        .chunks_exact(3)
        .map(|p| [p[0], p[1], p[2], 255])
        .collect();
    Ok((w as u32, h as u32, texels))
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

#[cfg(test)]
mod tests {
    use super::Texture;

    /// `data` (rows of packed samples) as a PNG of `color` and `depth`.
    fn png(w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) -> Vec<u8> {
        png_with(w, h, color, depth, data, None)
    }

    /// The same with a palette and its transparency (`tRNS`) entries.
    fn png_with(
        w: u32,
        h: u32,
        color: png::ColorType,
        depth: png::BitDepth,
        data: &[u8],
        palette: Option<(&[u8], &[u8])>,
    ) -> Vec<u8> {
        let mut out = Vec::new();
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(color);
        enc.set_depth(depth);
        if let Some((plte, trns)) = palette {
            enc.set_palette(plte.to_vec());
            enc.set_trns(trns.to_vec());
        }
        enc.write_header().unwrap().write_image_data(data).unwrap();
        out
    }

    /// A file of `tests/fixtures/textures` (read at run time: the container's build context,
    /// which tests/container.rs checks, holds no test fixtures).
    fn fixture(name: &str) -> Vec<u8> {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/textures/");
        std::fs::read(format!("{dir}{name}")).unwrap()
    }

    fn texels(bytes: &[u8]) -> (u32, u32, Vec<[u8; 4]>) {
        let t = Texture::decode(bytes).unwrap();
        (t.width, t.height, t.texels)
    }

    #[test]
    fn every_png_colour_type_and_depth_becomes_rgba8() {
        use png::{BitDepth as D, ColorType as C};
        let grey = png(2, 1, C::Grayscale, D::Eight, &[10, 250]);
        assert_eq!(
            texels(&grey),
            (2, 1, vec![[10, 10, 10, 255], [250, 250, 250, 255]])
        );
        let ga = png(1, 1, C::GrayscaleAlpha, D::Eight, &[7, 100]);
        assert_eq!(texels(&ga).2, [[7, 7, 7, 100]]);
        // 16 bits: the high byte of each sample.
        let rgb16 = png(1, 1, C::Rgb, D::Sixteen, &[1, 2, 3, 4, 5, 6]);
        assert_eq!(texels(&rgb16).2, [[1, 3, 5, 255]]);
        let rgba = png(1, 1, C::Rgba, D::Eight, &[9, 8, 7, 6]);
        assert_eq!(texels(&rgba).2, [[9, 8, 7, 6]]);
        // 1 bit a pixel, 9 pixels wide (a row padded to two bytes): 0 black, 1 white.
        let bits = png(9, 1, C::Grayscale, D::One, &[0b1010_0000, 0b1000_0000]);
        let (w, _, t) = texels(&bits);
        assert_eq!(w, 9);
        let white: Vec<bool> = t.iter().map(|p| p[0] == 255).collect();
        assert_eq!(
            white,
            [true, false, true, false, false, false, false, false, true]
        );
        // A palette with a transparent entry.
        let plte = [255, 0, 0, 0, 0, 255];
        let pal = png_with(2, 1, C::Indexed, D::Eight, &[1, 0], Some((&plte, &[0])));
        assert_eq!(texels(&pal).2, [[0, 0, 255, 255], [255, 0, 0, 0]]);
    }

    #[test]
    fn jpegs_decode_to_their_colours() {
        // A 64x64 checker: red, green / blue, white quadrants (tests/fixtures/CREDITS.md).
        let (w, h, t) = texels(&fixture("checker.jpg"));
        assert_eq!((w, h), (64, 64));
        let at = |x: usize, y: usize| t[y * 64 + x];
        let near = |a: [u8; 4], b: [u8; 4]| (0..4).all(|i| a[i].abs_diff(b[i]) <= 24);
        assert!(near(at(10, 10), [255, 0, 0, 255]), "{:?}", at(10, 10));
        assert!(near(at(50, 10), [0, 255, 0, 255]), "{:?}", at(50, 10));
        assert!(near(at(10, 50), [0, 0, 255, 255]), "{:?}", at(10, 50));
        assert!(near(at(50, 50), [255, 255, 255, 255]), "{:?}", at(50, 50));
        // A progressive greyscale JPEG, 16x8: grey 40 on the left half, 200 on the right.
        let (w, h, t) = texels(&fixture("grey_progressive.jpg"));
        assert_eq!((w, h), (16, 8));
        for (i, p) in t.iter().enumerate() {
            let want = if i % 16 < 8 { 40 } else { 200 };
            assert!(p[0] == p[1] && p[1] == p[2] && p[3] == 255, "{p:?}");
            assert!(p[0].abs_diff(want) <= 12, "texel {i}: {p:?}");
        }
    }

    #[test]
    fn other_bytes_are_refused_with_a_reason() {
        assert_eq!(
            Texture::decode(b"GIF89a...").err().unwrap(),
            "not a PNG or JPEG image"
        );
        let cut = &png(2, 2, png::ColorType::Rgb, png::BitDepth::Eight, &[0; 12])[..30];
        assert!(Texture::decode(cut).is_err());
        assert!(Texture::decode(&[0xFF, 0xD8, 0xFF, 0xE0, 0, 16]).is_err());
    }
}
