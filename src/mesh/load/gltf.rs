//! glTF 2.0 reading (`.gltf` and `.glb`): GLB container parsing, buffer resolution (`data:`
//! URIs, external files, the GLB binary chunk), bounds-checked accessor reading, and the
//! scene walk that bakes node transforms into one triangle mesh.
//!
//! The gltf crate is used for its JSON data model only (`gltf::json::Root`). Its GLB parser
//! and validating constructors are avoided: `Gltf::from_slice` rejects every file with a
//! non-empty `extensionsRequired` when no extension features are enabled (e.g. files that
//! merely require `KHR_texture_transform`), and `Glb::from_slice` underflows on a header
//! length below 12. All indices are looked up with `get`, so malformed documents give errors.

use sha2::{Digest, Sha256};
use std::borrow::Cow;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use ::gltf::json::{self, Root, validation::Checked};
use base64::Engine as _;
use glam::{DMat3, DMat4, DQuat, DVec3};
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::mesh::{Mode, Semantic};

use super::quote::quote;
use super::{LoadError, Loaded, index_base};
use crate::mesh::{FaceData, Material, Mesh, TextureRef, corner_normal_sum};
use std::sync::Arc;

/// Extensions whose data this reader cannot decode; requiring one is an error.
const COMPRESSION: &[(&str, &str)] = &[
    ("KHR_draco_mesh_compression", "Draco"),
    ("EXT_meshopt_compression", "meshopt"),
    ("KHR_meshopt_compression", "meshopt"),
];

/// Required extensions known not to change geometry (materials, textures, lights) or that
/// this reader implements (`KHR_mesh_quantization`).
fn geometry_neutral(ext: &str) -> bool {
    ext.starts_with("KHR_materials_")
        || ext.starts_with("KHR_texture_")
        || ext.starts_with("EXT_texture_")
        || ext.starts_with("MSFT_texture_")
        || matches!(
            ext,
            "KHR_mesh_quantization" | "KHR_lights_punctual" | "EXT_lights_image_based"
        )
}

/// Most elements an accessor without a buffer view (all zeros) may claim.
const MAX_ZERO_ELEMENTS: u64 = 1 << 26;

/// Reads a glTF document from `bytes` (JSON or GLB, told apart by the magic). `glb` says the
/// caller expects GLB (by extension), so other content is reported as bad magic. `dir` is where
/// external buffers live (`None` for in-memory input: external buffers are an error).
/// `hash`, when given, is fed the bytes of each external buffer file as it is read.
pub(super) fn load(
    bytes: &[u8],
    name: &Path,
    dir: Option<&Path>,
    glb: bool,
    hash: Option<&mut Sha256>,
) -> Result<Loaded, LoadError> {
    let (json_bytes, bin) = if bytes.starts_with(b"glTF") {
        let (j, b) = split_glb(bytes, name)?;
        (j, b)
    } else if glb {
        let magic: Vec<u8> = bytes.iter().take(4).copied().collect();
        return Err(LoadError::invalid(
            name,
            format!(
                "not a binary glTF file: magic is {:?}, expected \"glTF\"",
                String::from_utf8_lossy(&magic)
            ),
        ));
    } else {
        (bytes, None)
    };
    let root = Root::from_slice(json_bytes)
        .map_err(|e| LoadError::invalid(name, format!("invalid glTF JSON: {e}")))?;
    if !root.asset.version.starts_with('2') {
        return Err(LoadError::invalid(
            name,
            format!(
                "glTF version {} is not supported (only 2.x)",
                root.asset.version
            ),
        ));
    }

    let mut warnings = Vec::new();
    for ext in &root.extensions_required {
        if let Some((_, codec)) = COMPRESSION.iter().find(|(e, _)| e == ext) {
            return Err(LoadError::Compressed {
                path: name.to_path_buf(),
                codec,
                extension: ext.clone(),
            });
        }
        if !geometry_neutral(ext) {
            warnings.push(format!(
                "{}: requires extension {ext}, which is ignored (geometry may be incomplete)",
                name.display()
            ));
        }
    }
    if root
        .extensions_used
        .iter()
        .any(|e| e == "EXT_mesh_gpu_instancing")
    {
        warnings.push(format!(
            "{}: uses EXT_mesh_gpu_instancing, which is ignored (one instance per node)",
            name.display()
        ));
    }

    let mut reader = Reader {
        root: &root,
        name,
        dir,
        bin,
        buffers: vec![None; root.buffers.len()],
        files: Vec::new(),
        hash,
        warnings,
        skipped_modes: 0,
        cache: HashMap::new(),
    };
    let mut mesh = Mesh::default();
    for (mesh_index, world) in instances(&root, name)? {
        reader.add_instance(mesh_index, &world, &mut mesh)?;
    }
    if reader.skipped_modes > 0 {
        let n = reader.skipped_modes;
        reader.warnings.push(format!(
            "{}: {n} point or line primitives skipped (not surfaces)",
            name.display()
        ));
    }
    if mesh.triangles.is_empty() {
        return Err(LoadError::NoTriangles {
            path: name.to_path_buf(),
            detail: format!(
                "{} meshes, none with triangle primitives in the scene",
                root.meshes.len()
            ),
        });
    }
    Ok(Loaded {
        mesh,
        files: reader.files,
        warnings: reader.warnings,
    })
}

