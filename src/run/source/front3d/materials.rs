//! The look of 3D-FRONT architecture meshes (floors, walls, ceilings): each `mesh[]` entry's
//! `material` uid resolved in the scene's `material[]` list to a colour and, when a
//! 3D-FRONT-texture folder is given, a texture, plus the per-vertex `uv` list as face UVs.
//!
//! The rules (as the BlenderProc 3D-FRONT loader reads the same files): `color` is
//! `[r, g, b, a]` in 0..=255, taken as sRGB; a material with a non-empty `texture` URL is
//! textured by the one image in `TEXTURES/HASH/`, where `HASH` is the URL's second-to-last
//! path segment (`texture.png` preferred), and the texture replaces the colour. `uv` holds
//! two numbers per vertex in the OBJ convention (v up). `UVTransform` is not applied (the
//! reference loader does not either). A texture that is named but not found leaves the
//! colour, with a warning; a scene read without a texture folder uses colours only.

use crate::mesh::{FaceData, Material, TextureRef};
use crate::views::texture::srgb_to_linear;
use serde_json::Value;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// A scene's `material[]` by uid, with the texture folder to resolve textures in.
pub struct Looks<'v> {
    by_uid: HashMap<&'v str, &'v Value>,
    textures: Option<&'v Path>,
}

impl<'v> Looks<'v> {
    /// The materials of the scene JSON `v`; `textures` is the 3D-FRONT-texture folder.
    pub fn new(v: &'v Value, textures: Option<&'v Path>) -> Looks<'v> {
        let by_uid = v["material"]
            .as_array()
            .map(Vec::as_slice)
            .unwrap_or(&[])
            .iter()
            .filter_map(|m| Some((m["uid"].as_str()?, m)))
            .collect();
        Looks { by_uid, textures }
    }

    /// The face data of one architecture mesh (`m`, triangles `triangles`) besides its
    /// normals: UVs when its `uv` list is usable, and its material when its uid resolves.
    /// A texture named but not found adds a warning to `warnings`.
    pub fn face_data(
        &self,
        m: &Value,
        triangles: &[[u32; 3]],
        warnings: &mut Vec<String>,
    ) -> FaceData {
        let mut data = FaceData {
            uvs: face_uvs(&m["uv"], triangles).unwrap_or_default(),
            ..FaceData::default()
        };
        let uid = m["material"].as_str().unwrap_or("");
        if let Some(mat) = self.by_uid.get(uid) {
            let name = format!("{} {uid}", m["type"].as_str().unwrap_or("mesh"));
            data.materials = vec![self.material(mat, name, warnings)];
            data.material = vec![0; triangles.len()];
        }
        data
    }

    /// One `material[]` entry as a [`Material`]: its texture when it names one found in the
    /// texture folder (replacing the colour), else its colour.
    fn material(&self, mat: &Value, name: String, warnings: &mut Vec<String>) -> Material {
        let colour = colour(&mat["color"]).unwrap_or(Material::neutral().base_color);
        let url = mat["texture"].as_str().unwrap_or("");
        let dir = self.textures.filter(|_| !url.is_empty());
        let texture = dir.and_then(|dir| {
            let file = texture_file(dir, url);
            if file.is_none() {
                warnings.push(format!(
                    "{name}: texture {url} not found in {} (its colour is used)",
                    dir.display()
                ));
            }
            file
        });
        Material {
            base_color: match texture {
                Some(_) => [1.0, 1.0, 1.0, colour[3]],
                None => colour,
            },
            texture: texture.map(TextureRef::File),
            name,
        }
    }
}

/// `[r, g, b, a]` (0..=255, sRGB; alpha linear) as linear RGBA, or `None` when malformed.
fn colour(v: &Value) -> Option<[f32; 4]> {
    let a = v.as_array()?;
    if a.len() < 3 || a.len() > 4 {
        return None;
    }
    let mut c = [0u8; 4];
    c[3] = 255;
    for (o, x) in c.iter_mut().zip(a) {
        *o = u8::try_from(
            x.as_u64()
                .or_else(|| x.as_f64().map(|f| f.round() as u64))?,
        )
        .ok()?;
    }
    Some([
        srgb_to_linear(c[0]),
        srgb_to_linear(c[1]),
        srgb_to_linear(c[2]),
        c[3] as f32 / 255.0,
    ])
}

