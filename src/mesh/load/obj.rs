//! Wavefront OBJ reading: the fast parallel path ([`super::obj_fast`]) for files it can
//! read exactly, else (the careful path) a validating pre-pass that keeps only positions,
//! faces, groups and `mtllib`, then tobj for triangulation; `.mtl` materials (`Kd`, `d`,
//! `map_Kd`) for the faces' `usemtl`.
//!
//! The pre-pass exists because tobj 4.0.5 reports errors without a line or face number
//! (`FaceVertexOutOfBounds`), overflows and panics in debug builds on an out-of-range negative
//! texture/normal reference such as `f 1/-5/1`, rejects files in which only some vertices carry
//! colours, fails on a bare `usemtl`, and triangulates `l` polylines of three or more points as
//! if they were faces. Texture coordinates, colours, materials, points and lines are dropped
//! before tobj sees the text; vertex normals (`vn`), texture coordinates (`vt`) and `usemtl`
//! are read by the pre-pass itself, which gives each triangle of tobj's fan triangulation the
//! sum of its corner normals (the authored normals orientation weighs), its corner UVs and
//! its material.

use std::cell::RefCell;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::quote::quote;
use super::{LoadError, Loaded, index_base};
use crate::mesh::{Material, Mesh, TextureRef, corner_normal_sum};

/// Reads an OBJ from `bytes`. `dir` is where `mtllib` files are looked up (`None` for
/// in-memory input: a `mtllib` then only gives a warning).
///
/// The fast parallel path ([`super::obj_fast`]) reads most files; whatever it declines (any
/// error, any warning that names a line) is read again by the careful path, which finds and
/// reports it. Both give the same mesh and warnings.
pub(super) fn load(bytes: &[u8], name: &Path, dir: Option<&Path>) -> Result<Loaded, LoadError> {
    match load_fast(bytes, name, dir) {
        Some(loaded) => Ok(loaded),
        None => load_careful(bytes, name, dir),
    }
}

/// The fast path: `None` when the careful path must read the file.
pub(super) fn load_fast(bytes: &[u8], name: &Path, dir: Option<&Path>) -> Option<Loaded> {
    let fast = super::obj_fast::parse(bytes)?;
    let mtl_warnings = RefCell::new(Vec::new());
    let mut mtl = Vec::new();
    for lib in &fast.mtllibs {
        // As tobj does: each `mtllib` in turn, their materials appended; a broken one
        // leaves only its warning.
        if let Ok((mut m, _)) = material(Path::new(lib), name, dir, &mtl_warnings) {
            mtl.append(&mut m);
        }
    }
    let mut warnings = mtl_warnings.into_inner();
    warnings.extend(points_lines_warning(name, fast.points_lines));
    let mut mesh = fast.mesh;
    let first_lib = fast.mtllibs.first().map(String::as_str);
    (mesh.faces.material, mesh.faces.materials) = face_materials(
        &fast.material_names,
        &fast.face_materials,
        &mtl,
        mtl_dir(first_lib, dir).as_deref(),
        name,
        &mut warnings,
    );
    Some(Loaded {
        mesh,
        files: Vec::new(),
        warnings,
    })
}