/// Splits a GLB container into its JSON chunk and optional BIN chunk, checking every length.
fn split_glb<'a>(bytes: &'a [u8], name: &Path) -> Result<(&'a [u8], Option<&'a [u8]>), LoadError> {
    let bad = |m: String| LoadError::invalid(name, m);
    let u32_at = |at: usize| -> Option<u32> {
        let b = bytes.get(at..at.checked_add(4)?)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let (Some(version), Some(length)) = (u32_at(4), u32_at(8)) else {
        return Err(bad(format!(
            "truncated GLB: {} bytes, shorter than the 12-byte header",
            bytes.len()
        )));
    };
    if version != 2 {
        return Err(bad(format!(
            "GLB version {version} is not supported (only 2)"
        )));
    }
    let length = length as usize;
    if length > bytes.len() {
        return Err(bad(format!(
            "truncated GLB: the header says {length} bytes but the file has {}",
            bytes.len()
        )));
    }
    let data = bytes.get(..length).unwrap_or(bytes);
    let mut at = 12usize;
    let mut json = None;
    let mut bin = None;
    while at < data.len() {
        let (Some(len), Some(kind)) = (
            u32_at(at).filter(|_| at + 8 <= data.len()),
            data.get(at + 4..at + 8),
        ) else {
            return Err(bad(format!(
                "truncated GLB: chunk header at byte {at} runs past the end ({length} bytes)"
            )));
        };
        let start = at + 8;
        let end = start.checked_add(len as usize).filter(|&e| e <= data.len());
        let Some(end) = end else {
            return Err(bad(format!(
                "truncated GLB: chunk '{}' at byte {at} claims {len} bytes but only {} remain",
                String::from_utf8_lossy(kind).trim_end_matches('\0'),
                data.len() - start
            )));
        };
        let chunk = &data[start..end];
        match kind {
            b"JSON" if json.is_none() => json = Some(chunk),
            b"BIN\0" if json.is_some() && bin.is_none() => bin = Some(chunk),
            _ if json.is_none() => {
                return Err(bad("GLB: the first chunk is not the JSON chunk".to_string()));
            }
            _ => {} // unknown chunks are ignored, as the specification asks
        }
        at = end;
    }
    let json = json.ok_or_else(|| bad("GLB has no JSON chunk".to_string()))?;
    Ok((json, bin))
}

/// Every (mesh, world matrix) pair to emit: the nodes of the default scene, or of all scenes
/// when none is the default, or every mesh once with identity when there are no scenes.
fn instances(root: &Root, name: &Path) -> Result<Vec<(usize, DMat4)>, LoadError> {
    let scene_roots: Vec<usize> = match root.scene {
        Some(s) => {
            let scene = root.scenes.get(s.value()).ok_or_else(|| {
                LoadError::invalid(
                    name,
                    format!(
                        "the default scene {} does not exist ({} scenes)",
                        s.value(),
                        root.scenes.len()
                    ),
                )
            })?;
            scene.nodes.iter().map(|n| n.value()).collect()
        }
        None if !root.scenes.is_empty() => root
            .scenes
            .iter()
            .flat_map(|s| s.nodes.iter().map(|n| n.value()))
            .collect(),
        None => {
            return Ok((0..root.meshes.len())
                .map(|m| (m, DMat4::IDENTITY))
                .collect());
        }
    };
    let mut out = Vec::new();
    // Depth-first walk; a depth beyond the node count can only come from a cycle.
    let mut stack: Vec<(usize, DMat4, usize)> = scene_roots
        .into_iter()
        .rev()
        .map(|n| (n, DMat4::IDENTITY, 0))
        .collect();
    while let Some((index, parent, depth)) = stack.pop() {
        let node = root.nodes.get(index).ok_or_else(|| {
            LoadError::invalid(
                name,
                format!("node {index} does not exist ({} nodes)", root.nodes.len()),
            )
        })?;
        if depth > root.nodes.len() {
            return Err(LoadError::invalid(
                name,
                format!("the node hierarchy has a cycle through node {index}"),
            ));
        }
        let world = parent * local_matrix(node);
        if let Some(m) = node.mesh {
            out.push((m.value(), world));
        }
        if let Some(children) = &node.children {
            for c in children.iter().rev() {
                stack.push((c.value(), world, depth + 1));
            }
        }
    }
    Ok(out)
}

/// A node's local transform: its `matrix` (column-major), else T * R * S.
fn local_matrix(node: &json::Node) -> DMat4 {
    if let Some(m) = node.matrix {
        return DMat4::from_cols_array(&m.map(f64::from));
    }
    let t = node
        .translation
        .map_or(DVec3::ZERO, |t| DVec3::from(t.map(f64::from)));
    let s = node
        .scale
        .map_or(DVec3::ONE, |s| DVec3::from(s.map(f64::from)));
    let r = node.rotation.map_or(DQuat::IDENTITY, |q| {
        let [x, y, z, w] = q.0.map(f64::from);
        let q = DQuat::from_xyzw(x, y, z, w);
        let len = q.length();
        if len.is_finite() && len > 1e-12 {
            q / len
        } else {
            DQuat::IDENTITY
        }
    });
    DMat4::from_scale_rotation_translation(s, r, t)
}

/// Buffer access and per-mesh geometry for one document.
struct Reader<'a> {
    root: &'a Root,
    name: &'a Path,
    dir: Option<&'a Path>,
    bin: Option<&'a [u8]>,
    /// Buffer contents, loaded on first use.
    buffers: Vec<Option<Cow<'a, [u8]>>>,
    /// External files read, in order.
    files: Vec<PathBuf>,
    /// Fed the bytes of every external file read, in the order of `files`.
    hash: Option<&'a mut Sha256>,
    warnings: Vec<String>,
    skipped_modes: usize,
    /// Local-space geometry per mesh index, so instanced meshes are decoded once.
    cache: HashMap<usize, Mesh>,
}

