//! The fast OBJ path: line chunks parsed in parallel and the mesh assembled exactly as the
//! careful path (the sanitiser in [`super::obj`] plus tobj) builds it, for files that need no
//! error and no located warning.
//!
//! [`parse`] reads the same lines with the same `&str` functions as the sanitiser (so the
//! same tokens become the same `f32`s) and reproduces what tobj does with the sanitised
//! text: a model per named `o`/`g` that follows faces, each model's positions in the order
//! its faces first use them, fans `(0, k, k + 1)`; and what the sanitiser reads itself: the
//! fans' corner normals (`vn`) and texture coordinates (`vt`), and each triangle's `usemtl`
//! name (names in order of first `usemtl`). References are global across chunks: each chunk
//! counts its `v`, `vn` and `vt` lines before every face, so relative (negative) ones
//! resolve as in one pass. It gives up (`None`) on anything the careful path turns into an
//! error or a warning that names a line: unreadable or non-finite numbers, bad or
//! out-of-range references, faces of fewer than three vertices, `v x y z w`, unusable
//! normals or texture coordinates, invalid UTF-8, no faces. The caller then runs the careful
//! path, which finds the line and reports it, so errors and line numbers never change.

use rayon::prelude::*;

use crate::mesh::{Mesh, corner_normal_sum};

/// What the fast path read: the mesh as the careful path makes it, and what the caller
/// still has to do or say.
#[derive(Debug)]
pub(super) struct Fast {
    /// Positions, triangles and authored normals.
    pub mesh: Mesh,
    /// The `mtllib` names, in file order (the caller checks them as tobj would).
    pub mtllibs: Vec<String>,
    /// The `usemtl` names, in order of first use.
    pub material_names: Vec<String>,
    /// Per triangle, its index into `material_names` (`u32::MAX`: before any `usemtl` or
    /// after an empty one); empty when there are no names.
    pub face_materials: Vec<u32>,
    /// `p` and `l` lines (ignored, with a warning).
    pub points_lines: usize,
}

/// One chunk of whole lines, parsed.
#[derive(Debug, Default)]
struct Chunk {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    texcoords: Vec<[f32; 2]>,
    /// Per face, one past its last entry in `refs`.
    face_ends: Vec<u32>,
    /// Per face, the chunk's `v`, `vn` and `vt` lines before it.
    before: Vec<[u32; 3]>,
    /// Vertex references as written (never 0).
    refs: Vec<i32>,
    /// Normal references as written, parallel to `refs` (0: none) from the chunk's first
    /// one on (shorter: none after its end).
    nrefs: Vec<i32>,
    /// Texture references, as `nrefs`.
    trefs: Vec<i32>,
    /// A normal reference that is unreadable or 0 (fatal only when the file has normals).
    bad_nref: bool,
    /// A texture reference that is unreadable or 0 (fatal only when the file has `vt`).
    bad_tref: bool,
    /// The chunk's `usemtl` names, in order of first use.
    mtl_names: Vec<String>,
    /// `usemtl` lines: the chunk's faces before each and its index into `mtl_names`
    /// (`u32::MAX`: an empty name, no material).
    mtl_switches: Vec<[u32; 2]>,
    /// Named `o`/`g` lines: faces and `v` lines of the chunk before each.
    splits: Vec<[u32; 2]>,
    mtllibs: Vec<String>,
    points_lines: usize,
}

/// Chunks are cut at line ends near multiples of this many bytes.
const CHUNK_BYTES: usize = 1 << 20;

/// Reads `bytes` the fast way, or `None` when the careful path must (see the module docs;
/// text that is not UTF-8 is left to it too).
pub(super) fn parse(bytes: &[u8]) -> Option<Fast> {
    parse_chunked(bytes, CHUNK_BYTES)
}

/// [`parse`] with chunks of about `chunk_bytes` (tests use tiny ones to cut everywhere).
/// Each chunk is checked to be UTF-8 on its own, in parallel: a chunk ends at a `\n`, which
/// is never inside a UTF-8 sequence, so the chunks are UTF-8 iff the whole is.
pub(super) fn parse_chunked(bytes: &[u8], chunk_bytes: usize) -> Option<Fast> {
    let chunks: Vec<Chunk> = split_lines(bytes, chunk_bytes.max(1))
        .into_par_iter()
        .map(|c| parse_chunk(std::str::from_utf8(c).ok()?))
        .collect::<Option<_>>()?;
    assemble(chunks)
}

/// `bytes` cut into pieces of whole lines (each but the last ends with `\n`).
fn split_lines(bytes: &[u8], chunk_bytes: usize) -> Vec<&[u8]> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < bytes.len() {
        let want = (start + chunk_bytes).min(bytes.len());
        let end = match bytes[want..].iter().position(|&b| b == b'\n') {
            Some(i) => want + i + 1,
            None => bytes.len(),
        };
        out.push(&bytes[start..end]);
        start = end;
    }
    out
}

