//! The fast OBJ path: line chunks parsed in parallel and the mesh assembled exactly as the
//! careful path (the sanitiser in [`super::obj`] plus tobj) builds it, for files that need no
//! error and no located warning.
//!
//! [`parse`] reads the same lines with the same `&str` functions as the sanitiser (so the
//! same tokens become the same `f32`s) and reproduces what tobj does with the sanitised
//! text: a model per named `o`/`g` that follows faces, each model's positions in the order
//! its faces first use them, fans `(0, k, k + 1)`. It gives up (`None`) on anything the
//! careful path turns into an error or a warning that names a line: unreadable or
//! non-finite numbers, bad or out-of-range references, faces of fewer than three vertices,
//! `v x y z w`, unusable normals, invalid UTF-8, no faces. The caller then runs the careful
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
    /// `p` and `l` lines (ignored, with a warning).
    pub points_lines: usize,
}

/// One chunk of whole lines, parsed.
#[derive(Debug, Default)]
struct Chunk {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    /// Per face, one past its last entry in `refs`.
    face_ends: Vec<u32>,
    /// Per face, the chunk's `v` and `vn` lines before it.
    before: Vec<[u32; 2]>,
    /// Vertex references as written (never 0).
    refs: Vec<i32>,
    /// Normal references as written, parallel to `refs` (0: none) from the chunk's first
    /// one on (shorter: none after its end).
    nrefs: Vec<i32>,
    /// A normal reference that is unreadable or 0 (fatal only when the file has normals).
    bad_nref: bool,
    /// Named `o`/`g` lines: faces and `v` lines of the chunk before each.
    splits: Vec<[u32; 2]>,
    mtllibs: Vec<String>,
    points_lines: usize,
}

/// Chunks are cut at line ends near multiples of this many bytes.
const CHUNK_BYTES: usize = 1 << 20;

/// Reads `text` the fast way, or `None` when the careful path must (see the module docs).
pub(super) fn parse(text: &str) -> Option<Fast> {
    parse_chunked(text, CHUNK_BYTES)
}

/// [`parse`] with chunks of about `chunk_bytes` (tests use tiny ones to cut everywhere).
pub(super) fn parse_chunked(text: &str, chunk_bytes: usize) -> Option<Fast> {
    let chunks: Vec<Chunk> = split_lines(text, chunk_bytes.max(1))
        .into_par_iter()
        .map(parse_chunk)
        .collect::<Option<_>>()?;
    assemble(chunks)
}