impl<'a> Reader<'a> {
    fn err(&self, message: String) -> LoadError {
        LoadError::invalid(self.name, message)
    }

    /// Appends mesh `mesh_index` transformed by `world`, reversing the winding when `world`
    /// mirrors.
    fn add_instance(
        &mut self,
        mesh_index: usize,
        world: &DMat4,
        out: &mut Mesh,
    ) -> Result<(), LoadError> {
        if !self.cache.contains_key(&mesh_index) {
            let local = self.decode_mesh(mesh_index)?;
            self.cache.insert(mesh_index, local);
        }
        let Some(local) = self.cache.get(&mesh_index) else {
            return Ok(());
        };
        let base = index_base(out.positions.len(), self.name)?;
        index_base(
            out.positions.len().saturating_add(local.positions.len()),
            self.name,
        )?;
        out.positions.extend(local.positions.iter().map(|p| {
            let q = world.transform_point3(DVec3::from(p.map(f64::from)));
            [q.x as f32, q.y as f32, q.z as f32]
        }));
        let linear = DMat3::from_mat4(*world);
        let mirror = linear.determinant() < 0.0;
        // Normals transform by the inverse transpose (a singular matrix leaves them as stored).
        let normal_matrix = if linear.determinant() != 0.0 {
            linear.inverse().transpose()
        } else {
            linear
        };
        let mut faces = local.faces.clone();
        for n in &mut faces.normals {
            let m = normal_matrix * DVec3::from(n.map(f64::from));
            *n = [m.x as f32, m.y as f32, m.z as f32];
        }
        if mirror {
            for f in 0..local.triangles.len() {
                faces.flip(f);
            }
        }
        out.faces
            .append(out.triangles.len(), &faces, local.triangles.len());
        out.triangles.extend(local.triangles.iter().map(|t| {
            let [a, b, c] = t.map(|i| i + base);
            if mirror { [a, c, b] } else { [a, b, c] }
        }));
        Ok(())
    }

