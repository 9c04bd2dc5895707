//! Repairs what breaks the later stages: welds identical vertices, drops degenerate and duplicated faces.

use crate::mesh::Mesh;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// What cleaning changed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CleanStats {
    /// Vertices before cleaning.
    pub vertices_in: u64,
    /// Vertices kept (referenced and distinct).
    pub vertices_out: u64,
    /// Faces before cleaning.
    pub faces_in: u64,
    /// Faces kept.
    pub faces_out: u64,
    /// Faces dropped because two of their corners are the same vertex after welding,
    /// or their area is exactly zero.
    pub degenerate: u64,
    /// Faces dropped because an earlier face has the same three vertices in the same
    /// cyclic order.
    pub duplicate: u64,
    /// Face pairs kept that have the same three vertices in opposite order
    /// (double-sided geometry; the orientation stage merges them).
    pub opposite_pairs: u64,
}

impl CleanStats {
    /// Vertices merged into another at the same position, or unreferenced.
    pub fn vertices_removed(&self) -> u64 {
        self.vertices_in - self.vertices_out
    }
}

/// Errors of cleaning.
#[derive(Debug, thiserror::Error)]
pub enum CleanError {
    /// A face uses a vertex with a NaN or infinite coordinate.
    #[error(
        "face {} uses vertex {} (both counted from 1 in load order), whose position {value:?} is not finite",
        face + 1,
        vertex + 1
    )]
    NonFinite {
        /// Index of the vertex (0-based).
        vertex: u32,
        /// Its position.
        value: [f32; 3],
        /// A face that uses it (0-based).
        face: usize,
    },
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {vertex} but there are {count} vertices")]
    IndexOutOfRange {
        /// Face index.
        face: usize,
        /// Bad vertex index.
        vertex: u32,
        /// Number of vertices.
        count: usize,
    },
    /// Nothing is left after cleaning.
    #[error("no faces left after cleaning ({0} faces in, all degenerate or duplicated)")]
    NothingLeft(u64),
}

/// Cleans `mesh`: welds vertices whose positions are bit-identical (with `-0.0 == 0.0`),
/// drops unreferenced vertices, degenerate faces and repeated faces. Face order is kept.
///
/// The work is sorts and maps run in parallel; the result is that of one pass over the
/// faces in order (kept in the tests as the reference): vertices are numbered in
/// the order faces first use their positions (a welded position keeps the bits of its
/// first use), the first face of a repeated triple is the one kept, and the first error
/// in face order is the one reported.
pub fn clean(mesh: &Mesh) -> Result<(Mesh, CleanStats), CleanError> {
    let mut stats = CleanStats {
        vertices_in: mesh.positions.len() as u64,
        faces_in: mesh.triangles.len() as u64,
        ..Default::default()
    };
    let first = first_uses(mesh)?;
    let (remap, mut positions) = weld(&mesh.positions, &first);
    let welded: Vec<[u32; 3]> = mesh
        .triangles
        .par_iter()
        .map(|t| t.map(|v| remap[v as usize]))
        .collect();
    drop(remap);
    let keep = keep_faces(&welded, &positions, &mut stats);
    let kept_faces: Vec<u32> = (0..welded.len() as u32)
        .into_par_iter()
        .filter(|&f| keep[f as usize])
        .collect();
    let mut triangles: Vec<[u32; 3]> = kept_faces.par_iter().map(|&f| welded[f as usize]).collect();
    drop(welded);
    drop_unused(&mut positions, &mut triangles);
    stats.vertices_out = positions.len() as u64;
    stats.faces_out = triangles.len() as u64;
    if triangles.is_empty() {
        return Err(CleanError::NothingLeft(stats.faces_in));
    }
    Ok((
        Mesh {
            positions,
            triangles,
            faces: mesh.faces.select(&kept_faces),
        },
        stats,
    ))
}

