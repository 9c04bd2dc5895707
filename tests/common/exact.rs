//! An exact reference of label rules v1 in rational arithmetic (num-rational), for small
//! meshes and depths: the full 13-axis separating-axis test, the octree it implies, exact
//! closest points with Ericson's regions, ties to the lowest index, and the sign from the
//! pseudo-normal of the exact feature. Written independently of the library's code.
#![allow(dead_code)]

use glam::DVec3;
use num_bigint::BigInt;
use num_rational::BigRational;
use num_traits::{Signed, Zero};
use std::cmp::Ordering;
use std::collections::{BTreeMap, HashMap};

/// A rational number.
pub type Q = BigRational;
/// A rational 3-vector.
pub type V = [Q; 3];

/// The exact value of an `f64`.
pub fn q(x: f64) -> Q {
    BigRational::from_float(x).expect("finite")
}

/// The exact value of a `DVec3`.
pub fn v(p: DVec3) -> V {
    [q(p.x), q(p.y), q(p.z)]
}

fn sub(a: &V, b: &V) -> V {
    [&a[0] - &b[0], &a[1] - &b[1], &a[2] - &b[2]]
}

fn add(a: &V, b: &V) -> V {
    [&a[0] + &b[0], &a[1] + &b[1], &a[2] + &b[2]]
}

fn scale(a: &V, s: &Q) -> V {
    [&a[0] * s, &a[1] * s, &a[2] * s]
}

fn dot(a: &V, b: &V) -> Q {
    &a[0] * &b[0] + &a[1] * &b[1] + &a[2] * &b[2]
}

fn cross(a: &V, b: &V) -> V {
    [
        &a[1] * &b[2] - &a[2] * &b[1],
        &a[2] * &b[0] - &a[0] * &b[2],
        &a[0] * &b[1] - &a[1] * &b[0],
    ]
}

fn is_zero(a: &V) -> bool {
    a.iter().all(Zero::is_zero)
}

/// The lattice point `(i, j, k)` at depth `d`: `-1/2 + (i, j, k) / 2^d`, exactly.
pub fn lattice(c: [u32; 3], d: u8) -> V {
    let n = Q::from_integer(BigInt::from(1u64 << d));
    let half = Q::new(BigInt::from(1), BigInt::from(2));
    c.map(|x| Q::from_integer(BigInt::from(x)) / &n - &half)
}

/// True iff the closed triangle `t` and the closed box `[lo, hi]` meet: all 13 axes of
/// the separating-axis theorem, each with the full projection intervals, exactly.
pub fn tri_box(t: &[V; 3], lo: &V, hi: &V) -> bool {
    let units: [V; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|k| Q::from_integer(BigInt::from((i == k) as i32)))
    });
    let edges = [sub(&t[1], &t[0]), sub(&t[2], &t[1]), sub(&t[0], &t[2])];
    let mut axes: Vec<V> = units.to_vec();
    axes.push(cross(&edges[0], &edges[1]));
    for u in &units {
        for e in &edges {
            axes.push(cross(u, e));
        }
    }
    let corners: Vec<V> = (0..8)
        .map(|c| {
            std::array::from_fn(|k| {
                if (c >> k) & 1 == 1 {
                    hi[k].clone()
                } else {
                    lo[k].clone()
                }
            })
        })
        .collect();
    for a in axes.iter().filter(|a| !is_zero(a)) {
        let tp: Vec<Q> = t.iter().map(|p| dot(a, p)).collect();
        let bp: Vec<Q> = corners.iter().map(|p| dot(a, p)).collect();
        let (tmin, tmax) = (tp.iter().min().unwrap(), tp.iter().max().unwrap());
        let (bmin, bmax) = (bp.iter().min().unwrap(), bp.iter().max().unwrap());
        if tmin > bmax || tmax < bmin {
            return false;
        }
    }
    true
}