    /// All triangle primitives of one mesh, in its local space.
    fn decode_mesh(&mut self, mesh_index: usize) -> Result<Mesh, LoadError> {
        let root = self.root;
        let mesh = root.meshes.get(mesh_index).ok_or_else(|| {
            self.err(format!(
                "mesh {mesh_index} does not exist ({} meshes)",
                root.meshes.len()
            ))
        })?;
        let mut local = Mesh::default();
        for (p, prim) in mesh.primitives.iter().enumerate() {
            let at = format!("mesh {mesh_index} primitive {p}");
            let mode = match prim.mode {
                Checked::Valid(Mode::Triangles) => Mode::Triangles,
                Checked::Valid(Mode::TriangleStrip) => Mode::TriangleStrip,
                Checked::Valid(Mode::TriangleFan) => Mode::TriangleFan,
                Checked::Valid(_) => {
                    self.skipped_modes += 1;
                    continue;
                }
                Checked::Invalid => {
                    self.warnings.push(format!(
                        "{}: {at} has an unknown mode, skipped",
                        self.name.display()
                    ));
                    continue;
                }
            };
            let Some(pos_acc) = prim
                .attributes
                .get(&Checked::Valid(Semantic::Positions))
                .map(|a| a.value())
            else {
                self.warnings.push(format!(
                    "{}: {at} has no POSITION attribute, skipped",
                    self.name.display()
                ));
                continue;
            };
            let draco = prim
                .extensions
                .as_ref()
                .is_some_and(|e| e.others.contains_key("KHR_draco_mesh_compression"));
            let no_data = root
                .accessors
                .get(pos_acc)
                .is_some_and(|a| a.buffer_view.is_none() && a.sparse.is_none());
            if draco && no_data {
                return Err(LoadError::Compressed {
                    path: self.name.to_path_buf(),
                    codec: "Draco",
                    extension: "KHR_draco_mesh_compression".to_string(),
                });
            }
            let flat = self.read_accessor(pos_acc, Type::Vec3, &format!("{at} POSITION"))?;
            let positions: Vec<[f32; 3]> = flat
                .chunks_exact(3)
                .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
                .collect();
            let n = positions.len();
            let normals = self.vertex_normals(prim, n, &at)?;
            let indices: Vec<u32> = match prim.indices {
                Some(acc) => {
                    let what = format!("{at} indices");
                    let raw = self.read_accessor(acc.value(), Type::Scalar, &what)?;
                    let mut v = Vec::with_capacity(raw.len());
                    for i in raw {
                        // Index accessors are integer-typed, so `i` is a whole number.
                        if !(i >= 0.0 && i < n as f64) {
                            return Err(self.err(format!(
                                "{at}: index {i} is out of range of its {n} positions"
                            )));
                        }
                        v.push(i as u32);
                    }
                    v
                }
                None => (0..index_base(n, self.name)?).collect(),
            };
            let tris = triangulate(mode, &indices);
            if mode == Mode::Triangles && !indices.len().is_multiple_of(3) {
                self.warnings.push(format!(
                    "{}: {at}: {} trailing indices ignored (count not a multiple of 3)",
                    self.name.display(),
                    indices.len() % 3
                ));
            }
            let base = index_base(local.positions.len(), self.name)?;
            index_base(local.positions.len().saturating_add(n), self.name)?;
            let (material, uv_map) = self.material(prim.material.map(|m| m.value()), &at);
            let uvs = self.vertex_uvs(prim, n, &at, &uv_map)?;
            let faces = FaceData {
                normals: match &normals {
                    Some(v) => tris
                        .iter()
                        .map(|t| corner_normal_sum(t.map(|i| Some(v[i as usize]))))
                        .collect(),
                    None => Vec::new(),
                },
                uvs: match &uvs {
                    Some(v) => tris.iter().map(|t| t.map(|i| v[i as usize])).collect(),
                    None => Vec::new(),
                },
                material: vec![0; tris.len()],
                materials: vec![material],
            };
            local
                .faces
                .append(local.triangles.len(), &faces, tris.len());
            local.positions.extend(positions);
            local
                .triangles
                .extend(tris.into_iter().map(|t| t.map(|i| i + base)));
        }
        Ok(local)
    }

    /// A primitive's `NORMAL` attribute, one per position; `None` (with a warning when it is
    /// unusable) when it has none.
    fn vertex_normals(
        &mut self,
        prim: &json::mesh::Primitive,
        n: usize,
        at: &str,
    ) -> Result<Option<Vec<[f32; 3]>>, LoadError> {
        let Some(acc) = prim
            .attributes
            .get(&Checked::Valid(Semantic::Normals))
            .map(|a| a.value())
        else {
            return Ok(None);
        };
        let flat = match self.read_accessor(acc, Type::Vec3, &format!("{at} NORMAL")) {
            Ok(f) => f,
            Err(e) => {
                self.warnings.push(format!("{e}; normals ignored"));
                return Ok(None);
            }
        };
        if flat.len() != 3 * n {
            self.warnings.push(format!(
                "{}: {at}: NORMAL has {} entries for {n} positions, normals ignored",
                self.name.display(),
                flat.len() / 3
            ));
            return Ok(None);
        }
        Ok(Some(
            flat.chunks_exact(3)
                .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
                .collect(),
        ))
    }

    /// A primitive's texture coordinates (the set its material's base colour texture reads,
    /// `TEXCOORD_0` without one), one per position, through the texture's
    /// `KHR_texture_transform` and flipped to the OBJ convention (v up: `(u, 1 - v)`);
    /// `None` (with a warning when it is unusable) when it has none.
    fn vertex_uvs(
        &mut self,
        prim: &json::mesh::Primitive,
        n: usize,
        at: &str,
        map: &UvMap,
    ) -> Result<Option<Vec<[f32; 2]>>, LoadError> {
        let Some(acc) = prim
            .attributes
            .get(&Checked::Valid(Semantic::TexCoords(map.set)))
            .map(|a| a.value())
        else {
            return Ok(None);
        };
        let what = format!("TEXCOORD_{}", map.set);
        let flat = match self.read_accessor(acc, Type::Vec2, &format!("{at} {what}")) {
            Ok(f) => f,
            Err(e) => {
                self.warnings
                    .push(format!("{e}; texture coordinates ignored"));
                return Ok(None);
            }
        };
        if flat.len() != 2 * n || flat.iter().any(|x| !x.is_finite()) {
            self.warnings.push(format!(
                "{}: {at}: {what} has {} entries for {n} positions or is not finite, \
                 texture coordinates ignored",
                self.name.display(),
                flat.len() / 2
            ));
            return Ok(None);
        }
        Ok(Some(
            flat.chunks_exact(2)
                .map(|c| {
                    let [u, v] = map.apply([c[0], c[1]]);
                    [u as f32, (1.0 - v) as f32]
                })
                .collect(),
        ))
    }