/// Per vertex, the first corner (`3 * face + slot`) that uses it (`u64::MAX`: unused); the
/// first out-of-range index or non-finite used position, in face order, is the error.
fn first_uses(mesh: &Mesh) -> Result<Vec<u64>, CleanError> {
    let count = mesh.positions.len();
    let mut first = vec![u64::MAX; count];
    for (f, t) in mesh.triangles.iter().enumerate() {
        for (slot, &v) in t.iter().enumerate() {
            let Some(e) = first.get_mut(v as usize) else {
                return Err(CleanError::IndexOutOfRange {
                    face: f,
                    vertex: v,
                    count,
                });
            };
            if *e == u64::MAX {
                let p = mesh.positions[v as usize];
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(CleanError::NonFinite {
                        vertex: v,
                        value: p,
                        face: f,
                    });
                }
                *e = 3 * f as u64 + slot as u64;
            }
        }
    }
    Ok(first)
}

/// The weld key of a position: its bits, with `-0.0` read as `0.0`.
fn weld_key(p: [f32; 3]) -> [u32; 3] {
    p.map(|c| if c == 0.0 { 0u32 } else { c.to_bits() })
}

/// Welds the used vertices: per vertex its new index (`u32::MAX`: unused), and the new
/// positions, numbered by first use, each the position of its first use.
fn weld(positions: &[[f32; 3]], first: &[u64]) -> (Vec<u32>, Vec<[f32; 3]>) {
    let mut by_key: Vec<([u32; 3], u64, u32)> = (0..positions.len() as u32)
        .into_par_iter()
        .filter(|&v| first[v as usize] != u64::MAX)
        .map(|v| (weld_key(positions[v as usize]), first[v as usize], v))
        .collect();
    by_key.par_sort_unstable();
    let starts: Vec<u32> = (0..by_key.len() as u32)
        .into_par_iter()
        .filter(|&i| i == 0 || by_key[i as usize].0 != by_key[i as usize - 1].0)
        .collect();
    // Each class's first use (its first entry), then the classes in order of first use.
    let mut leaders: Vec<(u64, u32)> = starts
        .par_iter()
        .enumerate()
        .map(|(c, &i)| (by_key[i as usize].1, c as u32))
        .collect();
    leaders.par_sort_unstable();
    let welded = leaders
        .par_iter()
        .map(|&(_, c)| positions[by_key[starts[c as usize] as usize].2 as usize])
        .collect();
    // Every class's entries get its number; a vertex is in one entry only, so the writes,
    // done in parallel, never meet.
    let class_id = scatter(
        starts.len(),
        0,
        leaders.par_iter().enumerate(),
        |(id, &(_, c))| (c as usize, id as u32),
    );
    let class_end = |c: usize| starts.get(c + 1).map_or(by_key.len(), |&e| e as usize);
    let members = (0..starts.len()).into_par_iter().flat_map_iter(|c| {
        by_key[starts[c] as usize..class_end(c)]
            .iter()
            .map(move |e| (e.2 as usize, c))
    });
    let remap = scatter(positions.len(), u32::MAX, members, |(v, c)| {
        (v, class_id[c])
    });
    (remap, welded)
}

/// A vector of `len` values, `fill` but at the `(index, value)` pairs `at` gives for each
/// item of `items`, written in parallel; no two items may give the same index.
fn scatter<I: ParallelIterator>(
    len: usize,
    fill: u32,
    items: I,
    at: impl Fn(I::Item) -> (usize, u32) + Sync + Send,
) -> Vec<u32> {
    use std::sync::atomic::{AtomicU32, Ordering::Relaxed};
    let out: Vec<AtomicU32> = (0..len)
        .into_par_iter()
        .map(|_| AtomicU32::new(fill))
        .collect();
    items.for_each(|item| {
        let (i, v) = at(item);
        out[i].store(v, Relaxed);
    });
    out.into_iter().map(AtomicU32::into_inner).collect()
}