/// Per-face corner UVs from a per-vertex `uv` list (two numbers per vertex), or `None` when
/// the list is missing, of another length, or holds a non-number.
fn face_uvs(v: &Value, triangles: &[[u32; 3]]) -> Option<Vec<[[f32; 2]; 3]>> {
    let uv: Vec<f32> = v
        .as_array()?
        .iter()
        .map(|x| x.as_f64().map(|f| f as f32))
        .collect::<Option<_>>()?;
    let n = uv.len() / 2;
    if !uv.len().is_multiple_of(2) || triangles.iter().flatten().any(|&i| i as usize >= n) {
        return None;
    }
    Some(
        triangles
            .iter()
            .map(|t| t.map(|i| [uv[2 * i as usize], uv[2 * i as usize + 1]]))
            .collect(),
    )
}

/// The image for texture `url` in the texture folder: `DIR/HASH/texture.png`, else the one
/// PNG or JPEG in `DIR/HASH/` (first by name).
fn texture_file(dir: &Path, url: &str) -> Option<PathBuf> {
    let mut segments = url.trim_end_matches('/').rsplit('/');
    segments.next()?;
    let hash = segments.next().filter(|h| !h.is_empty() && *h != "..")?;
    let folder = dir.join(hash);
    let preferred = folder.join("texture.png");
    if preferred.is_file() {
        return Some(preferred);
    }
    let mut images: Vec<PathBuf> = std::fs::read_dir(&folder)
        .ok()?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.extension()
                .and_then(|e| e.to_str())
                .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        })
        .collect();
    images.sort();
    images.into_iter().next()
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn colours_are_srgb_bytes_and_malformed_ones_are_refused() {
        let c = colour(&json!([255, 0, 128, 51])).unwrap();
        assert_eq!(c[0], 1.0);
        assert_eq!(c[1], 0.0);
        assert!((c[2] - 0.2158).abs() < 1e-3, "{c:?}");
        assert!((c[3] - 0.2).abs() < 1e-6);
        assert_eq!(colour(&json!([10, 20, 30])).unwrap()[3], 1.0);
        for bad in [
            json!([1, 2]),
            json!([1, 2, 300]),
            json!("red"),
            json!([1, 2, "x"]),
        ] {
            assert_eq!(colour(&bad), None, "{bad}");
        }
    }

    #[test]
    fn uvs_follow_the_face_corners_and_bad_lists_give_none() {
        let tris = [[0, 1, 2], [2, 1, 0]];
        let uvs = face_uvs(&json!([0, 0, 1, 0, 0.5, 1]), &tris).unwrap();
        assert_eq!(uvs[0], [[0.0, 0.0], [1.0, 0.0], [0.5, 1.0]]);
        assert_eq!(uvs[1], [[0.5, 1.0], [1.0, 0.0], [0.0, 0.0]]);
        assert_eq!(face_uvs(&json!([0, 0, 1, 0]), &tris), None);
        assert_eq!(face_uvs(&json!([0, 0, 1, 0, null, 1]), &tris), None);
        assert_eq!(face_uvs(&Value::Null, &tris), None);
    }

    #[test]
    fn textures_resolve_by_the_urls_hash_folder() {
        let dir = std::env::temp_dir().join(format!("gd-front-tex-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("abc")).unwrap();
        std::fs::create_dir_all(dir.join("def")).unwrap();
        std::fs::write(dir.join("abc/texture.png"), b"x").unwrap();
        std::fs::write(dir.join("def/b.jpg"), b"x").unwrap();
        std::fs::write(dir.join("def/a.txt"), b"x").unwrap();
        let url = |h: &str| format!("https://example.com/i/{h}/texture.png");
        assert_eq!(
            texture_file(&dir, &url("abc")),
            Some(dir.join("abc/texture.png"))
        );
        assert_eq!(texture_file(&dir, &url("def")), Some(dir.join("def/b.jpg")));
        assert_eq!(texture_file(&dir, &url("zzz")), None);
        assert_eq!(texture_file(&dir, "texture.png"), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