    /// Material `index` as the renderer sees it (`baseColorFactor`, `baseColorTexture`) and
    /// how its texture maps UVs; the neutral material for a primitive without one or one
    /// that does not exist.
    fn material(&mut self, index: Option<usize>, at: &str) -> (Material, UvMap) {
        let root = self.root;
        let Some(m) = index.and_then(|i| root.materials.get(i)) else {
            if let Some(i) = index {
                self.warnings.push(format!(
                    "{}: {at}: material {i} does not exist, the neutral material is used",
                    self.name.display()
                ));
            }
            return (Material::neutral(), UvMap::default());
        };
        let pbr = &m.pbr_metallic_roughness;
        let f = pbr.base_color_factor.0;
        let clamp = |x: f32| {
            if x.is_finite() {
                x.clamp(0.0, 1.0)
            } else {
                1.0
            }
        };
        let mut map = UvMap::default();
        let texture = pbr.base_color_texture.as_ref().and_then(|t| {
            let transform = t
                .extensions
                .as_ref()
                .and_then(|e| e.others.get("KHR_texture_transform"));
            map = match transform.map(|v| UvMap::from_json(v, t.tex_coord)) {
                Some(Ok(m)) => m,
                Some(Err(e)) => {
                    self.warnings.push(format!(
                        "{}: {at}: KHR_texture_transform {e}; not applied",
                        self.name.display()
                    ));
                    UvMap::plain(t.tex_coord)
                }
                None => UvMap::plain(t.tex_coord),
            };
            self.texture(t.index.value(), at)
        });
        let material = Material {
            name: m
                .name
                .clone()
                .unwrap_or_else(|| format!("material {}", index.unwrap_or(0))),
            base_color: f.map(clamp),
            texture,
        };
        (material, map)
    }

    /// Where texture `index`'s image is: a file next to the document, a `data:` URI or a
    /// buffer view; `None` (with a warning) when it cannot be found.
    fn texture(&mut self, index: usize, at: &str) -> Option<TextureRef> {
        let root = self.root;
        let warn = |s: &mut Self, what: String| {
            s.warnings.push(format!(
                "{}: {at}: {what}, texture ignored",
                s.name.display()
            ));
            None
        };
        let Some(image) = root
            .textures
            .get(index)
            .and_then(|t| root.images.get(t.source.value()))
        else {
            return warn(self, format!("texture {index} or its image does not exist"));
        };
        let mime = image.mime_type.as_ref().map(|m| m.0.clone());
        if let Some(view) = image.buffer_view {
            let Some(v) = root.buffer_views.get(view.value()) else {
                return warn(
                    self,
                    format!("image buffer view {} does not exist", view.value()),
                );
            };
            let buffer = v.buffer.value();
            if let Err(e) = self.ensure_buffer(buffer) {
                return warn(self, e.to_string());
            }
            let start = v.byte_offset.map_or(0, |o| o.0) as usize;
            let end = start.saturating_add(v.byte_length.0 as usize);
            let Some(bytes) = self.buffer_data(buffer).get(start..end) else {
                return warn(
                    self,
                    format!("image buffer view {} is out of range", view.value()),
                );
            };
            return Some(TextureRef::Embedded {
                bytes: Arc::new(bytes.to_vec()),
                mime,
            });
        }
        let uri = image.uri.as_deref()?;
        if let Some(rest) = uri.strip_prefix("data:") {
            let (header, payload) = rest.split_once(',')?;
            let bytes = if header.ends_with(";base64") {
                match base64::engine::general_purpose::STANDARD_PAD_INDIFFERENT
                    .decode(payload.trim())
                {
                    Ok(b) => b,
                    Err(e) => return warn(self, format!("invalid base64 in image data: URI: {e}")),
                }
            } else {
                percent_decode(payload)
            };
            let mime = header
                .split(';')
                .next()
                .filter(|m| !m.is_empty())
                .map(str::to_string);
            return Some(TextureRef::Embedded {
                bytes: Arc::new(bytes),
                mime,
            });
        }
        let Some(dir) = self.dir.filter(|_| !uri.contains("://")) else {
            return warn(
                self,
                format!("image '{}' is not a file next to the document", quote(uri)),
            );
        };
        let decoded = percent_decode(uri);
        Some(TextureRef::File(
            dir.join(String::from_utf8_lossy(&decoded).as_ref()),
        ))
    }