/// Which welded faces are kept: not degenerate, and the first of their cyclic triple;
/// counts what is dropped and the opposite pairs kept.
fn keep_faces(welded: &[[u32; 3]], positions: &[[f32; 3]], stats: &mut CleanStats) -> Vec<bool> {
    let degenerate =
        |t: &[u32; 3]| t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || zero_area(positions, *t);
    let mut by_triple: Vec<([u32; 3], u32)> = (0..welded.len() as u32)
        .into_par_iter()
        .filter(|&f| !degenerate(&welded[f as usize]))
        .map(|f| (canonical(welded[f as usize]), f))
        .collect();
    stats.degenerate = (welded.len() - by_triple.len()) as u64;
    by_triple.par_sort_unstable();
    let firsts: Vec<usize> = (0..by_triple.len())
        .into_par_iter()
        .filter(|&i| i == 0 || by_triple[i].0 != by_triple[i - 1].0)
        .collect();
    stats.duplicate = (by_triple.len() - firsts.len()) as u64;
    let kept: Vec<[u32; 3]> = firsts.par_iter().map(|&i| by_triple[i].0).collect();
    // A pair whose two triples are both kept counts once (at its later face).
    let reversed_kept = kept
        .par_iter()
        .filter(|t| kept.binary_search(&canonical([t[0], t[2], t[1]])).is_ok())
        .count();
    stats.opposite_pairs = reversed_kept as u64 / 2;
    let mut keep = vec![false; welded.len()];
    for &i in &firsts {
        keep[by_triple[i].1 as usize] = true;
    }
    keep
}

/// Drops the positions no triangle uses (they were used only by dropped faces), keeping
/// the order of the others.
fn drop_unused(positions: &mut Vec<[f32; 3]>, triangles: &mut [[u32; 3]]) {
    let mut used = vec![false; positions.len()];
    for t in triangles.iter() {
        for &v in t {
            used[v as usize] = true;
        }
    }
    if used.iter().all(|&u| u) {
        return;
    }
    let mut new_index = vec![u32::MAX; positions.len()];
    let mut kept = Vec::with_capacity(positions.len());
    for (i, p) in positions.iter().enumerate() {
        if used[i] {
            new_index[i] = kept.len() as u32;
            kept.push(*p);
        }
    }
    triangles
        .par_iter_mut()
        .for_each(|t| *t = t.map(|v| new_index[v as usize]));
    *positions = kept;
}

/// [`clean`] as one sequential pass over the faces with hash maps: the reference the
/// parallel version is tested against.
#[cfg(test)]
fn clean_sequential(mesh: &Mesh) -> Result<(Mesh, CleanStats), CleanError> {
    use std::collections::HashMap;
    use std::collections::hash_map::Entry;
    let mut stats = CleanStats {
        vertices_in: mesh.positions.len() as u64,
        faces_in: mesh.triangles.len() as u64,
        ..Default::default()
    };
    let count = mesh.positions.len();
    let key = weld_key;
    let mut remap: Vec<u32> = vec![u32::MAX; count];
    let mut by_pos: HashMap<[u32; 3], u32> = HashMap::with_capacity(count);
    let mut positions: Vec<[f32; 3]> = Vec::with_capacity(count);
    let mut triangles: Vec<[u32; 3]> = Vec::with_capacity(mesh.triangles.len());
    let mut seen: HashMap<[u32; 3], bool> = HashMap::with_capacity(mesh.triangles.len());
    let mut kept_faces: Vec<u32> = Vec::with_capacity(mesh.triangles.len());
    for (f, t) in mesh.triangles.iter().enumerate() {
        let mut out = [0u32; 3];
        for (slot, &v) in t.iter().enumerate() {
            if v as usize >= count {
                return Err(CleanError::IndexOutOfRange {
                    face: f,
                    vertex: v,
                    count,
                });
            }
            if remap[v as usize] == u32::MAX {
                let p = mesh.positions[v as usize];
                if !p.iter().all(|c| c.is_finite()) {
                    return Err(CleanError::NonFinite {
                        vertex: v,
                        value: p,
                        face: f,
                    });
                }
                let id = match by_pos.entry(key(p)) {
                    Entry::Occupied(e) => *e.get(),
                    Entry::Vacant(e) => {
                        positions.push(p);
                        *e.insert(positions.len() as u32 - 1)
                    }
                };
                remap[v as usize] = id;
            }
            out[slot] = remap[v as usize];
        }
        if out[0] == out[1] || out[1] == out[2] || out[0] == out[2] || zero_area(&positions, out) {
            stats.degenerate += 1;
            continue;
        }
        let canon = canonical(out);
        match seen.entry(canon) {
            Entry::Occupied(_) => {
                stats.duplicate += 1;
                continue;
            }
            Entry::Vacant(e) => {
                e.insert(true);
            }
        }
        if seen.contains_key(&canonical([out[0], out[2], out[1]])) {
            stats.opposite_pairs += 1;
        }
        triangles.push(out);
        kept_faces.push(f as u32);
    }
    // Vertices referenced only by dropped faces stay; drop them too.
    let mut used = vec![false; positions.len()];
    for t in &triangles {
        for &v in t {
            used[v as usize] = true;
        }
    }
    if used.iter().any(|u| !u) {
        let mut new_index = vec![u32::MAX; positions.len()];
        let mut kept = Vec::with_capacity(positions.len());
        for (i, p) in positions.iter().enumerate() {
            if used[i] {
                new_index[i] = kept.len() as u32;
                kept.push(*p);
            }
        }
        for t in &mut triangles {
            *t = t.map(|v| new_index[v as usize]);
        }
        positions = kept;
    }
    stats.vertices_out = positions.len() as u64;
    stats.faces_out = triangles.len() as u64;
    if triangles.is_empty() {
        return Err(CleanError::NothingLeft(stats.faces_in));
    }
    Ok((
        Mesh {
            positions,
            triangles,
            faces: mesh.faces.select(&kept_faces),
        },
        stats,
    ))
}