/// The careful path: the validating pre-pass (errors with line numbers) and tobj.
pub(super) fn load_careful(
    bytes: &[u8],
    name: &Path,
    dir: Option<&Path>,
) -> Result<Loaded, LoadError> {
    let text = String::from_utf8_lossy(bytes);
    let mut warnings = Vec::new();
    let clean = sanitise(&text, name, &mut warnings)?;
    if clean.faces == 0 && looks_binary(bytes) {
        return Err(LoadError::invalid(
            name,
            "not a text OBJ file (binary content: NUL bytes or mostly non-text bytes, no faces)",
        ));
    }
    if clean.faces == 0 {
        return Err(LoadError::NoTriangles {
            path: name.to_path_buf(),
            detail: format!(
                "the file has {} vertices and no faces with three or more vertices",
                clean.vertices
            ),
        });
    }

    let mtl_warnings = RefCell::new(Vec::new());
    // `..Default::default()` covers tobj's feature-gated fields (`merging`, `reordering`),
    // which are off here but may be switched on by feature unification elsewhere.
    #[allow(clippy::needless_update)]
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
        ..Default::default()
    };
    let result = tobj::load_obj_buf(&mut clean.text.as_bytes(), &options, |mtl| {
        material(mtl, name, dir, &mtl_warnings)
    });
    let (models, mtl) = result.map_err(|e| LoadError::invalid(name, tobj_message(e)))?;
    // A failed `.mtl` has already produced a warning: its faces get the neutral material.
    let mtl = mtl.unwrap_or_default();
    warnings.splice(0..0, mtl_warnings.into_inner());

    let mut mesh = Mesh::default();
    for model in &models {
        let m = &model.mesh;
        let base = index_base(mesh.positions.len(), name)?;
        let count = m.positions.len() / 3;
        mesh.positions
            .extend(m.positions.chunks_exact(3).map(|c| [c[0], c[1], c[2]]));
        for t in m.indices.chunks_exact(3) {
            let mut tri = [0u32; 3];
            for (out, &i) in tri.iter_mut().zip(t) {
                if i as usize >= count {
                    return Err(LoadError::invalid(
                        name,
                        format!(
                            "object '{}': tobj produced index {i} for {count} positions",
                            model.name
                        ),
                    ));
                }
                *out = base.checked_add(i).ok_or_else(|| {
                    LoadError::invalid(name, "too many vertices for 32-bit indices")
                })?;
            }
            mesh.triangles.push(tri);
        }
    }
    if mesh.triangles.is_empty() {
        return Err(LoadError::NoTriangles {
            path: name.to_path_buf(),
            detail: "tobj produced no triangles".to_string(),
        });
    }
    if clean.face_normals.len() == mesh.triangles.len() {
        mesh.faces.normals = clean.face_normals;
    } else if !clean.face_normals.is_empty() {
        warnings.push(format!(
            "{}: vertex normals ignored (tobj made {} triangles, the normals cover {})",
            name.display(),
            mesh.triangles.len(),
            clean.face_normals.len()
        ));
    }
    if clean.face_uvs.len() == mesh.triangles.len() {
        mesh.faces.uvs = clean.face_uvs;
    }
    if clean.face_materials.len() == mesh.triangles.len() {
        let first_lib = clean
            .text
            .lines()
            .find_map(|l| l.strip_prefix("mtllib "))
            .map(str::trim);
        let mtl_dir = mtl_dir(first_lib, dir);
        (mesh.faces.material, mesh.faces.materials) = face_materials(
            &clean.material_names,
            &clean.face_materials,
            &mtl,
            mtl_dir.as_deref(),
            name,
            &mut warnings,
        );
    }
    Ok(Loaded {
        mesh,
        files: Vec::new(),
        warnings,
    })
}

/// The folder of the first `mtllib` file, `first_lib` (texture paths are relative to it).
fn mtl_dir(first_lib: Option<&str>, dir: Option<&Path>) -> Option<PathBuf> {
    let dir = dir?;
    let lib = first_lib?;
    let full = dir.join(lib);
    Some(
        full.parent()
            .map_or_else(|| dir.to_path_buf(), Path::to_path_buf),
    )
}

/// True when `bytes` do not look like text: a NUL byte, or more than a tenth of the first
/// 64 KiB outside printable ASCII, whitespace and valid UTF-8.
fn looks_binary(bytes: &[u8]) -> bool {
    let head = &bytes[..bytes.len().min(1 << 16)];
    if head.contains(&0) {
        return true;
    }
    let text = String::from_utf8_lossy(head);
    let odd = text
        .chars()
        .filter(|c| *c == char::REPLACEMENT_CHARACTER || (c.is_control() && !c.is_whitespace()))
        .count();
    odd * 10 > text.chars().count()
}

/// The OBJ text reduced to what tobj needs, with counts for messages.
struct Clean {
    /// `v`, `f` (absolute 1-based position indices only), `o`, `g` and `mtllib` lines.
    text: String,
    /// Number of `v` lines.
    vertices: usize,
    /// Number of faces with at least three vertices.
    faces: usize,
    /// Per triangle of the fan triangulation, the sum of its corner normals (`vn`); empty
    /// when the file has none or they are unusable.
    face_normals: Vec<[f32; 3]>,
    /// Per triangle, its corners' texture coordinates (`vt`); empty when the file has none
    /// or they are unusable.
    face_uvs: Vec<[[f32; 2]; 3]>,
    /// The names given to `usemtl`, in order of first use.
    material_names: Vec<String>,
    /// Per triangle, its index into `material_names` (`u32::MAX`: before any `usemtl`).
    face_materials: Vec<u32>,
}