/// Parses one chunk's lines as the sanitiser does; `None` at the first line that needs the
/// careful path.
fn parse_chunk(text: &str) -> Option<Chunk> {
    let mut c = Chunk::default();
    for raw in text.lines() {
        let line = raw.split('#').next().unwrap_or("");
        let mut words = line.split_whitespace();
        let Some(key) = words.next() else { continue };
        match key {
            "v" => c.positions.push(vertex(words)?),
            "vn" => c.normals.push(normal(words)?),
            "f" => c.face(words)?,
            "l" | "p" => c.points_lines += 1,
            "o" | "g" | "mtllib" => {
                let rest = line.trim_start()[key.len()..].trim();
                if rest.is_empty() {
                    continue;
                }
                if key == "mtllib" {
                    c.mtllibs.push(rest.to_string());
                } else {
                    let faces = u32::try_from(c.face_ends.len()).ok()?;
                    let verts = u32::try_from(c.positions.len()).ok()?;
                    c.splits.push([faces, verts]);
                }
            }
            "vt" => c.texcoords.push(texcoord(words)?),
            "usemtl" => c.use_material(line.trim_start()[key.len()..].trim())?,
            // vp, s, and anything unknown: ignored, as by the careful path.
            _ => {}
        }
    }
    Some(c)
}

/// A `v` line: three finite coordinates, then nothing or at least two more words (colours,
/// dropped); `v x y z w` is left to the careful path.
fn vertex<'w>(mut words: impl Iterator<Item = &'w str>) -> Option<[f32; 3]> {
    let mut p = [0f32; 3];
    for x in &mut p {
        *x = words.next()?.parse().ok().filter(|v: &f32| v.is_finite())?;
    }
    match (words.next(), words.next()) {
        (Some(_), None) => None,
        _ => Some(p),
    }
}

/// A `vn` line: its first three words finite numbers.
fn normal<'w>(mut words: impl Iterator<Item = &'w str>) -> Option<[f32; 3]> {
    let mut n = [0f32; 3];
    for x in &mut n {
        *x = words.next()?.parse().ok().filter(|v: &f32| v.is_finite())?;
    }
    Some(n)
}

/// A `vt` line as the sanitiser reads it: of its first two words the readable ones, `u v`
/// or `u` (then `v` = 0), finite; anything else is left to the careful path.
fn texcoord<'w>(words: impl Iterator<Item = &'w str>) -> Option<[f32; 2]> {
    let mut c = words.take(2).filter_map(|s| s.parse::<f32>().ok());
    let uv = match (c.next(), c.next()) {
        (Some(u), Some(v)) => [u, v],
        (Some(u), None) => [u, 0.0],
        _ => return None,
    };
    uv.iter().all(|x| x.is_finite()).then_some(uv)
}

/// A `v/vt/vn` part that is present (non-empty): its value, or 0 (and `bad` set) when it
/// is unreadable or 0.
fn sub_reference(part: &str, bad: &mut bool) -> i32 {
    match part.parse::<i64>().ok().and_then(|n| i32::try_from(n).ok()) {
        Some(n) if n != 0 => n,
        _ => {
            *bad = true;
            0
        }
    }
}

/// Appends `r` to a sparse reference list parallel to a face list of `len` entries (with
/// `r`): kept only from the first nonzero one on, zeros before it.
fn push_sparse(list: &mut Vec<i32>, len: usize, r: i32) {
    if r != 0 || !list.is_empty() {
        list.resize(len - 1, 0);
        list.push(r);
    }
}

impl Chunk {
    /// An `f` line of three or more readable, nonzero vertex references.
    fn face<'w>(&mut self, words: impl Iterator<Item = &'w str>) -> Option<()> {
        let start = self.refs.len();
        for tok in words {
            let mut parts = tok.split('/');
            let v: i64 = parts.next().unwrap_or("").parse().ok()?;
            self.refs.push(i32::try_from(v).ok().filter(|&v| v != 0)?);
            let mut sub = || parts.next().filter(|s| !s.is_empty());
            let (t, n) = (sub(), sub());
            let t = t.map_or(0, |t| sub_reference(t, &mut self.bad_tref));
            let n = n.map_or(0, |n| sub_reference(n, &mut self.bad_nref));
            push_sparse(&mut self.trefs, self.refs.len(), t);
            push_sparse(&mut self.nrefs, self.refs.len(), n);
        }
        if self.refs.len() - start < 3 {
            return None;
        }
        self.face_ends.push(u32::try_from(self.refs.len()).ok()?);
        let before = [
            self.positions.len(),
            self.normals.len(),
            self.texcoords.len(),
        ];
        self.before.push(before.map(|b| b as u32));
        Some(())
    }

    /// A `usemtl` line: the faces after it use `name` (an empty name: no material).
    fn use_material(&mut self, name: &str) -> Option<()> {
        let at = if name.is_empty() {
            u32::MAX
        } else {
            let at = match self.mtl_names.iter().position(|n| n == name) {
                Some(i) => i,
                None => {
                    self.mtl_names.push(name.to_string());
                    self.mtl_names.len() - 1
                }
            };
            u32::try_from(at).ok()?
        };
        let faces = u32::try_from(self.face_ends.len()).ok()?;
        self.mtl_switches.push([faces, at]);
        Some(())
    }
}

