//! Decides each connected part as a whole: consistent winding inside, one direction from its votes.
//!
//! A part is a set of faces joined across manifold edges (edges with exactly two faces).
//! Inside a part, winding is made consistent breadth first from its most clearly seen
//! face ([`super::propagate::propagate`]). The part then faces the way most of its
//! votes say (each face's front and back counts, read through its new winding). A part
//! no ray saw (enclosed inner structure) is turned outwards if it is closed or nearly
//! closed (at most 10% boundary edges): positive volume measured from its centroid. An
//! unseen open part is decided by look-out rays from a sample of its faces
//! ([`super::local`]) when they agree clearly (by at least two rays per sampled face):
//! the side that sees the outside, or the fronts of decided parts, faces out. Anything
//! else keeps its seed's winding.

use super::propagate::propagate;
use glam::DVec3;

/// A connected part of a mesh (faces joined across manifold edges).
pub struct Part {
    /// Its faces, ascending.
    pub faces: Vec<u32>,
    /// True when it has no boundary edge and no non-manifold edge.
    pub closed: bool,
    /// Fraction of its edge uses on a boundary edge.
    pub boundary_fraction: f64,
}

/// The connected parts of a mesh over manifold edges, ordered by their first face.
pub fn parts(tris: &[[u32; 3]]) -> Vec<Part> {
    let uses = super::propagate::edge_uses(tris);
    let mut parent: Vec<u32> = (0..tris.len() as u32).collect();
    fn find(p: &mut [u32], mut x: u32) -> u32 {
        while p[x as usize] != x {
            p[x as usize] = p[p[x as usize] as usize];
            x = p[x as usize];
        }
        x
    }
    let mut boundary_of = vec![0u32; tris.len()];
    let mut nonmanifold_of = vec![0u32; tris.len()];
    let mut i = 0;
    while i < uses.len() {
        let mut j = i;
        while j < uses.len() && (uses[j].0, uses[j].1) == (uses[i].0, uses[i].1) {
            j += 1;
        }
        if j - i == 1 {
            boundary_of[uses[i].2 as usize] += 1;
        } else if j - i > 2 {
            for k in i..j {
                nonmanifold_of[uses[k].2 as usize] += 1;
            }
        }
        for k in (i + 1..j).filter(|_| j - i == 2) {
            let (a, b) = (find(&mut parent, uses[i].2), find(&mut parent, uses[k].2));
            if a != b {
                parent[a.max(b) as usize] = a.min(b);
            }
        }
        i = j;
    }
    let mut index: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
    let mut out: Vec<Part> = Vec::new();
    let mut stats: Vec<(u32, u32, u32)> = Vec::new();
    for f in 0..tris.len() as u32 {
        let r = find(&mut parent, f);
        let k = *index.entry(r).or_insert_with(|| {
            out.push(Part {
                faces: Vec::new(),
                closed: false,
                boundary_fraction: 0.0,
            });
            stats.push((0, 0, 0));
            out.len() - 1
        });
        out[k].faces.push(f);
        stats[k].0 += 3;
        stats[k].1 += boundary_of[f as usize];
        stats[k].2 += nonmanifold_of[f as usize];
    }
    for (p, (edges, bound, nonman)) in out.iter_mut().zip(stats) {
        p.closed = bound == 0 && nonman == 0;
        p.boundary_fraction = bound as f64 / edges as f64;
    }
    out
}

/// Per face of a mesh with `faces` faces split into `parts`: whether its part is closed
/// or nearly so (at most 10% boundary edge uses).
pub fn closed_parts(parts: &[Part], faces: usize) -> Vec<bool> {
    let mut out = vec![false; faces];
    for p in parts {
        let nearly = p.boundary_fraction <= NEARLY_CLOSED;
        for &f in &p.faces {
            out[f as usize] = nearly;
        }
    }
    out
}

/// Parts with at most this fraction of boundary edge uses count as nearly closed.
pub const NEARLY_CLOSED: f64 = 0.1;