/// Validates positions and face references (reporting face and line numbers) and rewrites the
/// file for tobj.
fn sanitise(text: &str, name: &Path, warnings: &mut Vec<String>) -> Result<Clean, LoadError> {
    let mut s = Sanitiser {
        name,
        total_vertices: 0,
        total_normals: 0,
        lines: text.lines().count(),
        ends_with_newline: text.ends_with('\n'),
        out: String::with_capacity(text.len() / 2),
        vertices: 0,
        face_no: 0,
        faces: 0,
        short_faces: 0,
        points_lines: 0,
        ignored_w: 0,
        truncated_face: None,
        refs: Vec::new(),
        non_finite: Vec::new(),
        normals: Vec::new(),
        normal_refs: Vec::new(),
        corner_normals: Vec::new(),
        bad_normals: None,
        total_texcoords: 0,
        texcoords: Vec::new(),
        uv_refs: Vec::new(),
        corner_uvs: Vec::new(),
        bad_uvs: None,
        material_names: Vec::new(),
        current_material: u32::MAX,
        face_materials: Vec::new(),
    };
    for l in text.lines() {
        match l.split_whitespace().next() {
            Some("v") => s.total_vertices += 1,
            Some("vn") => s.total_normals += 1,
            Some("vt") => s.total_texcoords += 1,
            _ => {}
        }
    }
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        match key {
            "v" => s.vertex(words, raw, line_no)?,
            "vn" => s.normal(words, line_no),
            "vt" => s.texcoord(words, line_no),
            "usemtl" => s.use_material(line.trim_start()[key.len()..].trim()),
            "f" => s.face(words, line_no)?,
            "l" | "p" => s.points_lines += 1,
            "o" | "g" | "mtllib" => {
                let rest = line.trim_start()[key.len()..].trim();
                if !rest.is_empty() {
                    let _ = writeln!(s.out, "{key} {rest}");
                }
            }
            // vp, s, and anything unknown: not needed.
            _ => {}
        }
    }
    s.warn(warnings);
    let face_normals = s.face_normals(warnings);
    let face_uvs = s.face_uvs(warnings);
    Ok(Clean {
        text: s.out,
        vertices: s.vertices,
        faces: s.faces,
        face_normals,
        face_uvs,
        material_names: s.material_names,
        face_materials: s.face_materials,
    })
}

/// The state of [`sanitise`]'s one pass over the lines.
struct Sanitiser<'a> {
    name: &'a Path,
    /// `v` lines in the whole file (positive references count into all of them).
    total_vertices: usize,
    lines: usize,
    ends_with_newline: bool,
    out: String,
    /// `v` lines so far.
    vertices: usize,
    /// `f` lines so far.
    face_no: usize,
    /// Faces kept (three vertices or more).
    faces: usize,
    short_faces: usize,
    points_lines: usize,
    ignored_w: usize,
    truncated_face: Option<usize>,
    /// The resolved references of the current face.
    refs: Vec<usize>,
    /// Vertices (1-based number, line, text) with a NaN or infinite coordinate, in file order.
    non_finite: Vec<(usize, usize, String)>,
    /// `vn` lines in the whole file.
    total_normals: usize,
    /// The `vn` vectors so far.
    normals: Vec<[f32; 3]>,
    /// The normal references of the current face (0-based, `u32::MAX`: none).
    normal_refs: Vec<u32>,
    /// Per triangle of the fan triangulation, its corners' normal references.
    corner_normals: Vec<[u32; 3]>,
    /// The first unusable `vn` line or reference, which turns the file's normals off.
    bad_normals: Option<String>,
    /// `vt` lines in the whole file.
    total_texcoords: usize,
    /// The `vt` coordinates so far.
    texcoords: Vec<[f32; 2]>,
    /// The texture references of the current face (0-based, `u32::MAX`: none).
    uv_refs: Vec<u32>,
    /// Per triangle of the fan triangulation, its corners' texture references.
    corner_uvs: Vec<[u32; 3]>,
    /// The first unusable `vt` line or reference, which turns the file's UVs off.
    bad_uvs: Option<String>,
    /// The names given to `usemtl`, in order of first use.
    material_names: Vec<String>,
    /// The index of the current `usemtl` name (`u32::MAX`: none yet).
    current_material: u32,
    /// Per triangle of the fan triangulation, its material name's index.
    face_materials: Vec<u32>,
}