/// The surface cells of the rules-v1 octree of depth `d` (split iff a triangle overlaps
/// the closed cell), each with its overlapping triangles, by recursive subdivision.
pub fn surface_cells(pos: &[V], tris: &[[u32; 3]], d: u8) -> BTreeMap<[u32; 3], Vec<u32>> {
    let mut out = BTreeMap::new();
    let all: Vec<u32> = (0..tris.len() as u32).collect();
    descend(pos, tris, d, [0, 0, 0], 0, &all, &mut out);
    out
}

fn descend(
    pos: &[V],
    tris: &[[u32; 3]],
    d: u8,
    min: [u32; 3],
    level: u8,
    cand: &[u32],
    out: &mut BTreeMap<[u32; 3], Vec<u32>>,
) {
    let size = 1u32 << (d - level);
    let (lo, hi) = (lattice(min, d), lattice(min.map(|x| x + size), d));
    let here: Vec<u32> = cand
        .iter()
        .copied()
        .filter(|&t| tri_box(&tris[t as usize].map(|i| pos[i as usize].clone()), &lo, &hi))
        .collect();
    if here.is_empty() {
        return;
    }
    if level == d {
        out.insert(min, here);
        return;
    }
    let half = size / 2;
    for c in 0..8u32 {
        let m = [0, 1, 2].map(|k| min[k] + ((c >> k) & 1) * half);
        descend(pos, tris, d, m, level + 1, &here, out);
    }
}

/// The rows of the rules-v1 octree: the distinct corners of all leaves, each with the
/// level of the finest leaf touching it, as `((i, j, k), level)` ordered by `(k, j, i)`.
pub fn leaf_corners(surface: &BTreeMap<[u32; 3], Vec<u32>>, d: u8) -> Vec<([u32; 3], u8)> {
    let mut rows: BTreeMap<[u32; 3], u8> = BTreeMap::new();
    let mut corner = |m: [u32; 3], s: u32, l: u8| {
        for c in 0..8u32 {
            let p = [0, 1, 2].map(|k| m[k] + ((c >> k) & 1) * s);
            let key = [p[2], p[1], p[0]];
            let e = rows.entry(key).or_insert(l);
            *e = (*e).max(l);
        }
    };
    // Walk the tree: a cell is split iff it contains a surface cell.
    fn walk(
        surface: &BTreeMap<[u32; 3], Vec<u32>>,
        d: u8,
        m: [u32; 3],
        l: u8,
        f: &mut dyn FnMut([u32; 3], u32, u8),
    ) {
        let s = 1u32 << (d - l);
        let occupied = surface
            .keys()
            .any(|c| (0..3).all(|k| c[k] >= m[k] && c[k] < m[k] + s));
        if !occupied || l == d {
            f(m, s, l);
            return;
        }
        for c in 0..8u32 {
            let cm = [0, 1, 2].map(|k| m[k] + ((c >> k) & 1) * (s / 2));
            walk(surface, d, cm, l + 1, f);
        }
    }
    walk(surface, d, [0, 0, 0], 0, &mut corner);
    rows.into_iter()
        .map(|([k, j, i], l)| ([i, j, k], l))
        .collect()
}

/// Where the exact closest point of a triangle lies.
#[derive(Clone, Debug, PartialEq)]
pub enum Feat {
    /// Vertex slot 0, 1, 2.
    Vertex(usize),
    /// Edge from slot i to slot (i + 1) % 3.
    Edge(usize),
    /// The face's interior.
    Face,
}

