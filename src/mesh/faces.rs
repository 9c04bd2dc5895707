//! What a source says about each face beyond its corners: authored normals, texture
//! coordinates and materials, kept face-parallel to a mesh's triangles.

use std::path::PathBuf;
use std::sync::Arc;

/// Per-face data a source may carry. Each per-face list is either empty (the source has
/// none) or holds one entry per triangle of the mesh; every stage that drops, reorders or
/// flips faces keeps the lists in step ([`FaceData::select`], [`FaceData::flip`],
/// [`FaceData::append`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaceData {
    /// The authored normal of each face (the sum of its corner normals as stored in the
    /// file: OBJ `vn`, glTF `NORMAL`, PLY `nx ny nz`, 3D-FRONT `normal`), in the mesh's
    /// frame, not normalised; `[0, 0, 0]` where the source gives none for that face.
    pub normals: Vec<[f32; 3]>,
    /// Texture coordinates of each face's corners, in the order of its vertices (OBJ `vt`,
    /// glTF `TEXCOORD_0`), in the OBJ convention: `(0, 0)` is the image's bottom-left
    /// corner, v points up (glTF's `(u, v)` is stored as `(u, 1 - v)`); `[0, 0]` corners
    /// where a face has none.
    pub uvs: Vec<[[f32; 2]; 3]>,
    /// Each face's index into [`FaceData::materials`].
    pub material: Vec<u32>,
    /// The materials faces refer to (not per face).
    pub materials: Vec<Material>,
}

/// A surface's look, as far as a renderer of training views needs it.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Its name in the source (MTL `newmtl`, glTF `material.name`), for messages.
    pub name: String,
    /// Diffuse / base colour, linear RGBA in [0, 1] (MTL `Kd` and `d`, glTF
    /// `baseColorFactor`); it multiplies the texture where there is one.
    pub base_color: [f32; 4],
    /// The diffuse / base colour texture (MTL `map_Kd`, glTF `baseColorTexture`), read
    /// lazily: loading a mesh never decodes images.
    pub texture: Option<TextureRef>,
}

/// Where a texture's encoded bytes are.
#[derive(Clone, Debug, PartialEq)]
pub enum TextureRef {
    /// An image file.
    File(PathBuf),
    /// Bytes inside the source (a GLB buffer view, a `data:` URI), with their MIME type when
    /// the source names it.
    Embedded {
        /// The encoded image.
        bytes: Arc<Vec<u8>>,
        /// `image/png`, `image/jpeg`, ...
        mime: Option<String>,
    },
}

/// The authored normal of a triangle from the normals stored at its three corners: their
/// sum (each corner normal as stored, not renormalised), `[0, 0, 0]` when a corner has none
/// or a stored normal is not finite.
pub fn corner_normal_sum(corners: [Option<[f32; 3]>; 3]) -> [f32; 3] {
    let mut s = [0.0f32; 3];
    for c in corners {
        let Some(n) = c.filter(|n| n.iter().all(|x| x.is_finite())) else {
            return [0.0; 3];
        };
        for a in 0..3 {
            s[a] += n[a];
        }
    }
    s
}

/// `v` restricted to `kept`, or empty when `v` is.
fn pick<T: Copy>(v: &[T], kept: &[u32]) -> Vec<T> {
    if v.is_empty() {
        Vec::new()
    } else {
        kept.iter().map(|&f| v[f as usize]).collect()
    }
}

/// Appends `other` to `v` (face counts `faces` and `other_faces`), padding the side that
/// has no list with `none`; leaves `v` empty when both are.
fn join<T: Copy>(v: &mut Vec<T>, faces: usize, other: &[T], other_faces: usize, none: T) {
    if v.is_empty() && other.is_empty() {
        return;
    }
    v.resize(faces, none);
    if other.is_empty() {
        v.resize(faces + other_faces, none);
    } else {
        v.extend_from_slice(other);
    }
}

impl FaceData {
    /// True when the source carried nothing per face.
    pub fn is_empty(&self) -> bool {
        self.normals.is_empty() && self.uvs.is_empty() && self.material.is_empty()
    }

