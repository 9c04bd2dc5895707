//! Rendered views of a normalised mesh for single-view reconstruction: cameras (OpenCV
//! convention, in the labels' frame), a CPU rasteriser, material and texture shading, and
//! the PNG bytes of the RGBA, depth and normal maps.
//!
//! [`camera`] places the cameras (a 3D-R2N2-like random or fixed ring around a shape, or
//! points of the room air for a scene), [`raster`] finds the nearest face and its
//! perspective-correct barycentrics at every pixel, [`texture`] decodes the materials'
//! images, [`shade`] turns a raster into maps and [`encode`] into PNG bytes. Each view is
//! rendered by one thread (views in parallel), so the bytes do not depend on the thread
//! count.
//!
//! May use: [`geometry`](crate::geometry), [`mesh`](crate::mesh), [`field`](crate::field),
//! [`orient`](crate::orient).

pub mod camera;
pub mod encode;
pub mod raster;
pub mod shade;
pub mod texture;

pub use camera::Camera;

use crate::mesh::FaceData;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Largest `--view-size` (pixels per side).
pub const MAX_SIZE: u32 = 4096;
/// Largest `--views`.
pub const MAX_VIEWS: u32 = 1024;
/// Depth PNG units: a 16-bit depth value `d` is `d / DEPTH_SCALE` normalised units (0: no
/// surface).
pub const DEPTH_SCALE: f64 = 10_000.0;

/// Which maps each view stores besides its camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Maps {
    /// RGBA image (alpha: silhouette).
    pub rgb: bool,
    /// Depth along the optical axis, 16-bit PNG in units of `1 / DEPTH_SCALE`.
    pub depth: bool,
    /// Unit normals in the labels' frame, RGB PNG (`(n + 1) / 2 * 255`).
    pub normal: bool,
}

impl Default for Maps {
    fn default() -> Self {
        Maps {
            rgb: true,
            depth: true,
            normal: false,
        }
    }
}

impl std::str::FromStr for Maps {
    type Err = String;
    /// `rgb,depth,normal` (any non-empty subset).
    fn from_str(s: &str) -> Result<Self, String> {
        let mut m = Maps {
            rgb: false,
            depth: false,
            normal: false,
        };
        for w in s.split(',').map(str::trim) {
            match w {
                "rgb" | "rgba" => m.rgb = true,
                "depth" => m.depth = true,
                "normal" | "normals" => m.normal = true,
                _ => return Err(format!("unknown view map '{w}' (rgb, depth, normal)")),
            }
        }
        Ok(m)
    }
}

/// How views are made: how many, their size and maps, and where the cameras stand.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ViewParams {
    /// Views per shape.
    pub count: u32,
    /// Width and height in pixels.
    pub size: u32,
    /// The maps stored.
    pub maps: Maps,
    /// 2x2 supersampling of the RGBA image (depth and normals stay one sample per pixel).
    pub supersample: bool,
    /// Camera placement around a shape (scenes: see [`camera::scene_cameras`]).
    pub cameras: camera::CameraSpec,
}

impl Default for ViewParams {
    fn default() -> Self {
        ViewParams {
            count: 24,
            size: 224,
            maps: Maps::default(),
            supersample: false,
            cameras: camera::CameraSpec::default(),
        }
    }
}

impl ViewParams {
    /// Checks the ranges; the message names the offending value.
    pub fn validate(&self) -> Result<(), String> {
        if !(1..=MAX_VIEWS).contains(&self.count) {
            return Err(format!("views {} is outside 1..={MAX_VIEWS}", self.count));
        }
        if !(8..=MAX_SIZE).contains(&self.size) {
            return Err(format!("view size {} is outside 8..={MAX_SIZE}", self.size));
        }
        if !(self.maps.rgb || self.maps.depth || self.maps.normal) {
            return Err("view maps: name at least one of rgb, depth, normal".into());
        }
        self.cameras.validate()
    }
}