/// The exact closest point of triangle `t` to `p` (Ericson's regions in rationals): the
/// point, its squared distance and the feature.
pub fn closest(p: &V, t: &[V; 3]) -> (V, Q, Feat) {
    let [a, b, c] = t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(&ab, &ap), dot(&ac, &ap));
    let zero = Q::zero();
    let d2of = |x: &V| {
        let w = sub(p, x);
        dot(&w, &w)
    };
    if d1 <= zero && d2 <= zero {
        return (a.clone(), d2of(a), Feat::Vertex(0));
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(&ab, &bp), dot(&ac, &bp));
    if d3 >= zero && d4 <= d3 {
        return (b.clone(), d2of(b), Feat::Vertex(1));
    }
    let vc = &d1 * &d4 - &d3 * &d2;
    if vc <= zero && d1 >= zero && d3 <= zero {
        let x = add(a, &scale(&ab, &(&d1 / (&d1 - &d3))));
        return (x.clone(), d2of(&x), Feat::Edge(0));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(&ab, &cp), dot(&ac, &cp));
    if d6 >= zero && d5 <= d6 {
        return (c.clone(), d2of(c), Feat::Vertex(2));
    }
    let vb = &d5 * &d2 - &d1 * &d6;
    if vb <= zero && d2 >= zero && d6 <= zero {
        let x = add(a, &scale(&ac, &(&d2 / (&d2 - &d6))));
        return (x.clone(), d2of(&x), Feat::Edge(2));
    }
    let va = &d3 * &d6 - &d5 * &d4;
    if va <= zero && (&d4 - &d3) >= zero && (&d5 - &d6) >= zero {
        let w = &d4 - &d3;
        let x = add(b, &scale(&sub(c, b), &(&w / (&w + (&d5 - &d6)))));
        return (x.clone(), d2of(&x), Feat::Edge(1));
    }
    let sum = &va + &vb + &vc;
    let x = add(
        a,
        &add(&scale(&ab, &(&vb / &sum)), &scale(&ac, &(&vc / &sum))),
    );
    (x.clone(), d2of(&x), Feat::Face)
}

/// The reference value of one signed corner.
#[derive(Clone, Debug)]
pub struct Corner {
    /// The winning triangle (exact distance, then lowest index).
    pub triangle: u32,
    /// The exact squared distance.
    pub d2: Q,
    /// The feature of the winner's closest point.
    pub feature: Feat,
    /// -1 inside, +1 outside; 0 when the sign cannot be decided here (an irrational
    /// pseudo-normal within 1e-9 of perpendicular to p - q).
    pub sign: i8,
}

/// The faces around each undirected edge and each vertex, by position.
pub struct Topology {
    edge: HashMap<(u32, u32), Vec<u32>>,
    vertex: HashMap<u32, Vec<u32>>,
}

impl Topology {
    /// Of a mesh's triangles.
    pub fn new(tris: &[[u32; 3]]) -> Self {
        let mut edge: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
        let mut vertex: HashMap<u32, Vec<u32>> = HashMap::new();
        for (t, tri) in tris.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                edge.entry((a.min(b), a.max(b))).or_default().push(t as u32);
                vertex.entry(tri[k]).or_default().push(t as u32);
            }
        }
        Self { edge, vertex }
    }
}