/// Builds the mesh from the parsed chunks, or `None` where tobj or the sanitiser would
/// complain.
fn assemble(mut chunks: Vec<Chunk>) -> Option<Fast> {
    let (material_names, face_materials) = materials(&chunks);
    let r = resolve(&mut chunks)?;
    let positions = concat(&mut chunks, |c| &mut c.positions);
    let normals = concat(&mut chunks, |c| &mut c.normals);
    let texcoords = concat(&mut chunks, |c| &mut c.texcoords);
    let mut mesh = models(&r, &positions)?;
    if r.nrefs.iter().any(|&n| n != u32::MAX) {
        let get = |n: u32| normals.get(n as usize).copied();
        mesh.faces.normals = fans(&r, &r.nrefs, |c| corner_normal_sum(c.map(get)));
    }
    if r.trefs.iter().any(|&t| t != u32::MAX) {
        // Corners without a texture reference get [0, 0], as in the careful path.
        let get = |t: u32| texcoords.get(t as usize).copied().unwrap_or([0.0; 2]);
        mesh.faces.uvs = fans(&r, &r.trefs, |c| c.map(get));
    }
    Some(Fast {
        mesh,
        mtllibs: chunks
            .iter_mut()
            .flat_map(|c| c.mtllibs.drain(..))
            .collect(),
        material_names,
        face_materials,
        points_lines: chunks.iter().map(|c| c.points_lines).sum(),
    })
}

/// The chunks' `field`s moved into one vector, in file order.
fn concat<T>(chunks: &mut [Chunk], field: impl Fn(&mut Chunk) -> &mut Vec<T>) -> Vec<T> {
    let mut out = Vec::with_capacity(chunks.iter_mut().map(|c| field(c).len()).sum());
    for c in chunks {
        out.append(field(c));
    }
    out
}

/// The positions and fan triangles of tobj's models: each model's positions in the order
/// its faces first use them; `None` for a reference to a vertex defined after its model.
fn models(r: &Resolved, positions_all: &[[f32; 3]]) -> Option<Mesh> {
    let mut mesh = Mesh::default();
    let mut map = vec![u32::MAX; positions_all.len()];
    let (mut first_face, mut first_corner) = (0, 0);
    for &(end, defined) in &r.models {
        let base = u32::try_from(mesh.positions.len()).ok()?;
        let last_corner = r.face_ends[end - 1] as usize;
        let corners = &r.refs[first_corner..last_corner];
        let mut local = 0u32;
        for &v in corners {
            let v = v as usize;
            // tobj exports a model when it ends, against the vertices read so far.
            if v >= defined {
                return None;
            }
            if map[v] == u32::MAX {
                map[v] = local;
                local += 1;
                mesh.positions.push(positions_all[v]);
            }
        }
        let mut start = first_corner;
        for &fe in &r.face_ends[first_face..end] {
            let f = &r.refs[start..fe as usize];
            let at = |k: usize| base.checked_add(map[f[k] as usize]);
            for k in 1..f.len() - 1 {
                mesh.triangles.push([at(0)?, at(k)?, at(k + 1)?]);
            }
            start = fe as usize;
        }
        for &v in corners {
            map[v as usize] = u32::MAX;
        }
        (first_face, first_corner) = (end, last_corner);
    }
    Some(mesh)
}

/// Per triangle of the fans `(0, k, k + 1)`, `f` of its corners' entries in `per_corner`
/// (one per corner of every face).
fn fans<T>(r: &Resolved, per_corner: &[u32], f: impl Fn([u32; 3]) -> T) -> Vec<T> {
    let mut out = Vec::with_capacity(r.refs.len());
    let mut start = 0;
    for &end in &r.face_ends {
        let c = &per_corner[start..end as usize];
        for k in 1..c.len() - 1 {
            out.push(f([c[0], c[k], c[k + 1]]));
        }
        start = end as usize;
    }
    out
}

/// The file's `usemtl` names in order of first use and, when there are any, each
/// triangle's index into them (`u32::MAX`: none), the current name carried across chunks.
fn materials(chunks: &[Chunk]) -> (Vec<String>, Vec<u32>) {
    let mut names = Vec::new();
    let mut index = std::collections::HashMap::new();
    let mut global = Vec::with_capacity(chunks.len());
    for c in chunks {
        let g: Vec<u32> = c
            .mtl_names
            .iter()
            .map(|n| {
                let next = names.len() as u32;
                *index.entry(n.as_str()).or_insert_with(|| {
                    names.push(n.clone());
                    next
                })
            })
            .collect();
        global.push(g);
    }
    if names.is_empty() {
        return (names, Vec::new());
    }
    let mut per_triangle = Vec::new();
    let mut current = u32::MAX;
    for (c, g) in chunks.iter().zip(&global) {
        let mut switches = c.mtl_switches.iter().peekable();
        let pick = |s: &[u32; 2]| g.get(s[1] as usize).copied().unwrap_or(u32::MAX);
        let mut start = 0;
        for (f, &end) in c.face_ends.iter().enumerate() {
            while let Some(s) = switches.next_if(|s| s[0] as usize <= f) {
                current = pick(s);
            }
            per_triangle.extend(std::iter::repeat_n(current, (end - start) as usize - 2));
            start = end;
        }
        if let Some(s) = switches.last() {
            current = pick(s);
        }
    }
    (names, per_triangle)
}

