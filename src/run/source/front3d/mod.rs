//! 3D-FRONT scenes: architecture meshes from the scene JSON plus 3D-FUTURE furniture.
//!
//! A scene file holds `mesh[]` (architecture: flat `xyz` and `faces`, a `type` such as
//! `Floor`, `WallInner`, `Ceiling`), `furniture[]` (`uid` → `jid`) and
//! `scene.room[].children[]` (`ref`, `pos`, `rot` = quaternion `[x, y, z, w]`, `scale`).
//! A child whose `ref` names a furniture uid is `MODELS/JID/raw_model.obj` placed as
//! `v' = R(q) (s ⊙ v) + pos` (the 3D-FRONT toolbox convention; Y up, metres); a child
//! naming a mesh uid is that architecture mesh, transformed the same way. A shape is a
//! whole scene (id = the JSON file's stem) or one room (`SCENE/ROOM_INSTANCE_ID`, category
//! = the room type). A missing model or an unknown ref is recorded as a warning on the
//! shape and skipped, or fails the shape with `strict`.

mod materials;

use super::{Jobs, Origin, ShapeJob, SourceError, sorted_entries};
use crate::mesh::load::{self, LoadError};
use crate::mesh::{FaceData, Mesh, corner_normal_sum};
use glam::{DQuat, DVec3};
use serde_json::Value;
use sha2::{Digest, Sha256};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// What one 3D-FRONT shape is.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum FrontUnit {
    /// A whole scene.
    #[default]
    Scene,
    /// One room of a scene.
    Room,
}

/// Options of the 3D-FRONT source.
#[derive(Clone, Debug, Default)]
pub struct FrontOptions {
    /// The 3D-FUTURE model folder (`JID/raw_model.obj`).
    pub models: PathBuf,
    /// What one shape is.
    pub unit: FrontUnit,
    /// Architecture mesh types to keep (all when empty), e.g. `Floor`, `WallInner`.
    pub mesh_types: Vec<String>,
    /// Fail a shape whose furniture model is missing or whose ref is unknown.
    pub strict: bool,
    /// The 3D-FRONT-texture folder (`HASH/texture.png`) for the architecture's textures;
    /// without it floors and walls get their materials' colours only.
    pub textures: Option<PathBuf>,
}

/// One scene (or room) to assemble.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneJob {
    /// The scene JSON.
    pub json: PathBuf,
    /// The model folder.
    pub models: PathBuf,
    /// The room's `instanceid`, or `None` for the whole scene.
    pub room: Option<String>,
    /// Architecture types to keep (all when empty).
    pub mesh_types: Vec<String>,
    /// Missing models fail the shape.
    pub strict: bool,
    /// The 3D-FRONT-texture folder, when given.
    #[serde(default)]
    pub textures: Option<PathBuf>,
}

/// The 3D-FRONT shapes of every scene JSON under `root` (or `root` itself when it is a
/// JSON file), lazily, sorted by file name.
pub fn front3d(root: &Path, opts: &FrontOptions) -> Result<Jobs, SourceError> {
    if !opts.models.is_dir() {
        return Err(SourceError::Option(format!(
            "3d-front needs the 3D-FUTURE model folder: {} is not a folder (give --models DIR)",
            opts.models.display()
        )));
    }
    let files: Vec<PathBuf> = if root.is_file() {
        vec![root.to_path_buf()]
    } else if root.is_dir() {
        sorted_entries(root)?
            .into_iter()
            .filter(|p| p.extension().is_some_and(|e| e == "json"))
            .collect()
    } else {
        return Err(SourceError::NotFound(root.display().to_string()));
    };
    if files.is_empty() {
        return Err(SourceError::Dataset {
            path: root.to_path_buf(),
            message: "no scene .json files".into(),
        });
    }
    let opts = opts.clone();
    let iter = files.into_iter().flat_map(move |json| {
        let scene = json
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let job = |room: Option<String>, category: Option<String>| {
            let id = match &room {
                Some(r) => format!("{scene}/{r}"),
                None => scene.clone(),
            };
            ShapeJob {
                id,
                origin: Origin::Front3d(Arc::new(SceneJob {
                    json: json.clone(),
                    models: opts.models.clone(),
                    room,
                    mesh_types: opts.mesh_types.clone(),
                    strict: opts.strict,
                    textures: opts.textures.clone(),
                })),
                dataset: "3d-front".into(),
                category,
            }
        };
        match opts.unit {
            FrontUnit::Scene => vec![Ok(job(None, Some("scene".into())))],
            // Rooms are listed from the JSON; a broken file becomes a failed scene shape.
            FrontUnit::Room => match rooms(&json) {
                Ok(list) => list
                    .into_iter()
                    .map(|(id, ty)| Ok(job(Some(id), Some(ty))))
                    .collect(),
                Err(_) => vec![Ok(job(None, Some("scene".into())))],
            },
        }
    });
    Ok(Box::new(iter))
}