    /// Reads accessor `index`, which must have type `ty`, as f64 components (normalised integers
    /// mapped to [0, 1] or [-1, 1]), applying sparse substitution.
    fn read_accessor(&mut self, index: usize, ty: Type, what: &str) -> Result<Vec<f64>, LoadError> {
        let root = self.root;
        let acc = root.accessors.get(index).ok_or_else(|| {
            self.err(format!(
                "{what}: accessor {index} does not exist ({} accessors)",
                root.accessors.len()
            ))
        })?;
        let Checked::Valid(GenericComponentType(ct)) = acc.component_type else {
            return Err(self.err(format!(
                "{what}: accessor {index} has an invalid componentType"
            )));
        };
        match acc.type_ {
            Checked::Valid(t) if t == ty => {}
            _ => {
                return Err(self.err(format!(
                    "{what}: accessor {index} has type {:?}, expected {ty:?}",
                    acc.type_
                )));
            }
        }
        if ty == Type::Scalar
            && matches!(
                ct,
                ComponentType::F32 | ComponentType::I8 | ComponentType::I16
            )
        {
            return Err(self.err(format!(
                "{what}: accessor {index} has component type {ct:?}, indices must be unsigned integers"
            )));
        }
        let ncomp = ty.multiplicity();
        let count = acc.count.0;
        let norm = acc.normalized;
        let mut out = match acc.buffer_view {
            Some(view) => {
                let offset = acc.byte_offset.map_or(0, |o| o.0);
                let label = format!("{what}: accessor {index}");
                self.read_view(view.value(), offset, count, ct, ncomp, norm, true, &label)?
            }
            None => {
                if count > MAX_ZERO_ELEMENTS {
                    return Err(self.err(format!(
                        "{what}: accessor {index} claims {count} elements without a buffer view"
                    )));
                }
                vec![0.0; count as usize * ncomp]
            }
        };
        if let Some(sparse) = &acc.sparse {
            let n = sparse.count.0;
            let Checked::Valid(json::accessor::IndexComponentType(ict)) =
                sparse.indices.component_type
            else {
                return Err(self.err(format!(
                    "{what}: accessor {index} sparse indices have an invalid componentType"
                )));
            };
            let label = format!("{what}: accessor {index} sparse indices");
            let idx = self.read_view(
                sparse.indices.buffer_view.value(),
                sparse.indices.byte_offset.0,
                n,
                ict,
                1,
                false,
                false,
                &label,
            )?;
            let label = format!("{what}: accessor {index} sparse values");
            let vals = self.read_view(
                sparse.values.buffer_view.value(),
                sparse.values.byte_offset.0,
                n,
                ct,
                ncomp,
                norm,
                false,
                &label,
            )?;
            for (i, v) in idx.iter().zip(vals.chunks_exact(ncomp)) {
                let at = *i as usize * ncomp;
                let Some(slot) = out.get_mut(at..at + ncomp) else {
                    return Err(self.err(format!(
                        "{what}: accessor {index} sparse index {i} is out of range of {count} elements"
                    )));
                };
                slot.copy_from_slice(v);
            }
        }
        Ok(out)
    }

    /// Reads `count` elements of `ncomp` components of type `ct` from buffer view `view`,
    /// starting `offset` bytes in; `strided` uses the view's byteStride (sparse data is packed).
    #[allow(clippy::too_many_arguments)]
    fn read_view(
        &mut self,
        view: usize,
        offset: u64,
        count: u64,
        ct: ComponentType,
        ncomp: usize,
        normalized: bool,
        strided: bool,
        label: &str,
    ) -> Result<Vec<f64>, LoadError> {
        let root = self.root;
        let v = root.buffer_views.get(view).ok_or_else(|| {
            self.err(format!(
                "{label}: buffer view {view} does not exist ({} buffer views)",
                root.buffer_views.len()
            ))
        })?;
        let buffer = v.buffer.value();
        self.ensure_buffer(buffer)?;
        let data = self.buffer_data(buffer);
        let vstart = v.byte_offset.map_or(0, |o| o.0);
        let vlen = v.byte_length.0;
        let vend = vstart.checked_add(vlen);
        let Some(view_data) =
            vend.and_then(|e| data.get(usize::try_from(vstart).ok()?..usize::try_from(e).ok()?))
        else {
            return Err(self.err(format!(
                "{label}: buffer view {view} (bytes {vstart}..{}) is out of range of buffer {buffer} ({} bytes)",
                vend.map_or_else(|| "overflow".to_string(), |e| e.to_string()),
                data.len()
            )));
        };
        let csize = ct.size();
        let elem = (csize * ncomp) as u64;
        let stride = match v.byte_stride {
            Some(s) if strided && s.0 > 0 => s.0 as u64,
            _ => elem,
        };
        let need = match count {
            0 => Some(0),
            c => (c - 1)
                .checked_mul(stride)
                .and_then(|x| x.checked_add(offset))
                .and_then(|x| x.checked_add(elem)),
        };
        if need.is_none_or(|need| need > vlen) {
            return Err(self.err(format!(
                "{label} ({count} elements of {elem} bytes, stride {stride}, offset {offset}) is out of range of buffer view {view} ({vlen} bytes)"
            )));
        }
        // In range: count * stride <= vlen <= data.len(), so these fit in usize.
        let (offset, stride, csize) = (offset as usize, stride as usize, csize);
        let mut out = Vec::with_capacity(count as usize * ncomp);
        for k in 0..count as usize {
            let base = offset + k * stride;
            for c in 0..ncomp {
                let at = base + c * csize;
                let b = view_data.get(at..at + csize).unwrap_or(&[0; 4][..csize]);
                out.push(component(ct, b, normalized));
            }
        }
        Ok(out)
    }