/// The file's references resolved (0-based) and its models as tobj makes them.
struct Resolved {
    /// Per corner of every face, the absolute vertex index.
    refs: Vec<u32>,
    /// Per corner, the absolute normal index (`u32::MAX`: none); empty when no corner has
    /// one or the file has no normals.
    nrefs: Vec<u32>,
    /// Per corner, the absolute texture index, as `nrefs`.
    trefs: Vec<u32>,
    /// Per face, one past its last corner.
    face_ends: Vec<u32>,
    /// Models: (one past their last face, `v` lines before their end).
    models: Vec<(usize, usize)>,
}

/// Resolves every reference against the counts before its chunk (in parallel, freeing the
/// chunks' raw references) and lists the models; `None` for an out-of-range reference, an
/// unreadable normal or texture reference in a file with normals or texture coordinates,
/// or when there are no faces.
fn resolve(chunks: &mut [Chunk]) -> Option<Resolved> {
    let mut offsets = Vec::with_capacity(chunks.len());
    let mut o = [0usize; 5];
    for c in chunks.iter() {
        offsets.push(o);
        let lens = [
            c.positions.len(),
            c.normals.len(),
            c.texcoords.len(),
            c.face_ends.len(),
            c.refs.len(),
        ];
        for (o, l) in o.iter_mut().zip(lens) {
            *o += l;
        }
    }
    let [total_v, total_n, total_t, total_f, k] = o;
    let bad = |has: usize, f: fn(&Chunk) -> bool| has > 0 && chunks.iter().any(f);
    if total_f == 0 || bad(total_n, |c| c.bad_nref) || bad(total_t, |c| c.bad_tref) {
        return None;
    }
    u32::try_from(k).ok()?;
    let with_normals = bad(total_n, |c| !c.nrefs.is_empty());
    let with_uvs = bad(total_t, |c| !c.trefs.is_empty());
    let mut refs = vec![0u32; k];
    let mut nrefs = vec![u32::MAX; if with_normals { k } else { 0 }];
    let mut trefs = vec![u32::MAX; if with_uvs { k } else { 0 }];
    let lens = |keep: bool| {
        chunks
            .iter()
            .map(move |c| if keep { c.refs.len() } else { 0 })
    };
    let mut ref_parts = split_mut(&mut refs, lens(true));
    let mut nref_parts = split_mut(&mut nrefs, lens(with_normals));
    let mut tref_parts = split_mut(&mut trefs, lens(with_uvs));
    let totals = [total_v, total_n, total_t];
    chunks
        .par_iter_mut()
        .zip(&offsets)
        .zip(ref_parts.par_iter_mut().zip(nref_parts.par_iter_mut()))
        .zip(tref_parts.par_iter_mut())
        .map(|(((c, o), (r, n)), t)| resolve_chunk(c, [o[0], o[1], o[2]], totals, [r, n, t]))
        .collect::<Option<Vec<()>>>()?;
    let mut face_ends = Vec::with_capacity(total_f);
    let mut models = Vec::new();
    for (c, o) in chunks.iter().zip(&offsets) {
        face_ends.extend(c.face_ends.iter().map(|&e| e + o[4] as u32));
        for s in &c.splits {
            let faces = s[0] as usize + o[3];
            // tobj ends a model at a named `o`/`g` only when faces were read since the last.
            if faces > models.last().map_or(0, |m: &(usize, usize)| m.0) {
                models.push((faces, s[1] as usize + o[0]));
            }
        }
    }
    if models.last().is_none_or(|m| m.0 < total_f) {
        models.push((total_f, total_v));
    }
    Some(Resolved {
        refs,
        nrefs,
        trefs,
        face_ends,
        models,
    })
}

/// `v` cut into consecutive pieces of the given lengths (which sum to at most its length).
fn split_mut<T>(mut v: &mut [T], lens: impl Iterator<Item = usize>) -> Vec<&mut [T]> {
    let mut out = Vec::new();
    for len in lens {
        let (head, tail) = std::mem::take(&mut v).split_at_mut(len);
        out.push(head);
        v = tail;
    }
    out
}

/// One chunk's vertex, normal and texture references made absolute and 0-based into `out`
/// (an empty normal or texture slice: not kept), then its raw references freed; `before` is
/// the `v`, `vn` and `vt` lines before the chunk, `total` those of the file.
fn resolve_chunk(
    c: &mut Chunk,
    before: [usize; 3],
    total: [usize; 3],
    out: [&mut &mut [u32]; 3],
) -> Option<()> {
    let [refs, nrefs, trefs] = out;
    let mut start = 0;
    for (&end, b) in c.face_ends.iter().zip(&c.before) {
        let end = end as usize;
        let so_far = [0, 1, 2].map(|a| before[a] + b[a] as usize);
        for i in start..end {
            refs[i] = absolute(c.refs[i], so_far[0], total[0])?;
            for (out, raw, a) in [(&mut **nrefs, &c.nrefs, 1), (&mut **trefs, &c.trefs, 2)] {
                if let Some(out) = out.get_mut(i) {
                    let r = raw.get(i).copied().unwrap_or(0);
                    if r != 0 {
                        *out = absolute(r, so_far[a], total[a])?;
                    }
                }
            }
        }
        start = end;
    }
    c.refs = Vec::new();
    c.nrefs = Vec::new();
    c.trefs = Vec::new();
    c.before = Vec::new();
    Some(())
}