fn read_json(path: &Path, hash: Option<&mut Sha256>) -> Result<Value, LoadError> {
    let bytes = std::fs::read(path).map_err(|source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if let Some(h) = hash {
        h.update(&bytes);
    }
    serde_json::from_slice(&bytes).map_err(|e| LoadError::Invalid {
        path: path.to_path_buf(),
        message: format!("not valid scene JSON: {e}"),
    })
}

/// The rooms of a scene: `(instanceid, type)`, in file order.
pub fn rooms(json: &Path) -> Result<Vec<(String, String)>, LoadError> {
    let v = read_json(json, None)?;
    Ok(v["scene"]["room"]
        .as_array()
        .map(|rs| {
            rs.iter()
                .enumerate()
                .map(|(i, r)| {
                    let id = r["instanceid"]
                        .as_str()
                        .map(str::to_string)
                        .unwrap_or_else(|| format!("room{i}"));
                    let ty = r["type"].as_str().unwrap_or("room").to_string();
                    (id, ty)
                })
                .collect()
        })
        .unwrap_or_default())
}

fn invalid(path: &Path, message: String) -> LoadError {
    LoadError::Invalid {
        path: path.to_path_buf(),
        message,
    }
}

fn vec3(v: &Value, default: [f64; 3]) -> Option<[f64; 3]> {
    match v {
        Value::Null => Some(default),
        Value::Array(a) if a.len() == 3 => {
            let mut out = [0.0; 3];
            for (o, x) in out.iter_mut().zip(a) {
                *o = x.as_f64()?;
            }
            Some(out)
        }
        _ => None,
    }
}

/// Assembles a scene (or one room): the mesh, the files read, and warnings. `hash` is fed
/// the bytes of every file in the returned list, in its order, as they are read (a model
/// that fails to load leaves it unchanged).
pub fn assemble(
    job: &SceneJob,
    hash: &mut Sha256,
) -> Result<(Mesh, Vec<PathBuf>, Vec<String>), LoadError> {
    let path = &job.json;
    let v = read_json(path, Some(hash))?;
    let looks = materials::Looks::new(&v, job.textures.as_deref());
    let mut warnings = Vec::new();
    let arch = architecture(&v, path, &looks, &mut warnings)?;
    let furniture: HashMap<&str, &str> = v["furniture"]
        .as_array()
        .map(Vec::as_slice)
        .unwrap_or(&[])
        .iter()
        .filter_map(|f| Some((f["uid"].as_str()?, f["jid"].as_str()?)))
        .collect();
    let rooms = v["scene"]["room"]
        .as_array()
        .ok_or_else(|| invalid(path, "scene.room is missing or not a list".into()))?;
    let mut parts = Parts {
        job,
        arch,
        furniture,
        models: HashMap::new(),
        files: vec![path.clone()],
        warnings,
        hash,
    };
    let mut out = Mesh::default();
    let mut found_room = job.room.is_none();
    for (ri, room) in rooms.iter().enumerate() {
        let rid = room["instanceid"]
            .as_str()
            .map(str::to_string)
            .unwrap_or_else(|| format!("room{ri}"));
        if let Some(want) = &job.room {
            if *want != rid {
                continue;
            }
            found_room = true;
        }
        let children = room["children"].as_array().map(Vec::as_slice);
        for (ci, child) in children.unwrap_or(&[]).iter().enumerate() {
            let at = format!("room {rid} child {ci}");
            let r = child["ref"]
                .as_str()
                .ok_or_else(|| invalid(path, format!("{at} has no ref")))?;
            let placement = placement(child, &at, r, path)?;
            if let Some(mut m) = parts.part(r, &at)? {
                placement.apply(&mut m);
                out.append(&m);
            }
        }
    }
    if !found_room {
        return Err(invalid(path, format!("no room {:?}", job.room)));
    }
    let (files, warnings) = (parts.files, parts.warnings);
    if out.triangles.is_empty() {
        return Err(LoadError::NoTriangles {
            path: path.clone(),
            detail: if warnings.is_empty() {
                "the scene assembles to no triangles".into()
            } else {
                format!(
                    "the scene assembles to no triangles; skipped: {}",
                    warnings.join("; ")
                )
            },
        });
    }
    Ok((out, files, warnings))
}

/// The scene's architecture meshes (`mesh[]`) by uid, with their type and look.
fn architecture<'v>(
    v: &'v Value,
    path: &Path,
    looks: &materials::Looks,
    warnings: &mut Vec<String>,
) -> Result<HashMap<&'v str, (&'v str, Mesh)>, LoadError> {
    let mut arch = HashMap::new();
    let meshes = v["mesh"].as_array().map(Vec::as_slice).unwrap_or(&[]);
    for (i, m) in meshes.iter().enumerate() {
        let uid = m["uid"]
            .as_str()
            .ok_or_else(|| invalid(path, format!("mesh[{i}] has no uid")))?;
        let ty = m["type"].as_str().unwrap_or("");
        let mesh = architecture_mesh(m, (i, uid, path), looks, warnings)?;
        arch.insert(uid, (ty, mesh));
    }
    Ok(arch)
}

