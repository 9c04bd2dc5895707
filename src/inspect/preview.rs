//! Pictures of one shape for people: three axis-aligned label slices and three shaded renders.
//!
//! A slice is the lattice plane through the middle of the shape's signed corners along
//! one axis. Each lattice point is drawn in its label's colour; points that are not
//! samples (inside a larger empty leaf, so null too) are drawn lighter; the finest cells
//! just above the plane that are surface cells are drawn darker.

use crate::field::label::{INSIDE, Labels, NULL, OUTSIDE};
use crate::inspect::picture::{Picture, PictureError};
use crate::inspect::reconstruct::Reconstruction;
use crate::inspect::render::{Renderer, View};
use std::path::{Path, PathBuf};

/// Colour of inside (label 0) corners.
pub const INSIDE_COLOUR: [u8; 3] = [40, 90, 200];
/// Colour of outside (label 1) corners.
pub const OUTSIDE_COLOUR: [u8; 3] = [245, 200, 80];
/// Colour of null (label 2) corners.
pub const NULL_COLOUR: [u8; 3] = [150, 150, 150];
/// Colour of lattice points that are no sample (inside a larger empty leaf).
pub const EMPTY_COLOUR: [u8; 3] = [225, 225, 225];
/// Factor applied to the colour of a point in a surface cell.
pub const SURFACE_SHADE: f64 = 0.55;

/// Errors of drawing previews.
#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    /// A picture could not be written.
    #[error(transparent)]
    Picture(#[from] PictureError),
    /// The folder could not be created.
    #[error("{path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// The lattice plane along `axis` through the middle of the signed corners (the middle
/// of the cube when there is none).
pub fn middle_plane(labels: &Labels, depth: u8, axis: usize) -> u32 {
    let coord = |r: usize| match axis {
        0 => labels.i[r],
        1 => labels.j[r],
        _ => labels.k[r],
    } as u32;
    let (mut lo, mut hi) = (u32::MAX, 0u32);
    for r in 0..labels.len() {
        if labels.label[r] != NULL {
            lo = lo.min(coord(r));
            hi = hi.max(coord(r));
        }
    }
    if lo > hi {
        1 << (depth - 1)
    } else {
        (lo + hi) / 2
    }
}

/// The two in-picture axes of a slice across `axis`: (to the right, up).
pub fn slice_axes(axis: usize) -> (usize, usize) {
    match axis {
        0 => (1, 2),
        1 => (0, 2),
        _ => (0, 1),
    }
}

/// A `size` x `size` picture of the labels on lattice plane `plane` across `axis`.
pub fn slice(labels: &Labels, depth: u8, axis: usize, plane: u32, size: u32) -> Picture {
    let n = 1usize << depth;
    let side = n + 1;
    let (ua, va) = slice_axes(axis);
    // 0, 1, 2 = label, 3 = no sample; bit 7 = the cell above the point is a surface cell.
    let mut grid = vec![3u8; side * side];
    let coords = |r: usize| [labels.i[r], labels.j[r], labels.k[r]].map(|c| c as usize);
    // The surface cells shown are those with their lower face on the plane (the plane
    // below at the top of the cube).
    let cell_plane = plane.min(n as u32 - 1) as usize;
    for r in 0..labels.len() {
        let c = coords(r);
        if c[axis] == plane as usize {
            grid[c[va] * side + c[ua]] = (grid[c[va] * side + c[ua]] & 0x80) | labels.label[r];
        }
        if c[axis] == cell_plane && labels.surface.get(r).is_some_and(|s| s & 1 != 0) {
            grid[c[va] * side + c[ua]] |= 0x80;
        }
    }
    let mut pic = Picture::new(size, size, EMPTY_COLOUR);
    for py in 0..size {
        for px in 0..size {
            let u = (px as f64 + 0.5) / size as f64 * side as f64;
            let v = (1.0 - (py as f64 + 0.5) / size as f64) * side as f64;
            let (pu, pv) = ((u as usize).min(n), (v as usize).min(n));
            let point = grid[pv * side + pu] & 0x7f;
            let mut colour = match point {
                INSIDE => INSIDE_COLOUR,
                OUTSIDE => OUTSIDE_COLOUR,
                NULL => NULL_COLOUR,
                _ => EMPTY_COLOUR,
            };
            // The cell containing the pixel's position, `(u - 0.5, v - 0.5)` in lattice units.
            let cu = ((u - 0.5).max(0.0) as usize).min(n - 1);
            let cv = ((v - 0.5).max(0.0) as usize).min(n - 1);
            if grid[cv * side + cu] & 0x80 != 0 {
                colour = colour.map(|c| (c as f64 * SURFACE_SHADE) as u8);
            }
            pic.set(px, py, colour);
        }
    }
    pic
}

/// The pictures written for one shape, relative to the folder they are in.
pub const FILES: [&str; 6] = [
    "slice_x.png",
    "slice_y.png",
    "slice_z.png",
    "render_front.png",
    "render_side.png",
    "render_oblique.png",
];

/// Writes the six pictures of [`FILES`] of a reconstructed shape into `dir`, each
/// `size` x `size` pixels; returns their paths.
pub fn write_previews(
    rec: &Reconstruction,
    dir: &Path,
    size: u32,
) -> Result<Vec<PathBuf>, PreviewError> {
    std::fs::create_dir_all(dir).map_err(|source| PreviewError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let depth = rec.row.depth;
    let labels = &rec.points.labels;
    let mut out = Vec::new();
    for (axis, name) in FILES[..3].iter().enumerate() {
        let plane = middle_plane(labels, depth, axis);
        let pic = slice(labels, depth, axis, plane, size);
        let path = dir.join(name);
        pic.write_png(&path)?;
        out.push(path);
    }
    let renderer = Renderer::new(&rec.mesh);
    for (view, name) in View::ALL.iter().zip(&FILES[3..]) {
        let pic = match &renderer {
            Some(r) => r.render(*view, size),
            None => Picture::new(size, size, crate::inspect::render::BACKGROUND),
        };
        let path = dir.join(name);
        pic.write_png(&path)?;
        out.push(path);
    }
    Ok(out)
}