impl Sanitiser<'_> {
    /// A `v` line: three readable coordinates, an optional nonzero `w`.
    fn vertex<'w>(
        &mut self,
        words: impl Iterator<Item = &'w str>,
        raw: &str,
        line_no: usize,
    ) -> Result<(), LoadError> {
        let c: Vec<&str> = words.take(5).collect();
        let ok = c.len() >= 3 && c[..3].iter().all(|s| s.parse::<f32>().is_ok());
        if !ok {
            return Err(LoadError::invalid(
                self.name,
                format!(
                    "line {line_no}: cannot read vertex position '{}'",
                    quote(raw.trim())
                ),
            ));
        }
        if c[..3]
            .iter()
            .any(|s| s.parse::<f32>().is_ok_and(|v| !v.is_finite()))
        {
            self.non_finite
                .push((self.vertices + 1, line_no, raw.trim().to_string()));
        }
        let _ = write!(self.out, "v {} {} {}", c[0], c[1], c[2]);
        // `v x y z w` divides by w; anything else after x y z (colours) is dropped.
        if c.len() == 4 {
            match c[3].parse::<f32>() {
                Ok(w) if w != 0.0 && w.is_finite() => {
                    let _ = write!(self.out, " {}", c[3]);
                }
                _ => self.ignored_w += 1,
            }
        }
        self.out.push('\n');
        self.vertices += 1;
        Ok(())
    }

    /// An `f` line: every reference resolved and finite; fewer than three vertices are
    /// counted and dropped.
    fn face<'w>(
        &mut self,
        words: impl Iterator<Item = &'w str>,
        line_no: usize,
    ) -> Result<(), LoadError> {
        self.face_no += 1;
        self.refs.clear();
        self.normal_refs.clear();
        self.uv_refs.clear();
        for tok in words {
            let r = self.reference(tok, line_no)?;
            self.refs.push(r);
            let n = self.normal_reference(tok, line_no);
            self.normal_refs.push(n);
            let t = self.uv_reference(tok, line_no);
            self.uv_refs.push(t);
        }
        let face_no = self.face_no;
        if let Some((v, at, t)) = self.refs.iter().find_map(|r| {
            let at = self.non_finite.binary_search_by_key(r, |x| x.0).ok()?;
            self.non_finite.get(at)
        }) {
            return Err(LoadError::invalid(
                self.name,
                format!(
                    "face {face_no} (line {line_no}) uses vertex {v} (line {at}: '{}'), \
                     whose position is not finite (NaN, infinite, or beyond the 32-bit float range)",
                    quote(t)
                ),
            ));
        }
        if self.refs.len() < 3 {
            if line_no == self.lines && !self.ends_with_newline {
                self.truncated_face = Some(line_no);
            }
            self.short_faces += 1;
            return Ok(());
        }
        self.out.push('f');
        for r in &self.refs {
            let _ = write!(self.out, " {r}");
        }
        self.out.push('\n');
        self.faces += 1;
        // tobj's fan: (0, k, k + 1).
        let n = &self.normal_refs;
        for k in (1..n.len() - 1).filter(|_| self.total_normals > 0) {
            self.corner_normals.push([n[0], n[k], n[k + 1]]);
        }
        let t = &self.uv_refs;
        for k in (1..t.len() - 1).filter(|_| self.total_texcoords > 0) {
            self.corner_uvs.push([t[0], t[k], t[k + 1]]);
        }
        let m = self.current_material;
        self.face_materials
            .extend(std::iter::repeat_n(m, self.refs.len() - 2));
        Ok(())
    }

    /// A `usemtl` line: the faces after it use material `name` (an empty name: none).
    fn use_material(&mut self, name: &str) {
        if name.is_empty() {
            self.current_material = u32::MAX;
            return;
        }
        let at = match self.material_names.iter().position(|n| n == name) {
            Some(i) => i,
            None => {
                self.material_names.push(name.to_string());
                self.material_names.len() - 1
            }
        };
        self.current_material = at as u32;
    }

    /// A `vt` line: two finite numbers (a third, `w`, is ignored), else the file's UVs are
    /// not used.
    fn texcoord<'w>(&mut self, words: impl Iterator<Item = &'w str>, line_no: usize) {
        let c: Vec<f32> = words.take(2).filter_map(|s| s.parse().ok()).collect();
        if c.len() == 2 && c.iter().all(|x| x.is_finite()) {
            self.texcoords.push([c[0], c[1]]);
        } else if c.len() == 1 && c[0].is_finite() {
            self.texcoords.push([c[0], 0.0]);
        } else {
            self.texcoords.push([0.0; 2]);
            self.bad_uvs
                .get_or_insert_with(|| format!("line {line_no}: unreadable texture coordinate"));
        }
    }

    /// The texture reference of a face corner `v/vt/vn` (0-based), `u32::MAX` when it has
    /// none; an unreadable or out-of-range one turns the file's UVs off.
    fn uv_reference(&mut self, tok: &str, line_no: usize) -> u32 {
        let Some(vt) = tok.split('/').nth(1).filter(|s| !s.is_empty()) else {
            return u32::MAX;
        };
        match resolve(vt, self.total_texcoords, self.texcoords.len()) {
            Some(r) => r,
            None => {
                self.bad_uvs.get_or_insert_with(|| {
                    format!(
                        "face {} (line {line_no}): texture reference '{}' is invalid",
                        self.face_no,
                        quote(vt)
                    )
                });
                u32::MAX
            }
        }
    }

    /// Each triangle's corner UVs, or nothing when the file has none or an unusable one
    /// (with a warning). Corners without a reference get `[0, 0]`.
    fn face_uvs(&self, warnings: &mut Vec<String>) -> Vec<[[f32; 2]; 3]> {
        let any = self.corner_uvs.iter().flatten().any(|&r| r != u32::MAX);
        if !any {
            return Vec::new();
        }
        if let Some(why) = &self.bad_uvs {
            warnings.push(format!(
                "{}: texture coordinates ignored ({why})",
                self.name.display()
            ));
            return Vec::new();
        }
        let get = |r: u32| self.texcoords.get(r as usize).copied().unwrap_or([0.0; 2]);
        self.corner_uvs.iter().map(|c| c.map(get)).collect()
    }

    /// A `vn` line: three finite numbers, else the file's normals are not used.
    fn normal<'w>(&mut self, words: impl Iterator<Item = &'w str>, line_no: usize) {
        let c: Vec<f32> = words.take(3).filter_map(|s| s.parse().ok()).collect();
        if c.len() == 3 && c.iter().all(|x| x.is_finite()) {
            self.normals.push([c[0], c[1], c[2]]);
        } else {
            self.normals.push([0.0; 3]);
            self.bad_normals
                .get_or_insert_with(|| format!("line {line_no}: unreadable vertex normal"));
        }
    }

    /// The normal reference of a face corner `v/vt/vn` (0-based), `u32::MAX` when it has
    /// none; an unreadable or out-of-range one turns the file's normals off.
    fn normal_reference(&mut self, tok: &str, line_no: usize) -> u32 {
        let Some(vn) = tok.split('/').nth(2).filter(|s| !s.is_empty()) else {
            return u32::MAX;
        };
        let resolved = match vn.parse::<i64>() {
            Ok(i) if i > 0 && (i as usize) <= self.total_normals => Some(i as usize - 1),
            Ok(i) if i < 0 && (i.unsigned_abs() as usize) <= self.normals.len() => {
                Some(self.normals.len() - i.unsigned_abs() as usize)
            }
            _ => None,
        };
        match resolved.and_then(|r| u32::try_from(r).ok()) {
            Some(r) => r,
            None => {
                self.bad_normals.get_or_insert_with(|| {
                    format!(
                        "face {} (line {line_no}): normal reference '{}' is invalid",
                        self.face_no,
                        quote(vn)
                    )
                });
                u32::MAX
            }
        }
    }

    /// Each triangle's authored normal (the sum of its corners' `vn`), or nothing when the
    /// file has no normals or an unusable one (with a warning).
    fn face_normals(&self, warnings: &mut Vec<String>) -> Vec<[f32; 3]> {
        let any = self.corner_normals.iter().flatten().any(|&r| r != u32::MAX);
        if !any {
            return Vec::new();
        }
        if let Some(why) = &self.bad_normals {
            warnings.push(format!(
                "{}: vertex normals ignored ({why})",
                self.name.display()
            ));
            return Vec::new();
        }
        let get = |r: u32| self.normals.get(r as usize).copied();
        self.corner_normals
            .iter()
            .map(|c| corner_normal_sum(c.map(get)))
            .collect()
    }

    /// One vertex reference of a face, resolved to a 1-based absolute index.
    fn reference(&self, tok: &str, line_no: usize) -> Result<usize, LoadError> {
        let (name, face_no, vertices) = (self.name, self.face_no, self.vertices);
        let v = tok.split('/').next().unwrap_or("");
        let idx: i64 = v.parse().map_err(|_| {
            LoadError::invalid(
                name,
                format!(
                    "face {face_no} (line {line_no}): cannot read vertex reference '{}'",
                    quote(tok)
                ),
            )
        })?;
        // Positive references are 1-based into all vertices of the file; negative
        // ones count back from the last vertex defined before the face.
        let (resolved, against) = if idx > 0 {
            let r = usize::try_from(idx)
                .ok()
                .filter(|&r| r <= self.total_vertices);
            (r, self.total_vertices)
        } else {
            let back = usize::try_from(idx.unsigned_abs()).unwrap_or(usize::MAX);
            let r = (idx < 0 && back <= vertices).then(|| vertices - back + 1);
            (r, vertices)
        };
        if idx == 0 {
            return Err(LoadError::invalid(
                name,
                format!(
                    "face {face_no} (line {line_no}): vertex reference 0 is invalid \
                     (OBJ indices start at 1; negative ones count back from the last vertex)"
                ),
            ));
        }
        resolved.ok_or_else(|| LoadError::FaceIndex {
            path: name.to_path_buf(),
            face: face_no,
            line: Some(line_no),
            vertex: idx,
            vertex_count: against,
        })
    }

    /// The pass's warnings: short faces, points and lines, ignored `w`.
    fn warn(&self, warnings: &mut Vec<String>) {
        let file = self.name.display();
        if self.short_faces > 0 {
            let cut = self.truncated_face.map_or_else(String::new, |l| {
                format!(
                    " (the last one, line {l}, ends the file without a newline: the file may be truncated)"
                )
            });
            warnings.push(format!(
                "{file}: {} faces with fewer than three vertices ignored{cut}",
                self.short_faces
            ));
        }
        warnings.extend(points_lines_warning(self.name, self.points_lines));
        if self.ignored_w > 0 {
            warnings.push(format!(
                "{file}: {} vertices with a zero or unreadable w ignored the w",
                self.ignored_w
            ));
        }
    }
}