/// A nonzero OBJ reference made 0-based: positive ones count into all `total` elements of
/// the file, negative ones back from the `so_far`-th.
fn absolute(r: i32, so_far: usize, total: usize) -> Option<u32> {
    let i = if r > 0 {
        let i = r as usize;
        (i <= total).then(|| i - 1)?
    } else {
        let back = r.unsigned_abs() as usize;
        (back <= so_far).then(|| so_far - back)?
    };
    u32::try_from(i).ok()
}

#[cfg(test)]
mod tests {
    use super::super::{LoadError, Loaded, obj};
    use super::*;
    use std::path::{Path, PathBuf};

    /// Every `.obj` under `dir`, sorted.
    fn objs(dir: &Path, out: &mut Vec<PathBuf>) {
        let mut entries: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .collect();
        entries.sort();
        for p in entries {
            if p.is_dir() {
                objs(&p, out);
            } else if p.extension().is_some_and(|e| e == "obj") {
                out.push(p);
            }
        }
    }

    /// The mesh's bits, so `-0.0` and `0.0` differ and the comparison is exact.
    type Bits<'a> = (
        Vec<[u32; 3]>,
        &'a [[u32; 3]],
        Vec<[u32; 3]>,
        Vec<[[u32; 2]; 3]>,
    );

    fn bits(m: &Mesh) -> Bits<'_> {
        let b = |v: &[[f32; 3]]| v.iter().map(|p| p.map(f32::to_bits)).collect();
        let uvs = m.faces.uvs.iter();
        let uvs = uvs.map(|t| t.map(|c| c.map(f32::to_bits))).collect();
        (b(&m.positions), &m.triangles, b(&m.faces.normals), uvs)
    }

    fn same(fast: &Loaded, careful: &Loaded, what: &str) {
        assert_eq!(
            bits(&fast.mesh),
            bits(&careful.mesh),
            "{what}: meshes differ"
        );
        assert_eq!(fast.mesh, careful.mesh, "{what}: face data differs");
        assert_eq!(fast.warnings, careful.warnings, "{what}: warnings differ");
    }

    /// The fast path against the careful one on `bytes`: the same mesh and warnings when
    /// it reads the file, and the public path gives the careful path's result (the same
    /// error text) either way. Returns whether the fast path read it.
    fn check(bytes: &[u8], name: &Path, dir: Option<&Path>) -> bool {
        let what = name.display().to_string();
        let careful = obj::load_careful(bytes, name, dir);
        let fast = obj::load_fast(bytes, name, dir);
        match (&fast, &careful) {
            (Some(f), Ok(c)) => same(f, c, &what),
            (Some(_), Err(e)) => {
                panic!("{what}: the fast path read a file the careful one rejects: {e}")
            }
            (None, _) => {}
        }
        match (obj::load(bytes, name, dir), careful) {
            (Ok(l), Ok(c)) => same(&l, &c, &what),
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{what}"),
            (a, b) => panic!(
                "{what}: load gives {:?}, the careful path {:?}",
                a.err(),
                b.err()
            ),
        }
        let whole = parse(bytes);
        assert_eq!(
            whole.is_some(),
            fast.is_some(),
            "{what}: parse and load_fast"
        );
        if let Some(f) = &whole {
            // Chunk boundaries anywhere give the same mesh, UVs and materials.
            for chunk in [1, 7, 100, 4096] {
                let m = parse_chunked(bytes, chunk).expect("declined with other chunks");
                assert_eq!(bits(&m.mesh), bits(&f.mesh), "{what}: chunks of {chunk}");
                assert_eq!(m.mesh, f.mesh, "{what}: chunks of {chunk}");
                assert_eq!(m.material_names, f.material_names, "{what}: {chunk}");
                assert_eq!(m.face_materials, f.face_materials, "{what}: {chunk}");
                assert_eq!(m.mtllibs, f.mtllibs, "{what}: {chunk}");
            }
        }
        fast.is_some()
    }

    #[test]
    fn fast_path_equals_careful_path_on_every_fixture_and_bad_input() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests");
        let mut files = Vec::new();
        objs(&root.join("fixtures"), &mut files);
        objs(&root.join("bad"), &mut files);
        assert!(files.len() >= 30, "{} OBJ files", files.len());
        let mut fast = Vec::new();
        for p in &files {
            let bytes = std::fs::read(p).unwrap();
            if check(&bytes, p, p.parent()) {
                fast.push(p.strip_prefix(&root).unwrap().display().to_string());
            }
        }
        // The real meshes with UVs and materials (ShapeNet, 3D-FUTURE, garments, Blender
        // exports) are read by the fast path, with their `vt`, `usemtl` and `.mtl` files.
        for want in [
            "classic/spot",
            "classic/blub",
            "shapenet_v2/02933112",
            "shapenet_v2/03001627",
            "3D-FUTURE-model/8a96",
            "3D-FUTURE-model/9638",
            "3D-FUTURE-model/a7c4",
            "3D-FUTURE-model/cd95",
            "makehuman/male",
            "makehuman/female",
            "garments/cloth_z_up",
            "topology/cube_soup",
            "topology/disk",
        ] {
            let p = files
                .iter()
                .find(|f| f.display().to_string().contains(want))
                .unwrap();
            let short = p.strip_prefix(&root).unwrap().display().to_string();
            assert!(fast.contains(&short), "{want} not read fast");
            let m = obj::load_fast(&std::fs::read(p).unwrap(), p, p.parent()).unwrap();
            assert!(!m.mesh.faces.uvs.is_empty(), "{want} has UVs");
        }
        // This ShapeNet file refers to texture coordinates beyond its `vt` lines: the
        // careful path warns with the line, so the fast one declines; with its faces' UV
        // references dropped, it is read fast with its five materials.
        let p = files
            .iter()
            .find(|f| f.display().to_string().contains("shapenet_v2/02958343"))
            .unwrap();
        let text = std::fs::read_to_string(p).unwrap();
        assert!(!check(text.as_bytes(), p, p.parent()), "bad UVs read fast");
        let c = obj::load_careful(text.as_bytes(), p, p.parent()).unwrap();
        assert!(
            c.warnings
                .iter()
                .any(|w| w.contains("texture coordinates ignored"))
        );
        let bare = without_uv_references(&text);
        assert!(check(bare.as_bytes(), p, p.parent()), "not read fast");
        let m = obj::load_fast(bare.as_bytes(), p, p.parent()).unwrap();
        assert_eq!(m.mesh.faces.materials.len(), 5);
        let p = root.join("fixtures/3dfront_mini/3D-FUTURE-model/8a96f714-e83a-5bc1-afea-063acecd9841/raw_model.obj");
        let m = obj::load_fast(&std::fs::read(&p).unwrap(), &p, p.parent()).unwrap();
        let tex = m
            .mesh
            .faces
            .materials
            .iter()
            .find_map(|m| m.texture.clone());
        let want = crate::mesh::TextureRef::File(p.parent().unwrap().join("texture.png"));
        assert_eq!(tex, Some(want), "the 3D-FUTURE texture");
    }

    /// `text` with its faces' texture references dropped (`v/vt/vn` -> `v//vn`).
    fn without_uv_references(text: &str) -> String {
        let mut out = String::new();
        for line in text.lines() {
            if line.starts_with("f ") {
                out.push('f');
                for r in line.split_whitespace().skip(1) {
                    let parts: Vec<&str> = r.split('/').collect();
                    match parts.as_slice() {
                        [v, _, n] => out += &format!(" {v}//{n}"),
                        [v, ..] => out += &format!(" {v}"),
                        [] => {}
                    }
                }
            } else {
                out += line;
            }
            out.push('\n');
        }
        out
    }

    /// The textured quads of `tests/rendered_views.rs` and `.mtl` troubles around them:
    /// `map_Kd`, `Kd` alone, no `.mtl`, a missing one, a material it does not define, two
    /// libraries, a broken one, relative UV references, `usemtl` with no name.
    #[test]
    fn fast_path_equals_careful_path_on_textured_quads_and_their_mtl_files() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let quad = "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n";
        let faces = "f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n";
        std::fs::write(
            d.join("png.mtl"),
            "newmtl look\nKd 1 1 1\nmap_Kd checker.png\n",
        )
        .unwrap();
        std::fs::write(d.join("kd.mtl"), "newmtl look\nKd 0 0 1\n").unwrap();
        std::fs::create_dir(d.join("sub")).unwrap();
        let two = "newmtl other\nKd 0 1 0\nd 0.5\n\nnewmtl look\nmap_Kd -s 1 1 1 tex\\a.jpg\n";
        std::fs::write(d.join("sub/two.mtl"), two).unwrap();
        std::fs::write(d.join("broken.mtl"), "newmtl look\nKd 1 1\n").unwrap();
        let cases = [
            format!("mtllib png.mtl\nusemtl look\n{quad}{faces}"),
            format!("mtllib kd.mtl\nusemtl look\n{quad}{faces}"),
            format!("{quad}{faces}"),
            format!("mtllib missing.mtl\nusemtl look\n{quad}{faces}"),
            format!("mtllib kd.mtl\nusemtl nowhere\n{quad}{faces}"),
            format!(
                "mtllib sub/two.mtl\nmtllib kd.mtl\n{quad}usemtl look\nf 1/1 2/2 3/3\nusemtl other\nf 1/1 3/3 4/4\n"
            ),
            format!("mtllib broken.mtl\nmtllib kd.mtl\nusemtl look\n{quad}{faces}"),
            format!("{quad}f 1/-4 2/-3 3/-2\nusemtl look\nf -4/1 -2/3 -1\nusemtl\nf 1 2 3\n"),
            format!("mtllib png.mtl\n{quad}f 1/1/1 2/2/1 3/3/1 4/4/1\nvn 0 0 1\n"),
        ];
        for (i, text) in cases.iter().enumerate() {
            let name = d.join(format!("quad{i}.obj"));
            assert!(
                check(text.as_bytes(), &name, Some(d)),
                "case {i} not read fast"
            );
            let m = obj::load_fast(text.as_bytes(), &name, Some(d)).unwrap();
            assert_eq!(m.mesh.faces.uvs.len(), m.mesh.triangles.len(), "case {i}");
        }
        let m = obj::load_fast(cases[0].as_bytes(), &d.join("q.obj"), Some(d)).unwrap();
        assert_eq!(m.mesh.faces.uvs[1], [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]]);
        assert_eq!(
            m.mesh.faces.materials[0].texture,
            Some(crate::mesh::TextureRef::File(d.join("checker.png")))
        );
        // In-memory input: the `mtllib` gives its warning, the names stay.
        assert!(check(cases[0].as_bytes(), Path::new("mem.obj"), None));
        // An unusable texture coordinate or reference makes a warning with a line number:
        // the careful path reads those files.
        for bad in [
            format!("{quad}vt nan 0\n{faces}"),
            format!("{quad}f 1/5 2/2 3/3\n"),
            format!("{quad}f 1/-9 2/2 3/3\n"),
            format!("{quad}f 1/0 2/2 3/3\n"),
            format!("{quad}f 1/x 2/2 3/3\n"),
        ] {
            assert!(!check(bad.as_bytes(), &d.join("bad.obj"), Some(d)), "{bad}");
            let l = obj::load(bad.as_bytes(), &d.join("bad.obj"), Some(d)).unwrap();
            assert!(l.mesh.faces.uvs.is_empty(), "{bad}");
        }
    }

    /// A small generator of OBJ text (xorshift, deterministic): everything the sanitiser
    /// handles, good and bad, mixed.
    struct Gen(u64);

    impl Gen {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        fn below(&mut self, n: u64) -> u64 {
            self.next() % n
        }
        fn float(&mut self) -> String {
            match self.below(40) {
                0 => "nan".into(),
                1 => "1e39".into(),
                2 => "x1".into(),
                3 => "-0".into(),
                4 => format!("{}e-3", self.below(2000) as i64 - 1000),
                _ => format!("{:.6}", (self.below(20001) as f64 - 10000.0) / 997.0),
            }
        }
        /// One file of about `lines` lines; `bad` in 0..1000 is the per-mille rate of
        /// broken lines.
        fn file(&mut self, lines: usize, bad: u64) -> String {
            let (mut v, mut vn, mut vt, mut s) = (0i64, 0i64, 0i64, String::new());
            let nl = if self.below(4) == 0 { "\r\n" } else { "\n" };
            for _ in 0..lines {
                let broken = self.below(1000) < bad;
                let line = match self.below(22) {
                    0..=5 => {
                        v += 1;
                        let mut l = format!("v {} {} {}", self.float(), self.float(), self.float());
                        if !broken {
                            l = format!(
                                "v {:.5} {:.5} {:.5}",
                                self.below(1000) as f64 / 7.0,
                                self.below(1000) as f64 / 3.0,
                                self.below(1000) as f64 / 11.0
                            );
                        }
                        match self.below(30) {
                            0 => l.push_str(" 0.5 0.5 0.5"),
                            1 if broken => l.push_str(" 2"),
                            2 => l.push_str(" # comment"),
                            _ => {}
                        }
                        l
                    }
                    6 | 7 => {
                        vn += 1;
                        if broken {
                            format!("vn 0 {} 1", self.float())
                        } else {
                            format!("vn 0 {} 1", self.below(9))
                        }
                    }
                    8..=15 if v > 0 => self.face([v, vn, vt], broken),
                    16 => [
                        "o body",
                        "g",
                        "g  part two ",
                        "o",
                        "usemtl red",
                        "usemtl blue",
                        "usemtl green",
                        "usemtl",
                        "usemtl  two words # comment",
                        "s 1",
                    ][self.below(10) as usize]
                        .into(),
                    17 | 18 => {
                        vt += 1;
                        self.texcoord(broken)
                    }
                    19 => [
                        "# just a comment",
                        "",
                        "   ",
                        "mtllib a.mtl",
                        "mtllib b.mtl",
                        "mtllib missing.mtl",
                        "l 1 2",
                        "vp 0.1",
                    ][self.below(8) as usize]
                        .into(),
                    20 if broken => ["p 1", "f 1", "f 1 2", "\u{feff}v 1 2 3", "f 0 1 2"]
                        [self.below(5) as usize]
                        .into(),
                    _ => "vp 0.1".into(),
                };
                s.push_str(&line);
                s.push_str(nl);
            }
            if self.below(3) == 0 {
                s.truncate(s.len() - nl.len());
            }
            s
        }
        /// A `vt` line, of every form the sanitiser reads (`u v`, `u`, `u v w`, a word
        /// it skips), or an unusable one when `broken`.
        fn texcoord(&mut self, broken: bool) -> String {
            let u = self.float();
            if broken {
                let forms = [format!("vt {u} nan"), "vt".into(), "vt x y".into()];
                return forms[self.below(3) as usize].clone();
            }
            let (a, b) = (self.below(1001) as f64 / 1000.0, self.below(7) as f64 / 3.0);
            match self.below(8) {
                0 => format!("vt {a}"),
                1 => format!("vt {a} {b} 0"),
                2 => format!("vt {a} x"),
                3 => format!("vt -0 {b}"),
                _ => format!("vt {a:.6} {b:.6}"),
            }
        }
        /// A reference to one of `n` elements so far: positive, negative, or out of range,
        /// 0 or unreadable when `broken`; `1` when there are none yet.
        fn sub_ref(&mut self, n: i64, broken: bool) -> String {
            if broken {
                let forms = [format!("{}", n + 1000), format!("-{}", n + 1), "0".into()];
                return forms[self.below(3) as usize].clone();
            }
            match (n, self.below(3)) {
                (0, _) => "1".into(),
                (_, 0) => format!("-{}", 1 + self.below(n as u64)),
                _ => format!("{}", 1 + self.below(n as u64)),
            }
        }
        /// An `f` line against `[v, vn, vt]` elements so far.
        fn face(&mut self, [v, vn, vt]: [i64; 3], broken: bool) -> String {
            let n = 3 + self.below(4) as usize;
            let mut l = String::from("f");
            for _ in 0..n {
                let r = match self.below(10) {
                    0 => -(1 + self.below(v as u64) as i64),
                    1 if broken => v + 5,
                    2 if broken => -(v + 1),
                    _ => 1 + self.below(v as u64) as i64,
                };
                let [bn, bt] = [0; 2].map(|_| broken && self.below(4) == 0);
                let nr = self.sub_ref(vn, bn);
                let tr = self.sub_ref(vt, bt);
                match self.below(5) {
                    0 => l.push_str(&format!(" {r}//{nr}")),
                    1 => l.push_str(&format!(" {r}/{tr}/{nr}")),
                    2 => l.push_str(&format!(" {r}/{tr}")),
                    3 if broken => l.push_str(&format!(" {r}/x/")),
                    _ => l.push_str(&format!(" {r}")),
                }
            }
            l
        }
    }

    /// A folder with the generated files' `.mtl` libraries (`missing.mtl` is missing).
    fn generated_mtl_dir() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let a = "newmtl red\nKd 1 0 0\nmap_Kd red.png\n\nnewmtl blue\nKd 0 0 1\nd 0.25\n";
        std::fs::write(dir.path().join("a.mtl"), a).unwrap();
        let b = "newmtl green\nKd 0 2 0\n\nnewmtl red\nKd 0.5 0 0\n";
        std::fs::write(dir.path().join("b.mtl"), b).unwrap();
        dir
    }

    #[test]
    fn fast_path_equals_careful_path_on_generated_files() {
        let mut g = Gen(0x9e37_79b9_7f4a_7c15);
        let mtl = generated_mtl_dir();
        let (mut fast, mut total, mut with_uvs, mut with_materials) = (0, 0, 0, 0);
        for i in 0..400 {
            let bad = [0, 0, 2, 20][i % 4];
            let lines = 20 + g.below(300) as usize;
            let text = g.file(lines, bad);
            let name = mtl.path().join(format!("gen{i}.obj"));
            let dir = (i % 8 < 4).then_some(mtl.path());
            let read_fast = check(text.as_bytes(), &name, dir);
            // A clean file (UVs, materials and all) is always read fast.
            assert!(read_fast || bad > 0, "gen{i} declined:\n{text}");
            if let Some(l) = obj::load_fast(text.as_bytes(), &name, dir) {
                with_uvs += !l.mesh.faces.uvs.is_empty() as usize;
                with_materials += !l.mesh.faces.materials.is_empty() as usize;
            }
            fast += read_fast as usize;
            total += 1;
        }
        // Both paths are exercised, and the fast one on files with UVs and materials.
        assert!(
            fast > total / 2 && fast < total,
            "{fast} of {total} read fast"
        );
        assert!(with_uvs > total / 4 && with_materials > total / 4);
    }

    #[test]
    fn utf8_is_checked_per_chunk_as_on_the_whole() {
        let tri = "f 1 2 3\n";
        let ok = format!("# caf\u{e9} \u{1f600}\nv 0 0 0\nv 1 0 0\n# \u{e9}\u{e9}\nv 0 1 0\n{tri}");
        let mut bad = ok.clone().into_bytes();
        let at = ok.find('\u{1f600}').unwrap() + 1;
        bad[at] = b'\n'; // a line end inside a 4-byte sequence: not UTF-8
        let mut lone = ok.clone().into_bytes();
        lone.splice(0..0, [0xffu8, b'\n']);
        for chunk in [1, 2, 3, 7, 100, 4096] {
            let m = parse_chunked(ok.as_bytes(), chunk).expect("UTF-8 with multi-byte comments");
            assert_eq!(m.mesh.triangles.len(), 1, "chunks of {chunk}");
            assert!(parse_chunked(&bad, chunk).is_none(), "chunks of {chunk}");
            assert!(parse_chunked(&lone, chunk).is_none(), "chunks of {chunk}");
        }
        assert!(std::str::from_utf8(&bad).is_err() && std::str::from_utf8(&lone).is_err());
    }

    #[test]
    fn errors_keep_their_line_numbers() {
        let text = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\nf 1 2 9\n";
        let e = obj::load(text.as_bytes(), Path::new("m.obj"), None).unwrap_err();
        assert!(
            matches!(
                e,
                LoadError::FaceIndex {
                    line: Some(6),
                    face: 2,
                    ..
                }
            ),
            "{e}"
        );
        assert!(obj::load_fast(text.as_bytes(), Path::new("m.obj"), None).is_none());
    }
}