/// The rotation of `t` that starts with its smallest index (winding kept).
fn canonical(t: [u32; 3]) -> [u32; 3] {
    let m = if t[0] <= t[1] && t[0] <= t[2] {
        0
    } else if t[1] <= t[2] {
        1
    } else {
        2
    };
    [t[m], t[(m + 1) % 3], t[(m + 2) % 3]]
}

fn zero_area(p: &[[f32; 3]], t: [u32; 3]) -> bool {
    let [a, b, c] = t.map(|v| p[v as usize].map(f64::from));
    let u = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let w = [c[0] - a[0], c[1] - a[1], c[2] - a[2]];
    let n = [
        u[1] * w[2] - u[2] * w[1],
        u[2] * w[0] - u[0] * w[2],
        u[0] * w[1] - u[1] * w[0],
    ];
    n == [0.0; 3]
}

#[cfg(test)]
mod tests {

    use std::path::Path;

    /// The parallel and the sequential clean give the same bits, stats and errors.
    fn same_as_sequential(mesh: &Mesh, what: &str) {
        match (clean(mesh), clean_sequential(mesh)) {
            (Ok((a, sa)), Ok((b, sb))) => {
                let bits = |m: &Mesh| -> Vec<[u32; 3]> {
                    m.positions.iter().map(|p| p.map(f32::to_bits)).collect()
                };
                assert_eq!(bits(&a), bits(&b), "{what}: positions");
                assert_eq!(a.triangles, b.triangles, "{what}: triangles");
                assert_eq!(a.faces, b.faces, "{what}: face data");
                assert_eq!(sa, sb, "{what}: stats");
            }
            (Err(a), Err(b)) => assert_eq!(a.to_string(), b.to_string(), "{what}"),
            (a, b) => panic!("{what}: {:?} against {:?}", a.err(), b.err()),
        }
    }

    /// `mesh` as a soup (three vertices per face), every vertex also stored once more
    /// with zeros negated, some faces repeated, reversed, rotated or collapsed.
    fn messed_up(mesh: &Mesh, seed: u64) -> Mesh {
        let mut x = seed;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut out = Mesh::default();
        for (f, t) in mesh.triangles.iter().enumerate() {
            let mut tri = [0u32; 3];
            for (slot, &v) in t.iter().enumerate() {
                let p = mesh.positions[v as usize];
                let p = if next() % 2 == 0 {
                    p.map(|c| if c == 0.0 { -c } else { c })
                } else {
                    p
                };
                out.positions.push(p);
                tri[slot] = out.positions.len() as u32 - 1;
            }
            out.triangles.push(tri);
            if !mesh.faces.normals.is_empty() {
                out.faces.normals.push(mesh.faces.normals[f]);
            }
            let extra = match next() % 16 {
                0 => Some(tri),
                1 => Some([tri[0], tri[2], tri[1]]),
                2 => Some([tri[1], tri[2], tri[0]]),
                3 => Some([tri[0], tri[0], tri[1]]),
                _ => None,
            };
            if let Some(e) = extra {
                out.triangles.push(e);
                if !mesh.faces.normals.is_empty() {
                    out.faces.normals.push([f as f32, 0.0, 1.0]);
                }
            }
        }
        // Unused vertices too.
        out.positions.push([7.0, 7.0, 7.0]);
        out
    }

