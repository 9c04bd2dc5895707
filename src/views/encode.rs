//! PNG bytes of the maps: RGBA8 images, 16-bit depth, RGB8 normals.

use super::ViewError;

/// Encodes `data` (rows of `width` pixels of `color` at `depth` bits) as a PNG.
fn png_bytes(
    width: u32,
    height: u32,
    color: png::ColorType,
    depth: png::BitDepth,
    data: &[u8],
) -> Result<Vec<u8>, ViewError> {
    let mut out = Vec::new();
    let err = |e: png::EncodingError| ViewError::Encode(e.to_string());
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(color);
        enc.set_depth(depth);
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header().map_err(err)?;
        w.write_image_data(data).map_err(err)?;
        w.finish().map_err(err)?;
    }
    Ok(out)
}

/// An RGBA8 PNG.
pub fn rgba8(width: u32, height: u32, data: &[u8]) -> Result<Vec<u8>, ViewError> {
    png_bytes(
        width,
        height,
        png::ColorType::Rgba,
        png::BitDepth::Eight,
        data,
    )
}

/// An RGB8 PNG.
pub fn rgb8(width: u32, height: u32, data: &[u8]) -> Result<Vec<u8>, ViewError> {
    png_bytes(
        width,
        height,
        png::ColorType::Rgb,
        png::BitDepth::Eight,
        data,
    )
}

/// A 16-bit greyscale PNG (PNG stores samples big-endian).
pub fn gray16(width: u32, height: u32, data: &[u16]) -> Result<Vec<u8>, ViewError> {
    let bytes: Vec<u8> = data.iter().flat_map(|v| v.to_be_bytes()).collect();
    png_bytes(
        width,
        height,
        png::ColorType::Grayscale,
        png::BitDepth::Sixteen,
        &bytes,
    )
}

/// A decoded PNG: size, colour type, bit depth and samples (16-bit ones big-endian).
pub struct Decoded {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Colour type.
    pub color: png::ColorType,
    /// Bits per sample.
    pub bit_depth: png::BitDepth,
    /// The samples, rows top to bottom.
    pub data: Vec<u8>,
}

impl Decoded {
    /// 16-bit samples (for a 16-bit image).
    pub fn u16s(&self) -> Vec<u16> {
        self.data
            .chunks_exact(2)
            .map(|c| u16::from_be_bytes([c[0], c[1]]))
            .collect()
    }
}

/// Decodes PNG bytes as stored (no expansion or stripping).
pub fn decode(bytes: &[u8]) -> Result<Decoded, String> {
    let d = png::Decoder::new(std::io::Cursor::new(bytes));
    let mut r = d.read_info().map_err(|e| e.to_string())?;
    let size = r
        .output_buffer_size()
        .ok_or_else(|| "the image is too large".to_string())?;
    let mut data = vec![0; size];
    let info = r.next_frame(&mut data).map_err(|e| e.to_string())?;
    data.truncate(info.buffer_size());
    Ok(Decoded {
        width: info.width,
        height: info.height,
        color: info.color_type,
        bit_depth: info.bit_depth,
        data,
    })
}