    /// Loads buffer `index` unless already loaded.
    fn ensure_buffer(&mut self, index: usize) -> Result<(), LoadError> {
        let root = self.root;
        let Some(desc) = root.buffers.get(index) else {
            return Err(self.err(format!(
                "buffer {index} does not exist ({} buffers)",
                root.buffers.len()
            )));
        };
        if self.buffers.get(index).is_some_and(|b| b.is_none()) {
            let data = self.fetch(index, desc)?;
            if (data.len() as u64) < desc.byte_length.0 {
                self.warnings.push(format!(
                    "{}: buffer {index} has {} bytes but its byteLength is {}",
                    self.name.display(),
                    data.len(),
                    desc.byte_length.0
                ));
            }
            if let Some(slot) = self.buffers.get_mut(index) {
                *slot = Some(data);
            }
        }
        Ok(())
    }

    /// The bytes of buffer `index` (empty unless [`Reader::ensure_buffer`] succeeded).
    fn buffer_data(&self, index: usize) -> &[u8] {
        self.buffers
            .get(index)
            .and_then(|b| b.as_deref())
            .unwrap_or(&[])
    }

    /// Resolves a buffer: the GLB binary chunk, a `data:` URI, or a file next to the document.
    fn fetch(&mut self, index: usize, desc: &json::Buffer) -> Result<Cow<'a, [u8]>, LoadError> {
        let Some(uri) = &desc.uri else {
            return match self.bin {
                Some(bin) if index == 0 => Ok(Cow::Borrowed(bin)),
                _ => {
                    let mut m = format!(
                        "buffer {index} has no uri and there is no GLB binary chunk for it"
                    );
                    if self
                        .root
                        .extensions_used
                        .iter()
                        .any(|e| e.ends_with("meshopt_compression"))
                    {
                        m.push_str(" (it is probably a meshopt fallback buffer; meshopt decoding is not supported)");
                    }
                    Err(self.err(m))
                }
            };
        };
        if let Some(rest) = uri.strip_prefix("data:") {
            let Some((header, payload)) = rest.split_once(',') else {
                return Err(self.err(format!("buffer {index}: malformed data: URI (no ',')")));
            };
            return if header.ends_with(";base64") {
                base64::engine::general_purpose::STANDARD_PAD_INDIFFERENT
                    .decode(payload.trim())
                    .map(Cow::Owned)
                    .map_err(|e| {
                        self.err(format!("buffer {index}: invalid base64 in data: URI: {e}"))
                    })
            } else {
                Ok(Cow::Owned(percent_decode(payload)))
            };
        }
        if uri.contains("://") {
            return Err(self.err(format!(
                "buffer {index}: URI '{}' is not a relative file path (only data: URIs and relative files are supported)",
                quote(uri)
            )));
        }
        let Some(dir) = self.dir else {
            return Err(LoadError::ExternalReference {
                path: self.name.to_path_buf(),
                uri: uri.clone(),
            });
        };
        let decoded = percent_decode(uri);
        let rel = String::from_utf8_lossy(&decoded);
        let file = dir.join(rel.as_ref());
        match std::fs::read(&file) {
            Ok(data) => {
                if let Some(h) = self.hash.as_deref_mut() {
                    h.update(&data);
                }
                self.files.push(file);
                Ok(Cow::Owned(data))
            }
            Err(source) => Err(LoadError::MissingBuffer {
                path: self.name.to_path_buf(),
                index,
                buffer: file,
                source,
            }),
        }
    }
}

/// Which texture coordinates a material's base colour texture reads and how they are
/// transformed (`texCoord` and `KHR_texture_transform`: `T(offset) R(rotation) S(scale)`
/// applied to `(u, v, 1)` in glTF's UV space, v down, with the extension's GLSL matrices:
/// `u' = cos(r) sx u - sin(r) sy v + ox`, `v' = sin(r) sx u + cos(r) sy v + oy`).
#[derive(Clone, Debug, PartialEq)]
struct UvMap {
    set: u32,
    /// Row-major 2x3 affine map.
    m: [f64; 6],
}