    #[test]
    fn parallel_clean_equals_sequential_on_fixtures_and_soups() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures");
        let mut n = 0;
        for rel in [
            "classic/spot_triangulated.obj",
            "classic/blub_open.obj",
            "topology/cube_soup.obj",
            "topology/nonoriented_edge.obj",
            "garments/makehuman/female_casualsuit01.obj",
            "shapenet_v2/02958343/6dc915d2efaf5edd205c875d905de4c4/models/model_normalized.obj",
            "3dfront_mini/assembled_reference.obj",
        ] {
            let mesh = crate::mesh::load::load_path(&root.join(rel)).unwrap().mesh;
            same_as_sequential(&mesh, rel);
            for seed in [1, 2] {
                same_as_sequential(&messed_up(&mesh, seed * 0x9e37_79b9), rel);
            }
            n += 1;
        }
        assert_eq!(n, 7);
    }

    #[test]
    fn parallel_clean_reports_the_first_error_in_face_order() {
        let mut mesh = messed_up(&crate::mesh::procedural::sphere(1.0, 24, 12), 5);
        let k = mesh.triangles.len() / 2;
        let bad = mesh.triangles[k + 3][1] as usize;
        mesh.positions[bad] = [f32::NAN, 0.0, 0.0];
        mesh.triangles[k + 7][2] = 1 << 30;
        same_as_sequential(&mesh, "NaN before out of range");
        let e = clean(&mesh).unwrap_err();
        assert!(matches!(e, CleanError::NonFinite { .. }), "{e}");
        mesh.triangles[k][0] = 1 << 30;
        same_as_sequential(&mesh, "out of range before NaN");
    }
    use super::*;

    #[test]
    fn welds_and_drops() {
        // Two triangles of a square as a soup, plus a duplicate, a reversed copy,
        // a collinear face and a face with a repeated vertex.
        let mesh = Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [-0.0, 0.0, 0.0],
                [1.0, 1.0, 0.0],
                [0.0, 1.0, 0.0],
                [2.0, 0.0, 0.0],
                [9.0, 9.0, 9.0],
            ],
            triangles: vec![
                [0, 1, 2],
                [3, 4, 5],
                [1, 2, 0],
                [0, 2, 1],
                [0, 1, 6],
                [0, 0, 5],
            ],
            ..Default::default()
        };
        let (m, s) = clean(&mesh).unwrap();
        assert_eq!(m.positions.len(), 4);
        assert_eq!(m.triangles, vec![[0, 1, 2], [0, 2, 3], [0, 2, 1]]);
        assert_eq!(s.duplicate, 1);
        assert_eq!(s.degenerate, 2);
        assert_eq!(s.opposite_pairs, 1);
        assert_eq!(s.vertices_removed(), 4);
    }

    #[test]
    fn rejects_bad_vertices() {
        let mesh = Mesh {
            positions: vec![[0.0, 0.0, 0.0], [f32::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
            triangles: vec![[0, 1, 2]],
            ..Default::default()
        };
        let e = clean(&mesh).unwrap_err().to_string();
        assert!(
            e.contains("face 1 uses vertex 2") && e.contains("not finite"),
            "{e}"
        );
        let mesh = Mesh {
            positions: vec![[0.0; 3]],
            triangles: vec![[0, 0, 0]],
            ..Default::default()
        };
        assert!(matches!(clean(&mesh), Err(CleanError::NothingLeft(1))));
    }
}