/// A 1-based (or negative, counting back from the `so_far` defined before) OBJ reference
/// `text` into `total` elements, 0-based; `None` when unreadable or out of range.
fn resolve(text: &str, total: usize, so_far: usize) -> Option<u32> {
    let r = match text.parse::<i64>() {
        Ok(i) if i > 0 && (i as usize) <= total => Some(i as usize - 1),
        Ok(i) if i < 0 && (i.unsigned_abs() as usize) <= so_far => {
            Some(so_far - i.unsigned_abs() as usize)
        }
        _ => None,
    };
    r.and_then(|r| u32::try_from(r).ok())
}

/// The faces' materials: the file's `usemtl` names looked up in its `.mtl` materials
/// (`Kd`, `d`, `map_Kd` relative to the `.mtl`'s folder); a name the `.mtl` does not define
/// and faces before any `usemtl` get the neutral material. Nothing when the file names no
/// material.
fn face_materials(
    names: &[String],
    per_face: &[u32],
    mtl: &[tobj::Material],
    mtl_dir: Option<&Path>,
    file: &Path,
    warnings: &mut Vec<String>,
) -> (Vec<u32>, Vec<Material>) {
    if names.is_empty() {
        return (Vec::new(), Vec::new());
    }
    let mut materials: Vec<Material> = names
        .iter()
        .map(|n| match mtl.iter().find(|m| &m.name == n) {
            Some(m) => from_mtl(m, mtl_dir),
            None => {
                if !mtl.is_empty() {
                    warnings.push(format!(
                        "{}: material '{}' is not in its .mtl, the neutral material is used",
                        file.display(),
                        quote(n)
                    ));
                }
                Material {
                    name: n.clone(),
                    ..Material::neutral()
                }
            }
        })
        .collect();
    let neutral = materials.len() as u32;
    if per_face.contains(&u32::MAX) {
        materials.push(Material::neutral());
    }
    let faces = per_face
        .iter()
        .map(|&m| if m == u32::MAX { neutral } else { m })
        .collect();
    (faces, materials)
}