/// `text` cut into pieces of whole lines (each but the last ends with `\n`).
fn split_lines(text: &str, chunk_bytes: usize) -> Vec<&str> {
    let bytes = text.as_bytes();
    let mut out = Vec::new();
    let mut start = 0;
    while start < bytes.len() {
        let want = (start + chunk_bytes).min(bytes.len());
        let end = match bytes[want..].iter().position(|&b| b == b'\n') {
            Some(i) => want + i + 1,
            None => bytes.len(),
        };
        // `\n` is never inside a UTF-8 sequence, so `end` is a char boundary.
        out.push(&text[start..end]);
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
            // UVs and materials are read by the careful path only (for now).
            "vt" | "usemtl" => return None,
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

impl Chunk {
    /// An `f` line of three or more readable, nonzero vertex references.
    fn face<'w>(&mut self, words: impl Iterator<Item = &'w str>) -> Option<()> {
        let start = self.refs.len();
        for tok in words {
            let mut parts = tok.split('/');
            let v: i64 = parts.next().unwrap_or("").parse().ok()?;
            self.refs.push(i32::try_from(v).ok().filter(|&v| v != 0)?);
            let n = match parts.nth(1).filter(|s| !s.is_empty()) {
                None => 0,
                Some(s) => match s.parse::<i64>().ok().and_then(|n| i32::try_from(n).ok()) {
                    Some(n) if n != 0 => n,
                    _ => {
                        self.bad_nref = true;
                        0
                    }
                },
            };
            if n != 0 || !self.nrefs.is_empty() {
                // Kept only from the chunk's first normal reference on (zeros before it).
                self.nrefs.resize(self.refs.len() - 1, 0);
                self.nrefs.push(n);
            }
        }
        if self.refs.len() - start < 3 {
            return None;
        }
        self.face_ends.push(u32::try_from(self.refs.len()).ok()?);
        let before = [self.positions.len(), self.normals.len()];
        self.before.push(before.map(|b| b as u32));
        Some(())
    }
}

/// The file's references resolved (0-based) and its models as tobj makes them.
struct Resolved {
    /// Per corner of every face, the absolute vertex index.
    refs: Vec<u32>,
    /// Per corner, the absolute normal index (`u32::MAX`: none); empty when no corner has
    /// one or the file has no normals.
    nrefs: Vec<u32>,
    /// Per face, one past its last corner.
    face_ends: Vec<u32>,
    /// Models: (one past their last face, `v` lines before their end).
    models: Vec<(usize, usize)>,
}

/// Builds the mesh from the parsed chunks, or `None` where tobj or the sanitiser would
/// complain.
fn assemble(mut chunks: Vec<Chunk>) -> Option<Fast> {
    let r = resolve(&mut chunks)?;
    let mut positions_all = Vec::with_capacity(chunks.iter().map(|c| c.positions.len()).sum());
    let mut normals_all = Vec::with_capacity(chunks.iter().map(|c| c.normals.len()).sum());
    for c in &mut chunks {
        positions_all.append(&mut c.positions);
        normals_all.append(&mut c.normals);
    }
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
    mesh.faces.normals = face_normals(&r, &normals_all);
    Some(Fast {
        mesh,
        mtllibs: chunks
            .iter_mut()
            .flat_map(|c| c.mtllibs.drain(..))
            .collect(),
        points_lines: chunks.iter().map(|c| c.points_lines).sum(),
    })
}

/// Per triangle of the fans, the sum of its corner normals; empty when no corner has one.
fn face_normals(r: &Resolved, normals: &[[f32; 3]]) -> Vec<[f32; 3]> {
    if r.nrefs.iter().all(|&n| n == u32::MAX) {
        return Vec::new();
    }
    let get = |n: u32| normals.get(n as usize).copied();
    let mut out = Vec::with_capacity(r.refs.len());
    let mut start = 0;
    for &end in &r.face_ends {
        let n = &r.nrefs[start..end as usize];
        for k in 1..n.len() - 1 {
            out.push(corner_normal_sum([n[0], n[k], n[k + 1]].map(get)));
        }
        start = end as usize;
    }
    out
}

/// Resolves every reference against the counts before its chunk (in parallel, freeing the
/// chunks' raw references) and lists the models; `None` for an out-of-range reference or
/// when there are no faces.
fn resolve(chunks: &mut [Chunk]) -> Option<Resolved> {
    let mut offsets = Vec::with_capacity(chunks.len());
    let (mut v, mut n, mut f, mut k) = (0usize, 0usize, 0usize, 0usize);
    for c in chunks.iter() {
        offsets.push([v, n, f, k]);
        v += c.positions.len();
        n += c.normals.len();
        f += c.face_ends.len();
        k += c.refs.len();
    }
    let (total_v, total_n, total_f) = (v, n, f);
    if total_f == 0 || (total_n > 0 && chunks.iter().any(|c| c.bad_nref)) {
        return None;
    }
    u32::try_from(k).ok()?;
    let with_normals = total_n > 0 && chunks.iter().any(|c| !c.nrefs.is_empty());
    let mut refs = vec![0u32; k];
    let mut nrefs = vec![u32::MAX; if with_normals { k } else { 0 }];
    let mut ref_parts = split_mut(&mut refs, chunks.iter().map(|c| c.refs.len()));
    let nref_lens = chunks
        .iter()
        .map(|c| if with_normals { c.refs.len() } else { 0 });
    let mut nref_parts = split_mut(&mut nrefs, nref_lens);
    chunks
        .par_iter_mut()
        .zip(&offsets)
        .zip(ref_parts.par_iter_mut().zip(nref_parts.par_iter_mut()))
        .map(|((c, o), (r, n))| resolve_chunk(c, [o[0], o[1]], [total_v, total_n], r, n))
        .collect::<Option<Vec<()>>>()?;
    let mut face_ends = Vec::with_capacity(total_f);
    let mut models = Vec::new();
    for (c, o) in chunks.iter().zip(&offsets) {
        face_ends.extend(c.face_ends.iter().map(|&e| e + o[3] as u32));
        for s in &c.splits {
            let faces = s[0] as usize + o[2];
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

/// One chunk's references made absolute and 0-based into `refs` and `nrefs` (empty: normals
/// not kept), then its raw references freed; `before` is the `v` and `vn` lines before the
/// chunk, `total` those of the file.
fn resolve_chunk(
    c: &mut Chunk,
    before: [usize; 2],
    total: [usize; 2],
    refs: &mut [u32],
    nrefs: &mut [u32],
) -> Option<()> {
    let mut start = 0;
    for (&end, b) in c.face_ends.iter().zip(&c.before) {
        let end = end as usize;
        let so_far = [before[0] + b[0] as usize, before[1] + b[1] as usize];
        for (i, out_ref) in refs.iter_mut().enumerate().take(end).skip(start) {
            *out_ref = absolute(c.refs[i], so_far[0], total[0])?;
            if let Some(out) = nrefs.get_mut(i) {
                let n = c.nrefs.get(i).copied().unwrap_or(0);
                if n != 0 {
                    *out = absolute(n, so_far[1], total[1])?;
                }
            }
        }
        start = end;
    }
    c.refs = Vec::new();
    c.nrefs = Vec::new();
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
    type Bits<'a> = (Vec<[u32; 3]>, &'a [[u32; 3]], Vec<[u32; 3]>);

    fn bits(m: &Mesh) -> Bits<'_> {
        let b = |v: &[[f32; 3]]| v.iter().map(|p| p.map(f32::to_bits)).collect();
        (b(&m.positions), &m.triangles, b(&m.faces.normals))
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
        if let Some(f) = &fast {
            // Chunk boundaries anywhere give the same mesh.
            let text = std::str::from_utf8(bytes).unwrap();
            for chunk in [1, 7, 100, 4096] {
                let m = parse_chunked(text, chunk).expect("declined with other chunks");
                assert_eq!(bits(&m.mesh), bits(&f.mesh), "{what}: chunks of {chunk}");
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
        // Files with UVs or materials take the careful path (the fast one does not read
        // them yet); the real meshes without them take the fast path, so this test always
        // compares real geometry.
        for want in [
            "classic/spot",
            "shapenet_v2/02958343",
            "3D-FUTURE-model/8a96",
            "makehuman/male",
        ] {
            let p = files
                .iter()
                .find(|f| f.display().to_string().contains(want))
                .unwrap();
            let text = std::fs::read_to_string(p).unwrap();
            assert!(!check(text.as_bytes(), p, p.parent()), "{want} has UVs");
            let bare = without_uvs_and_materials(&text);
            assert!(
                check(bare.as_bytes(), p, p.parent()),
                "{want} not read fast"
            );
        }
        assert!(!fast.is_empty(), "no fixture read fast");
    }

    /// `text` without `vt` and `usemtl` lines, and faces without their UV references.
    fn without_uvs_and_materials(text: &str) -> String {
        let mut out = String::new();
        for line in text.lines() {
            let key = line.split_whitespace().next().unwrap_or("");
            if key == "vt" || key == "usemtl" {
                continue;
            }
            if key == "f" {
                let refs: Vec<String> = line
                    .split_whitespace()
                    .skip(1)
                    .map(|r| {
                        let parts: Vec<&str> = r.split('/').collect();
                        match parts.as_slice() {
                            [v, _, n] if !n.is_empty() => format!("{v}//{n}"),
                            [v, ..] => v.to_string(),
                            [] => String::new(),
                        }
                    })
                    .collect();
                out += &format!("f {}\n", refs.join(" "));
            } else {
                out += line;
                out.push('\n');
            }
        }
        out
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
            let (mut v, mut vn, mut s) = (0i64, 0i64, String::new());
            let nl = if self.below(4) == 0 { "\r\n" } else { "\n" };
            for _ in 0..lines {
                let broken = self.below(1000) < bad;
                let line = match self.below(20) {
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
                    8..=15 if v > 0 => self.face(v, vn, broken),
                    16 => ["o body", "g", "g  part two ", "o", "usemtl red", "s 1"]
                        [self.below(6) as usize]
                        .into(),
                    17 => [
                        "vt 0.5 0.5",
                        "# just a comment",
                        "",
                        "   ",
                        "mtllib missing.mtl",
                        "l 1 2",
                    ][self.below(6) as usize]
                        .into(),
                    18 if broken => ["p 1", "f 1", "f 1 2", "\u{feff}v 1 2 3", "f 0 1 2"]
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
        fn face(&mut self, v: i64, vn: i64, broken: bool) -> String {
            let n = 3 + self.below(4) as usize;
            let mut l = String::from("f");
            for _ in 0..n {
                let r = match self.below(10) {
                    0 => -(1 + self.below(v as u64) as i64),
                    1 if broken => v + 5,
                    2 if broken => -(v + 1),
                    _ => 1 + self.below(v as u64) as i64,
                };
                let nr = if vn > 0 {
                    1 + self.below(vn as u64) as i64
                } else {
                    1
                };
                match self.below(5) {
                    0 => l.push_str(&format!(" {r}//{nr}")),
                    1 => l.push_str(&format!(" {r}/1/{nr}")),
                    2 => l.push_str(&format!(" {r}/1")),
                    3 if broken => l.push_str(&format!(" {r}//-{}", vn + 2)),
                    _ => l.push_str(&format!(" {r}")),
                }
            }
            l
        }
    }

    #[test]
    fn fast_path_equals_careful_path_on_generated_files() {
        let mut g = Gen(0x9e37_79b9_7f4a_7c15);
        let (mut fast, mut total) = (0, 0);
        for i in 0..400 {
            let bad = [0, 0, 2, 20][i % 4];
            let lines = 20 + g.below(300) as usize;
            let text = g.file(lines, bad);
            let name = PathBuf::from(format!("gen{i}.obj"));
            fast += check(text.as_bytes(), &name, None) as usize;
            total += 1;
        }
        // Both paths are exercised (files with `vt` or `usemtl` lines, about 85% of
        // them, take the careful path).
        assert!(
            fast > total / 10 && fast < total,
            "{fast} of {total} read fast"
        );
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