/// One `mesh[]` entry (`at`: its index, uid and file): `xyz` and `faces` lists, checked, its
/// authored normals, and its look (UVs, material).
fn architecture_mesh(
    m: &Value,
    (i, uid, path): (usize, &str, &Path),
    looks: &materials::Looks,
    warnings: &mut Vec<String>,
) -> Result<Mesh, LoadError> {
    let xyz: Vec<f64> = m["xyz"]
        .as_array()
        .ok_or_else(|| invalid(path, format!("mesh[{i}] ({uid}) has no xyz list")))?
        .iter()
        .map(|x| {
            x.as_f64()
                .ok_or_else(|| invalid(path, format!("mesh[{i}] ({uid}): xyz holds a non-number")))
        })
        .collect::<Result<_, _>>()?;
    let faces: Vec<u64> = m["faces"]
        .as_array()
        .ok_or_else(|| invalid(path, format!("mesh[{i}] ({uid}) has no faces list")))?
        .iter()
        .map(|x| {
            x.as_u64()
                .ok_or_else(|| invalid(path, format!("mesh[{i}] ({uid}): faces holds a non-index")))
        })
        .collect::<Result<_, _>>()?;
    if !xyz.len().is_multiple_of(3) || !faces.len().is_multiple_of(3) {
        return Err(invalid(
            path,
            format!("mesh[{i}] ({uid}): xyz or faces length is not a multiple of 3"),
        ));
    }
    let n = (xyz.len() / 3) as u64;
    if let Some(bad) = faces.iter().find(|&&f| f >= n) {
        return Err(invalid(
            path,
            format!("mesh[{i}] ({uid}): face index {bad} but {n} vertices"),
        ));
    }
    let triangles: Vec<[u32; 3]> = faces
        .chunks(3)
        .map(|c| [c[0] as u32, c[1] as u32, c[2] as u32])
        .collect();
    // `normal` (one per vertex, as 3D-FRONT stores it) is optional; a list of another length
    // or with non-numbers is not used.
    let normal: Option<Vec<f32>> = m["normal"]
        .as_array()
        .filter(|a| a.len() == xyz.len())
        .and_then(|a| a.iter().map(|x| x.as_f64().map(|v| v as f32)).collect());
    let normals = match normal {
        Some(n) => triangles
            .iter()
            .map(|t| corner_normal_sum(t.map(|v| Some([0, 1, 2].map(|a| n[3 * v as usize + a])))))
            .collect(),
        None => Vec::new(),
    };
    let faces = FaceData {
        normals,
        ..looks.face_data(m, &triangles, warnings)
    };
    Ok(Mesh {
        positions: xyz
            .chunks(3)
            .map(|c| [c[0] as f32, c[1] as f32, c[2] as f32])
            .collect(),
        triangles,
        faces,
    })
}

/// Where a room child goes: `v' = R(q)(s * v) + pos`.
struct Placement {
    q: DQuat,
    scale: DVec3,
    pos: DVec3,
}