/// The sign rule of v1 at corner `p` for the closest point `x` on feature `f` of
/// triangle `t`: the face normal for a face; for an edge or vertex the (angle-weighted)
/// sum of unit face normals, the face normal of `t` when the faces around cancel exactly
/// (they pair off as coincident faces of opposite winding).
pub fn sign_at(
    p: &V,
    x: &V,
    t: u32,
    f: &Feat,
    pos: &[V],
    tris: &[[u32; 3]],
    topo: &Topology,
) -> i8 {
    let normal = |t: u32| {
        let [a, b, c] = tris[t as usize].map(|i| pos[i as usize].clone());
        cross(&sub(&b, &a), &sub(&c, &a))
    };
    let px = sub(p, x);
    if is_zero(&px) {
        return 1; // a distance of exactly zero is outside
    }
    let exact_sign = |n: &V| match dot(n, &px).cmp(&Q::zero()) {
        Ordering::Less => -1,
        _ => 1,
    };
    let tri = tris[t as usize];
    let faces: Vec<u32> = match f {
        Feat::Face => return exact_sign(&normal(t)),
        Feat::Edge(e) => {
            let (a, b) = (tri[*e], tri[(*e + 1) % 3]);
            topo.edge[&(a.min(b), a.max(b))].clone()
        }
        Feat::Vertex(k) => topo.vertex[&tri[*k]].clone(),
    };
    // Exact cancellation: every face has a partner with the same vertices in opposite order.
    let key = |t: u32| {
        let mut s = tris[t as usize];
        s.sort_unstable();
        s
    };
    let opposite = |s: u32, u: u32| {
        let (x, y) = (tris[s as usize], tris[u as usize]);
        key(s) == key(u)
            && (0..3).any(|r| [y[r], y[(r + 1) % 3], y[(r + 2) % 3]] == [x[0], x[2], x[1]])
    };
    let mut used = vec![false; faces.len()];
    let mut paired = true;
    for i in 0..faces.len() {
        if used[i] {
            continue;
        }
        match (i + 1..faces.len()).find(|&j| !used[j] && opposite(faces[i], faces[j])) {
            Some(j) => {
                used[i] = true;
                used[j] = true;
            }
            None => paired = false,
        }
    }
    if paired {
        return exact_sign(&normal(t));
    }
    // An irrational pseudo-normal: its direction in f64, the sign where it is clear.
    let f64v = |a: &V| DVec3::new(to_f64(&a[0]), to_f64(&a[1]), to_f64(&a[2]));
    let (mut sum, mut weight) = (DVec3::ZERO, 0.0);
    for &s in &faces {
        let n = f64v(&normal(s)).normalize();
        let w = match f {
            Feat::Vertex(k) => {
                let tri_s = tris[s as usize];
                let slot = (0..3).find(|&r| tri_s[r] == tri[*k]).unwrap();
                let c = tri_s.map(|i| f64v(&pos[i as usize]));
                let (u, w) = (c[(slot + 1) % 3] - c[slot], c[(slot + 2) % 3] - c[slot]);
                u.normalize().dot(w.normalize()).clamp(-1.0, 1.0).acos()
            }
            _ => 1.0,
        };
        sum += n * w;
        weight += w;
    }
    // A sum that vanishes (up to rounding, 1e-12 of its terms) takes the face normal of
    // the closest triangle; between that and 1e-9 the reference does not judge.
    if sum.length() <= 1e-12 * weight {
        return exact_sign(&normal(t));
    }
    if sum.length() <= 1e-9 * weight {
        return 0;
    }
    let d = f64v(&px);
    let s = sum.normalize().dot(d);
    if s.abs() <= 1e-9 * d.length() {
        0
    } else if s < 0.0 {
        -1
    } else {
        1
    }
}

/// A rational as the nearest `f64` (num-traits' conversion).
pub fn to_f64(x: &Q) -> f64 {
    num_traits::ToPrimitive::to_f64(x).expect("finite")
}

/// The rules-v1 value of the signed corner `c` (depth `d`): candidates are the triangles
/// of the surface cells touching it; None when it touches none (null).
pub fn signed_corner(
    c: [u32; 3],
    d: u8,
    surface: &BTreeMap<[u32; 3], Vec<u32>>,
    pos: &[V],
    tris: &[[u32; 3]],
    topo: &Topology,
) -> Option<Corner> {
    let mut cand: Vec<u32> = Vec::new();
    for o in 0..8u32 {
        let off = [o & 1, (o >> 1) & 1, (o >> 2) & 1];
        if (0..3).any(|k| c[k] < off[k]) {
            continue;
        }
        if let Some(l) = surface.get(&[c[0] - off[0], c[1] - off[1], c[2] - off[2]]) {
            cand.extend(l);
        }
    }
    cand.sort_unstable();
    cand.dedup();
    let p = lattice(c, d);
    let mut best: Option<(Q, u32, V, Feat)> = None;
    for &t in &cand {
        let (x, d2, f) = closest(&p, &tris[t as usize].map(|i| pos[i as usize].clone()));
        if best.as_ref().is_none_or(|b| d2 < b.0) {
            best = Some((d2, t, x, f));
        }
    }
    let (d2, t, x, f) = best?;
    let sign = sign_at(&p, &x, t, &f, pos, tris, topo);
    Some(Corner {
        triangle: t,
        d2,
        feature: f,
        sign,
    })
}

/// Signed distance of a reference corner as `f64` (sqrt of the exact square, rounded).
pub fn sdf(c: &Corner) -> f64 {
    to_f64(&c.d2).sqrt() * if c.sign < 0 { -1.0 } else { 1.0 }
}

/// True iff `x` is negative (for assertions on rational values).
pub fn negative(x: &Q) -> bool {
    x.is_negative()
}