/// How a part was decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decided {
    /// By the sum of its faces' votes.
    Votes,
    /// Closed and unseen: turned to positive volume.
    Volume,
    /// Unseen and open: by looking out from its faces.
    LookOut,
    /// Nothing to go by: first face's winding kept.
    Kept,
}

/// Per face +1 (keep) or -1 (flip), and per part how it was decided.
pub fn decide(
    pos: &[DVec3],
    tris: &[[u32; 3]],
    parts: &[Part],
    votes: &[[u32; 2]],
    look_out: impl Fn(&[(u32, i8)], &[i8]) -> i64,
) -> (Vec<i8>, Vec<Decided>) {
    let margin = |f: u32| votes[f as usize][0] as i64 - votes[f as usize][1] as i64;
    let mut decision = vec![0i8; tris.len()];
    for p in parts {
        // Seed: the most clearly seen face (first on ties), in its voted direction.
        let seed = *p
            .faces
            .iter()
            .max_by_key(|&&f| (margin(f).abs(), std::cmp::Reverse(f)))
            .expect("a part has faces");
        decision[seed as usize] = if margin(seed) < 0 { -1 } else { 1 };
    }
    propagate(tris, &mut decision);
    for &f in parts.iter().flat_map(|p| &p.faces) {
        // Faces not reached cannot occur within a part; keep them if they do.
        if decision[f as usize] == 0 {
            decision[f as usize] = 1;
        }
    }
    let mut how = vec![Decided::Kept; parts.len()];
    let mut unseen = Vec::new();
    // Pass 1: parts that rays saw.
    for (k, p) in parts.iter().enumerate() {
        let score: i64 = p
            .faces
            .iter()
            .map(|&f| decision[f as usize] as i64 * margin(f))
            .sum();
        if score == 0 {
            unseen.push(k);
            continue;
        }
        how[k] = Decided::Votes;
        if score < 0 {
            for &f in &p.faces {
                decision[f as usize] = -decision[f as usize];
            }
        }
    }
    // Pass 2: unseen parts: closed or nearly closed ones outwards by volume, open ones by
    // look-out rays against the decided parts.
    let seen_decision: Vec<i8> = {
        let mut d = decision.clone();
        for &k in &unseen {
            for &f in &parts[k].faces {
                d[f as usize] = 0;
            }
        }
        d
    };
    for k in unseen {
        let p = &parts[k];
        let (turn, h) = if p.boundary_fraction <= NEARLY_CLOSED {
            let volume = centred_volume(pos, tris, &p.faces, &decision);
            (if volume < 0.0 { -1 } else { 1 }, Decided::Volume)
        } else {
            let step = (p.faces.len() / 64).max(1);
            let sample: Vec<(u32, i8)> = p
                .faces
                .iter()
                .step_by(step)
                .map(|&f| (f, decision[f as usize]))
                .collect();
            let looked = look_out(&sample, &seen_decision);
            // Only a clear majority of the sample's rays decides.
            if looked.unsigned_abs() as usize >= 4.max(sample.len() * 2) {
                (looked.signum(), Decided::LookOut)
            } else {
                (1, Decided::Kept)
            }
        };
        how[k] = h;
        if turn < 0 {
            for &f in &p.faces {
                decision[f as usize] = -decision[f as usize];
            }
        }
    }
    (decision, how)
}

/// Signed volume of a part (faces read with `decision`) measured from the centroid of its
/// vertices: exact for a closed part, and for a nearly closed one the volume with its holes
/// closed by cones to that centroid (so it does not depend on where the part is).
pub fn centred_volume(pos: &[DVec3], tris: &[[u32; 3]], faces: &[u32], decision: &[i8]) -> f64 {
    let mut c = DVec3::ZERO;
    for &f in faces {
        for v in tris[f as usize] {
            c += pos[v as usize];
        }
    }
    c /= (3 * faces.len()).max(1) as f64;
    faces
        .iter()
        .map(|&f| {
            let [a, b, d] = tris[f as usize].map(|v| pos[v as usize] - c);
            let s = if decision.is_empty() {
                1
            } else {
                decision[f as usize]
            };
            s as f64 * a.dot(b.cross(d)) / 6.0
        })
        .sum()
}