/// One `.mtl` material as the renderer sees it.
fn from_mtl(m: &tobj::Material, dir: Option<&Path>) -> Material {
    let [r, g, b] = m.diffuse.unwrap_or([0.8; 3]);
    let a = m.dissolve.unwrap_or(1.0);
    let clamp = |x: f32| {
        if x.is_finite() {
            x.clamp(0.0, 1.0)
        } else {
            0.8
        }
    };
    let texture = m.diffuse_texture.as_ref().and_then(|t| {
        // `map_Kd -s 1 1 1 file.png`: the file is the last word.
        let file = t.split_whitespace().last()?.replace('\\', "/");
        Some(TextureRef::File(match dir {
            Some(d) => d.join(file),
            None => PathBuf::from(file),
        }))
    });
    Material {
        name: m.name.clone(),
        base_color: [clamp(r), clamp(g), clamp(b), clamp(a)],
        texture,
    }
}

/// The warning for `count` ignored `p` and `l` elements, if any.
fn points_lines_warning(name: &Path, count: usize) -> Option<String> {
    (count > 0).then(|| {
        format!(
            "{}: {count} point ('p') and line ('l') elements ignored",
            name.display()
        )
    })
}

/// The material loader given to tobj: reads the `.mtl`, warning when it is missing or
/// broken. Returning an error makes tobj carry on without materials.
fn material(
    mtl: &Path,
    name: &Path,
    dir: Option<&Path>,
    warnings: &RefCell<Vec<String>>,
) -> tobj::MTLLoadResult {
    let warn = |w: String| warnings.borrow_mut().push(w);
    let Some(dir) = dir else {
        warn(format!(
            "{}: mtllib '{}' is not loaded for in-memory input, materials ignored",
            name.display(),
            mtl.display()
        ));
        return Err(tobj::LoadError::OpenFileFailed);
    };
    let full = dir.join(mtl);
    let bytes = match std::fs::read(&full) {
        Ok(b) => b,
        Err(e) => {
            warn(format!(
                "{}: cannot read ({e}), materials ignored",
                full.display()
            ));
            return Err(tobj::LoadError::OpenFileFailed);
        }
    };
    let text = String::from_utf8_lossy(&bytes);
    // tobj 4.0.5 panics on a colour statement with fewer than three values: refuse it here.
    for (i, line) in text.lines().enumerate() {
        let mut w = line.split_whitespace();
        if let Some(k @ ("Ka" | "Kd" | "Ks" | "Ke")) = w.next()
            && w.count() < 3
        {
            warn(format!(
                "{}: line {}: '{k}' needs three values, materials ignored",
                full.display(),
                i + 1
            ));
            return Err(tobj::LoadError::MaterialParseError);
        }
    }
    tobj::load_mtl_buf(&mut text.as_bytes()).inspect_err(|&e| {
        warn(format!(
            "{}: {}, materials ignored",
            full.display(),
            tobj_message(e)
        ))
    })
}