    /// The data of the faces `kept` (indices into this data), in that order.
    pub fn select(&self, kept: &[u32]) -> FaceData {
        FaceData {
            normals: pick(&self.normals, kept),
            uvs: pick(&self.uvs, kept),
            material: pick(&self.material, kept),
            materials: self.materials.clone(),
        }
    }

    /// Face `f`'s winding was reversed by swapping its second and third vertices: its
    /// corner data follows. (Its authored normal is a direction in space: it stays.)
    pub fn flip(&mut self, f: usize) {
        if let Some(uv) = self.uvs.get_mut(f) {
            uv.swap(1, 2);
        }
    }

    /// Appends `other`'s data; `faces` and `other_faces` are the two meshes' face counts, so
    /// a side without a list is padded with "none" (a face without a material gets a
    /// neutral one).
    pub fn append(&mut self, faces: usize, other: &FaceData, other_faces: usize) {
        join(
            &mut self.normals,
            faces,
            &other.normals,
            other_faces,
            [0.0; 3],
        );
        join(&mut self.uvs, faces, &other.uvs, other_faces, [[0.0; 2]; 3]);
        if self.material.is_empty() && other.material.is_empty() {
            return;
        }
        let neutral = |m: &mut Vec<Material>| {
            if let Some(i) = m.iter().position(|x| *x == Material::neutral()) {
                return i as u32;
            }
            m.push(Material::neutral());
            m.len() as u32 - 1
        };
        if self.material.is_empty() {
            let n = neutral(&mut self.materials);
            self.material.resize(faces, n);
        }
        let base = self.materials.len() as u32;
        if other.material.is_empty() {
            let n = neutral(&mut self.materials);
            self.material.resize(faces + other_faces, n);
        } else {
            self.materials.extend(other.materials.iter().cloned());
            self.material
                .extend(other.material.iter().map(|m| m + base));
        }
    }
}

impl Material {
    /// The material of faces whose source gives none: a light neutral grey.
    pub fn neutral() -> Material {
        Material {
            name: "neutral".into(),
            base_color: [0.8, 0.8, 0.8, 1.0],
            texture: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::Mesh;

    fn tri(n: [f32; 3]) -> Mesh {
        Mesh {
            positions: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            faces: FaceData {
                normals: vec![n],
                ..FaceData::default()
            },
        }
    }

    #[test]
    fn face_data_follows_append_and_select() {
        let mut m = Mesh::default();
        m.append(&tri([0.0, 0.0, 1.0]));
        let bare = Mesh {
            faces: FaceData::default(),
            ..tri([0.0; 3])
        };
        m.append(&bare);
        m.append(&tri([0.0, 0.0, -1.0]));
        assert_eq!(m.triangles, vec![[0, 1, 2], [3, 4, 5], [6, 7, 8]]);
        assert_eq!(
            m.faces.normals,
            vec![[0.0, 0.0, 1.0], [0.0; 3], [0.0, 0.0, -1.0]]
        );
        assert_eq!(
            m.faces.select(&[2, 0]).normals,
            vec![[0.0, 0.0, -1.0], [0.0, 0.0, 1.0]]
        );
        let mut plain = bare.clone();
        plain.append(&bare);
        assert!(plain.faces.is_empty());
    }

    #[test]
    fn materials_are_offset_and_faces_without_one_get_the_neutral_one() {
        let red = Material {
            name: "red".into(),
            base_color: [1.0, 0.0, 0.0, 1.0],
            texture: None,
        };
        let mut a = tri([0.0; 3]);
        a.faces = FaceData {
            uvs: vec![[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]],
            material: vec![0],
            materials: vec![red.clone()],
            ..FaceData::default()
        };
        let mut m = tri([0.0; 3]);
        m.faces = FaceData::default();
        m.append(&a);
        m.append(&a);
        assert_eq!(m.faces.material, vec![0, 1, 2]);
        assert_eq!(
            m.faces.materials,
            vec![Material::neutral(), red.clone(), red]
        );
        assert_eq!(m.faces.uvs[0], [[0.0; 2]; 3]);
        m.faces.flip(1);
        assert_eq!(m.faces.uvs[1], [[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]]);
    }
}