/// The view options as the CLI's `--views` / `--view-*` flags (and `gen_dataset.label`'s
/// keyword arguments) give them, before they become [`ViewParams`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ViewFlags {
    /// `--views N`.
    pub count: Option<u32>,
    /// `--view-size PX`.
    pub size: Option<u32>,
    /// `--view-maps`.
    pub maps: Option<Maps>,
    /// `--view-elevation LO,HI` (one value: a fixed elevation).
    pub elevation: Option<Vec<f64>>,
    /// `--view-azimuth LO,HI` (one value: a fixed azimuth).
    pub azimuth: Option<Vec<f64>>,
    /// `--view-fov DEG`.
    pub fov: Option<f64>,
    /// `--view-distance D`.
    pub distance: Option<f64>,
    /// `--view-ring`.
    pub ring: bool,
    /// `--view-supersample`.
    pub supersample: bool,
}

impl ViewFlags {
    /// The views these flags ask for: None when none is given; any `--view-*` flag without
    /// `--views` means 24 views. Not yet range-checked ([`ViewParams::validate`]).
    pub fn params(&self) -> Result<Option<ViewParams>, String> {
        let any = self.size.is_some()
            || self.maps.is_some()
            || self.elevation.is_some()
            || self.azimuth.is_some()
            || self.fov.is_some()
            || self.distance.is_some()
            || self.ring
            || self.supersample;
        if self.count.is_none() && !any {
            return Ok(None);
        }
        let mut v = ViewParams {
            count: self.count.unwrap_or(24),
            ..Default::default()
        };
        v.size = self.size.unwrap_or(v.size);
        v.maps = self.maps.unwrap_or(v.maps);
        let range = |l: &Option<Vec<f64>>, name: &str, d: [f64; 2]| match l.as_deref() {
            None => Ok(d),
            Some([lo, hi]) => Ok([*lo, *hi]),
            Some([x]) => Ok([*x, *x]),
            Some(_) => Err(format!("--view-{name} takes LO,HI")),
        };
        v.cameras.elevation = range(&self.elevation, "elevation", v.cameras.elevation)?;
        v.cameras.azimuth = range(&self.azimuth, "azimuth", v.cameras.azimuth)?;
        v.cameras.fov = self.fov.unwrap_or(v.cameras.fov);
        v.cameras.distance = self.distance.unwrap_or(v.cameras.distance);
        v.cameras.ring = self.ring;
        v.supersample = self.supersample;
        Ok(Some(v))
    }
}

/// One rendered view: its camera and its maps as PNG bytes.
#[derive(Clone, Debug, PartialEq)]
pub struct View {
    /// The camera.
    pub camera: Camera,
    /// RGBA8 PNG (when asked for).
    pub image: Option<Vec<u8>>,
    /// 16-bit greyscale PNG of depth (when asked for).
    pub depth: Option<Vec<u8>>,
    /// RGB8 PNG of normals (when asked for).
    pub normal: Option<Vec<u8>>,
}

/// What a view is rendered from: the normalised mesh and what its source says per face.
pub struct ViewMesh<'a> {
    /// Vertex positions in the labels' (normalised) frame.
    pub positions: &'a [DVec3],
    /// Triangles.
    pub triangles: &'a [[u32; 3]],
    /// Face-parallel materials and UVs (may be empty).
    pub faces: &'a FaceData,
}

/// Errors of rendering a shape's views.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// A PNG could not be encoded (a bug).
    #[error("encoding a view: {0}")]
    Encode(String),
}

/// Renders `params.count` views of `mesh` for shape `shape_id` (cameras seeded from it); a
/// scene's cameras stand in its free space. Views are rendered in parallel, each by one
/// thread. Also the warnings: a texture that cannot be read or decoded leaves its material
/// with its base colour.
pub fn render(
    shape_id: &str,
    mesh: &ViewMesh,
    scene: bool,
    params: &ViewParams,
) -> Result<(Vec<View>, Vec<String>), ViewError> {
    let cameras = if scene {
        camera::scene_cameras(shape_id, mesh.positions, mesh.triangles, params)
    } else {
        camera::object_cameras(shape_id, params)
    };
    let (textures, warnings) = texture::decode_all(&mesh.faces.materials);
    let tris = raster::Triangles::new(mesh.positions, mesh.triangles);
    let views = cameras
        .par_iter()
        .map(|c| shade::view(c, &tris, mesh, &textures, params))
        .collect::<Result<Vec<_>, _>>()?;
    Ok((views, warnings))
}