/// A clear message for each tobj error.
fn tobj_message(e: tobj::LoadError) -> String {
    use tobj::LoadError as E;
    let m = match e {
        E::OpenFileFailed => "cannot open the file",
        E::ReadError => "read error (the file is not readable text)",
        E::UnrecognizedCharacter => "unrecognised character",
        E::PositionParseError => "a vertex position ('v' line) cannot be parsed",
        E::ScalingByZeroError => "a vertex has w = 0 (division by zero)",
        E::ColorParseError => "a vertex colour has the wrong number of components",
        E::NormalParseError => "a vertex normal ('vn' line) cannot be parsed",
        E::TexcoordParseError => "a texture coordinate ('vt' line) cannot be parsed",
        E::FaceParseError => "a face ('f' line) cannot be parsed",
        E::MaterialParseError => "a material statement cannot be parsed",
        E::InvalidObjectName => "an object, group or material has an empty name",
        E::InvalidPolygon => "a face has fewer than three vertices",
        E::FaceVertexOutOfBounds => {
            "a face refers to a vertex that does not exist (or is defined only after the face's group ends)"
        }
        E::FaceTexCoordOutOfBounds => "a face refers to a texture coordinate that does not exist",
        E::FaceNormalOutOfBounds => "a face refers to a normal that does not exist",
        E::FaceColorOutOfBounds => "a face refers to a vertex colour that does not exist",
        E::InvalidLoadOptionConfig => "internal error: contradictory tobj load options",
        E::GenericFailure => "tobj failed (unspecified error)",
    };
    m.to_string()
}