impl Placement {
    /// Moves `m` into the scene; a mirroring scale reverses the winding to keep it outward.
    /// Authored normals turn with it (`R(q)(n / s)`, the inverse transpose).
    fn apply(&self, m: &mut Mesh) {
        let (q, s, t) = (self.q, self.scale, self.pos);
        for p in &mut m.positions {
            let v = q * (DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) * s) + t;
            *p = [v.x as f32, v.y as f32, v.z as f32];
        }
        if s.x * s.y * s.z != 0.0 {
            for n in &mut m.faces.normals {
                let v = q * (DVec3::new(n[0] as f64, n[1] as f64, n[2] as f64) / s);
                *n = [v.x as f32, v.y as f32, v.z as f32];
            }
        }
        if s.x * s.y * s.z < 0.0 {
            for (f, t) in m.triangles.iter_mut().enumerate() {
                t.swap(1, 2);
                m.faces.flip(f);
            }
        }
    }
}

/// A child's `pos`, `scale` and `rot` (quaternion `[x, y, z, w]`), checked.
fn placement(child: &Value, at: &str, r: &str, path: &Path) -> Result<Placement, LoadError> {
    let pos = vec3(&child["pos"], [0.0; 3])
        .ok_or_else(|| invalid(path, format!("{at} ({r}): pos is not 3 numbers")))?;
    let scale = vec3(&child["scale"], [1.0; 3])
        .ok_or_else(|| invalid(path, format!("{at} ({r}): scale is not 3 numbers")))?;
    let rot: Vec<f64> = match &child["rot"] {
        Value::Null => vec![0.0, 0.0, 0.0, 1.0],
        Value::Array(a) => a.iter().filter_map(Value::as_f64).collect(),
        _ => Vec::new(),
    };
    if rot.len() != 4 {
        return Err(invalid(
            path,
            format!("{at} ({r}): rot is not a quaternion [x, y, z, w]"),
        ));
    }
    let q = DQuat::from_xyzw(rot[0], rot[1], rot[2], rot[3]);
    if !q.is_finite() || q.length() <= 1e-9 {
        return Err(invalid(
            path,
            format!("{at} ({r}): rot {rot:?} has zero length"),
        ));
    }
    Ok(Placement {
        q: q.normalize(),
        scale: DVec3::from_array(scale),
        pos: DVec3::from_array(pos),
    })
}

/// What a scene's children refer to: architecture meshes, furniture models (loaded once
/// each), and the files read and warnings so far.
struct Parts<'a, 'v> {
    job: &'a SceneJob,
    arch: HashMap<&'v str, (&'v str, Mesh)>,
    furniture: HashMap<&'v str, &'v str>,
    models: HashMap<String, Result<Mesh, String>>,
    files: Vec<PathBuf>,
    warnings: Vec<String>,
    hash: &'a mut Sha256,
}

impl Parts<'_, '_> {
    /// The mesh a child's `ref` names, in its own frame; `None` when it is skipped (a mesh
    /// type not selected, or, without `strict`, a missing model or unknown ref).
    fn part(&mut self, r: &str, at: &str) -> Result<Option<Mesh>, LoadError> {
        let (job, path) = (self.job, &self.job.json);
        if let Some((ty, m)) = self.arch.get(r) {
            let wanted = job.mesh_types.is_empty() || job.mesh_types.iter().any(|t| t == ty);
            return Ok(wanted.then(|| m.clone()));
        }
        let Some(jid) = self.furniture.get(r).copied() else {
            let msg = format!("{at}: ref {r} names neither a furniture uid nor a mesh uid");
            if job.strict {
                return Err(invalid(path, msg));
            }
            self.warnings.push(msg);
            return Ok(None);
        };
        match self.model(jid) {
            Ok(m) => Ok(Some(m.clone())),
            Err(e) if job.strict => Err(invalid(
                path,
                format!("{at}: furniture {r} (model {jid}) is missing or unreadable (strict): {e}"),
            )),
            Err(e) => {
                let msg = format!("{at}: furniture {r} (model {jid}) skipped: {e}");
                self.warnings.push(msg);
                Ok(None)
            }
        }
    }

    /// The furniture model `jid`, loaded (and hashed) the first time it is used.
    fn model(&mut self, jid: &str) -> Result<&Mesh, String> {
        let (job, hash, files) = (self.job, &mut *self.hash, &mut self.files);
        let entry = self.models.entry(jid.to_string()).or_insert_with(|| {
            let file = job.models.join(jid).join("raw_model.obj");
            let mut h = hash.clone();
            match load::load_path_hashed(&file, &mut h) {
                Ok(l) => {
                    *hash = h;
                    files.push(file);
                    Ok(l.mesh)
                }
                Err(e) => Err(e.to_string()),
            }
        });
        entry.as_ref().map_err(Clone::clone)
    }
}
