//! An RGB picture in memory and its PNG encoding (the `png` crate).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// Errors of writing a picture.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// The file could not be created.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// PNG encoding failed.
    #[error("{path}: PNG encoding failed: {source}")]
    Png {
        /// The file.
        path: PathBuf,
        /// Why.
        source: png::EncodingError,
    },
}

/// An 8-bit RGB picture, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct Picture {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// `3 * width * height` bytes.
    pub rgb: Vec<u8>,
}

impl Picture {
    /// A picture filled with `colour`.
    pub fn new(width: u32, height: u32, colour: [u8; 3]) -> Self {
        let rgb = colour.repeat((width * height) as usize);
        Self { width, height, rgb }
    }

    /// Sets pixel `(x, y)` (`y = 0` is the top row).
    #[inline]
    pub fn set(&mut self, x: u32, y: u32, colour: [u8; 3]) {
        let o = 3 * (y * self.width + x) as usize;
        self.rgb[o..o + 3].copy_from_slice(&colour);
    }

    /// Pixel `(x, y)`.
    #[inline]
    pub fn get(&self, x: u32, y: u32) -> [u8; 3] {
        let o = 3 * (y * self.width + x) as usize;
        [self.rgb[o], self.rgb[o + 1], self.rgb[o + 2]]
    }

    /// Writes the picture as an 8-bit RGB PNG.
    pub fn write_png(&self, path: &Path) -> Result<(), PictureError> {
        let file = File::create(path).map_err(|source| PictureError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let png_err = |source| PictureError::Png {
            path: path.to_path_buf(),
            source,
        };
        let mut enc = png::Encoder::new(BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(png_err)?;
        w.write_image_data(&self.rgb).map_err(png_err)?;
        w.finish().map_err(png_err)
    }
}