impl Default for UvMap {
    fn default() -> UvMap {
        UvMap::plain(0)
    }
}

impl UvMap {
    /// `TEXCOORD_set` as stored.
    fn plain(set: u32) -> UvMap {
        UvMap {
            set,
            m: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        }
    }

    /// The `KHR_texture_transform` object `v` of a texture info whose `texCoord` is `set`
    /// (the extension's own `texCoord` overrides it); an error says what is malformed.
    fn from_json(v: &serde_json::Value, set: u32) -> Result<UvMap, String> {
        let pair = |key: &str, default: [f64; 2]| -> Result<[f64; 2], String> {
            match &v[key] {
                serde_json::Value::Null => Ok(default),
                serde_json::Value::Array(a) if a.len() == 2 => {
                    let x = a.iter().map(serde_json::Value::as_f64);
                    let x: Option<Vec<f64>> = x.collect();
                    x.filter(|x| x.iter().all(|c| c.is_finite()))
                        .map(|x| [x[0], x[1]])
                        .ok_or_else(|| format!("{key} is not two numbers"))
                }
                _ => Err(format!("{key} is not two numbers")),
            }
        };
        let [ox, oy] = pair("offset", [0.0, 0.0])?;
        let [sx, sy] = pair("scale", [1.0, 1.0])?;
        let r = match &v["rotation"] {
            serde_json::Value::Null => 0.0,
            x => x
                .as_f64()
                .filter(|r| r.is_finite())
                .ok_or("rotation is not a number")?,
        };
        let set = match &v["texCoord"] {
            serde_json::Value::Null => set,
            x => x
                .as_u64()
                .and_then(|t| u32::try_from(t).ok())
                .ok_or("texCoord is not an index")?,
        };
        let (sin, cos) = r.sin_cos();
        Ok(UvMap {
            set,
            m: [cos * sx, -sin * sy, ox, sin * sx, cos * sy, oy],
        })
    }

    /// The transformed `(u, v)`.
    fn apply(&self, [u, v]: [f64; 2]) -> [f64; 2] {
        let m = &self.m;
        [m[0] * u + m[1] * v + m[2], m[3] * u + m[4] * v + m[5]]
    }
}

/// One component from little-endian bytes (`b` has the component's size).
fn component(ct: ComponentType, b: &[u8], normalized: bool) -> f64 {
    let at = |i: usize| b.get(i).copied().unwrap_or(0);
    match ct {
        ComponentType::I8 => {
            let v = f64::from(at(0) as i8);
            if normalized { (v / 127.0).max(-1.0) } else { v }
        }
        ComponentType::U8 => {
            let v = f64::from(at(0));
            if normalized { v / 255.0 } else { v }
        }
        ComponentType::I16 => {
            let v = f64::from(i16::from_le_bytes([at(0), at(1)]));
            if normalized {
                (v / 32767.0).max(-1.0)
            } else {
                v
            }
        }
        ComponentType::U16 => {
            let v = f64::from(u16::from_le_bytes([at(0), at(1)]));
            if normalized { v / 65535.0 } else { v }
        }
        ComponentType::U32 => {
            let v = f64::from(u32::from_le_bytes([at(0), at(1), at(2), at(3)]));
            if normalized { v / 4294967295.0 } else { v }
        }
        ComponentType::F32 => f64::from(f32::from_le_bytes([at(0), at(1), at(2), at(3)])),
    }
}

/// Triangles of a primitive from its vertex indices. Strips alternate winding as the glTF
/// specification defines; degenerate strip/fan triangles (repeated index) are dropped.
fn triangulate(mode: Mode, idx: &[u32]) -> Vec<[u32; 3]> {
    match mode {
        Mode::TriangleStrip => (0..idx.len().saturating_sub(2))
            .map(|i| {
                if i % 2 == 0 {
                    [idx[i], idx[i + 1], idx[i + 2]]
                } else {
                    [idx[i], idx[i + 2], idx[i + 1]]
                }
            })
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect(),
        Mode::TriangleFan => (1..idx.len().saturating_sub(1))
            .map(|i| [idx[0], idx[i], idx[i + 1]])
            .filter(|t| t[0] != t[1] && t[1] != t[2] && t[0] != t[2])
            .collect(),
        _ => idx.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect(),
    }
}

/// Decodes `%XX` escapes; anything else (including malformed escapes) is kept as is.
fn percent_decode(s: &str) -> Vec<u8> {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%'
            && let Some(h) = b.get(i + 1..i + 3)
            && let Ok(v) = u8::from_str_radix(&String::from_utf8_lossy(h), 16)
        {
            out.push(v);
            i += 3;
            continue;
        }
        out.push(b[i]);
        i += 1;
    }
    out
}
