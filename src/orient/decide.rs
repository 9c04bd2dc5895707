//! Turns the evidence into one direction per part: which of its two sides faces the free
//! space the observer occupies.
//!
//! Evidence, per part and side, counts rays that show the side is free space ("air"):
//! - direct: for an object, a ray from the side that leaves the bounding sphere; for a scene,
//!   a ray from an accepted viewpoint (room air) that meets the side;
//! - relational: a ray from the side that meets the free-space side of a face already
//!   decided (its front after the decision). Meeting a decided face's back tells nothing (the
//!   ray is inside a solid, or in an enclosed structure that has its own rule below).
//!
//! A part is decided by rays when at least [`MIN_EVIDENCE`] rays count and one side leads by
//! `margin` of them. Sources are tried in phases, each followed by relational rounds until
//! nothing new is decided: objects go rays, then authored normals, then volume (closed or
//! nearly closed parts turned outwards); scenes go authored normals, then rays, then volume.
//! Once everything is decided, a part decided by rays whose evidence, read against all the
//! decisions, no longer clears the margin is undone (it looked clear before its neighbours
//! were decided). A part nothing decides keeps its authored winding: the direction most of
//! its area has as loaded, so the same part gets the same result alone, beside others or in
//! a scene.

use super::parts::{Parts, centred_volume};
use super::rays::Hit;
use glam::DVec3;

/// Rays that must count before rays decide a part.
pub const MIN_EVIDENCE: u32 = 2;

/// Authored normals decide a part when faces carrying them cover at least this share of its
/// area...
pub const NORMALS_COVER: f64 = 0.5;

/// ...and, by area, this share of that lead (0.5: a 75 / 25 split).
pub const NORMALS_LEAD: f64 = 0.5;

/// How a part was decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum How {
    /// By rays (direct and relational).
    Rays,
    /// By authored normals.
    Normals,
    /// Closed or nearly closed, turned outwards.
    Volume,
    /// Nothing decided: kept as loaded.
    Kept,
}

/// Everything the decision reads.
pub struct Inputs<'a> {
    /// Positions in the unit frame.
    pub pos: &'a [DVec3],
    /// Triangles.
    pub tris: &'a [[u32; 3]],
    /// The parts.
    pub parts: &'a Parts,
    /// Per face: +1 authored normal agrees with the winding, -1 disagrees, 0 none or unclear.
    pub authored: &'a [i8],
    /// Per face: its area.
    pub area: &'a [f64],
    /// The faces that cast rays, and their hits (`2 * k` per face, front side first).
    pub sampled: &'a [u32],
    /// Hits of `sampled`.
    pub hits: &'a [Hit],
    /// Rays per side.
    pub k: usize,
    /// Hits of the accepted scene viewpoints.
    pub viewpoint_hits: &'a [Vec<Hit>],
    /// A scene (the observer is inside) rather than an object.
    pub scene: bool,
    /// The lead one side needs, as a share of the rays that count.
    pub margin: f64,
}

/// Per part: +1 keep its first face's winding (and every face's relative one), -1 reverse;
/// how it was decided; and the rays that counted for it in the end.
pub struct Decision {
    /// +1 or -1 per part.
    pub turn: Vec<i8>,
    /// How each part was decided.
    pub how: Vec<How>,
    /// Rays that counted for each part (both sides), with every decision known.
    pub evidence: Vec<u32>,
}

/// Decides every part (see the module comment).
pub fn decide(inp: &Inputs) -> Decision {
    let n = inp.parts.parts.len();
    let mut d = Decision {
        turn: vec![0; n],
        how: vec![How::Kept; n],
        evidence: vec![0; n],
    };
    let direct = direct_evidence(inp);
    let phases: [Phase; 3] = if inp.scene {
        [Phase::Normals, Phase::Rays, Phase::Volume]
    } else {
        [Phase::Rays, Phase::Normals, Phase::Volume]
    };
    let mut rays_on = false;
    for phase in phases {
        match phase {
            Phase::Rays => rays_on = true,
            Phase::Normals => by_normals(inp, &mut d),
            Phase::Volume => by_volume(inp, &mut d),
        }
        if rays_on {
            rounds(inp, &direct, &mut d);
        }
    }
    if rays_on {
        settle(inp, &direct, &mut d);
    }
    for (k, part) in inp.parts.parts.iter().enumerate() {
        if d.turn[k] == 0 {
            d.turn[k] = as_loaded(inp, part);
        }
    }
    let fin = relational_evidence(inp, &d.turn);
    for k in 0..n {
        d.evidence[k] = direct[k][0] + direct[k][1] + fin[k][0] + fin[k][1];
    }
    d
}

#[derive(Clone, Copy)]
enum Phase {
    Rays,
    Normals,
    Volume,
}

/// Side of a face's part that side `side` (0 front, 1 back, as loaded) of face `f` is.
fn part_side(inp: &Inputs, f: u32, side: usize) -> usize {
    if inp.parts.relative[f as usize] > 0 {
        side
    } else {
        1 - side
    }
}

/// Direct evidence per part and side: escaping face rays (objects), viewpoint hits (scenes).
fn direct_evidence(inp: &Inputs) -> Vec<[u32; 2]> {
    let mut air = vec![[0u32; 2]; inp.parts.parts.len()];
    if inp.scene {
        for (g, front) in inp.viewpoint_hits.iter().flatten().filter_map(|h| h.met()) {
            let p = inp.parts.part_of[g as usize] as usize;
            air[p][part_side(inp, g, if front { 0 } else { 1 })] += 1;
        }
        return air;
    }
    for (i, &f) in inp.sampled.iter().enumerate() {
        let p = inp.parts.part_of[f as usize] as usize;
        for side in 0..2 {
            let rays = &inp.hits[(2 * i + side) * inp.k..(2 * i + side + 1) * inp.k];
            air[p][part_side(inp, f, side)] += rays.iter().filter(|h| h.escaped()).count() as u32;
        }
    }
    air
}

/// Relational evidence per part and side, against the decided parts of `turn`.
fn relational_evidence(inp: &Inputs, turn: &[i8]) -> Vec<[u32; 2]> {
    let parts = inp.parts;
    let mut air = vec![[0u32; 2]; parts.parts.len()];
    for (i, &f) in inp.sampled.iter().enumerate() {
        let p = parts.part_of[f as usize];
        for side in 0..2 {
            let rays = &inp.hits[(2 * i + side) * inp.k..(2 * i + side + 1) * inp.k];
            for (g, front) in rays.iter().filter_map(|h| h.met()) {
                let q = parts.part_of[g as usize];
                let t = turn[q as usize];
                if q == p || t == 0 {
                    continue;
                }
                // g's front after the decision is its loaded front when this is positive.
                let kept = parts.relative[g as usize] * t > 0;
                if front == kept {
                    air[p as usize][part_side(inp, f, side)] += 1;
                }
            }
        }
    }
    air
}

/// The leads rays must show, tried in turn: the clearest parts are decided first, so a
/// part with weak evidence is judged with its clearer neighbours already decided.
const TIERS: [f64; 3] = [0.9, 0.75, 0.5];

/// Decides undecided parts by direct and relational rays, clearest first, until nothing
/// changes.
fn rounds(inp: &Inputs, direct: &[[u32; 2]], d: &mut Decision) {
    let tiers = TIERS.iter().copied().filter(|&t| t > inp.margin);
    for lead in tiers.chain([inp.margin]) {
        while decide_round(inp, direct, lead, d) {}
    }
}

/// One round at `lead`: decides every undecided part whose evidence clears it; true when
/// one was decided.
fn decide_round(inp: &Inputs, direct: &[[u32; 2]], lead: f64, d: &mut Decision) -> bool {
    let rel = relational_evidence(inp, &d.turn);
    let mut changed = false;
    for k in 0..d.turn.len() {
        if d.turn[k] != 0 {
            continue;
        }
        let (a, b) = (direct[k][0] + rel[k][0], direct[k][1] + rel[k][1]);
        let total = a + b;
        if total >= MIN_EVIDENCE && a.abs_diff(b) as f64 >= lead * total as f64 {
            d.turn[k] = if a > b { 1 } else { -1 };
            d.how[k] = How::Rays;
            changed = true;
        }
    }
    changed
}

/// The direction most of a part's area has as loaded.
fn as_loaded(inp: &Inputs, part: &super::parts::Part) -> i8 {
    let kept: f64 = part
        .faces
        .iter()
        .map(|&f| inp.area[f as usize] * inp.parts.relative[f as usize] as f64)
        .sum();
    if kept < 0.0 { -1 } else { 1 }
}

/// With every decision known, a part decided by rays whose evidence no longer clears the
/// margin (it looked clear before its neighbours were decided) is undone, until nothing
/// changes (at most a few times).
fn settle(inp: &Inputs, direct: &[[u32; 2]], d: &mut Decision) {
    for _ in 0..8 {
        let rel = relational_evidence(inp, &d.turn);
        let mut changed = false;
        for k in 0..d.turn.len() {
            if d.how[k] != How::Rays {
                continue;
            }
            let (a, b) = (direct[k][0] + rel[k][0], direct[k][1] + rel[k][1]);
            let clear = a + b >= MIN_EVIDENCE
                && a.abs_diff(b) as f64 >= inp.margin * (a + b) as f64
                && (a > b) == (d.turn[k] > 0);
            if !clear {
                d.turn[k] = 0;
                d.how[k] = How::Kept;
                changed = true;
            }
        }
        if !changed {
            break;
        }
    }
}

/// Decides undecided parts whose faces carry clear authored normals over enough area.
fn by_normals(inp: &Inputs, d: &mut Decision) {
    for (k, part) in inp.parts.parts.iter().enumerate() {
        if d.turn[k] != 0 {
            continue;
        }
        let (mut lead, mut covered, mut total) = (0.0, 0.0, 0.0);
        for &f in &part.faces {
            let (a, w) = (inp.authored[f as usize], inp.area[f as usize]);
            total += w;
            if a != 0 {
                covered += w;
                lead += w * (a * inp.parts.relative[f as usize]) as f64;
            }
        }
        if covered > 0.0 && covered >= NORMALS_COVER * total && lead.abs() >= NORMALS_LEAD * covered
        {
            d.turn[k] = if lead > 0.0 { 1 } else { -1 };
            d.how[k] = How::Normals;
        }
    }
}

/// Turns undecided closed or nearly closed parts outwards (positive centred volume).
fn by_volume(inp: &Inputs, d: &mut Decision) {
    for (k, part) in inp.parts.parts.iter().enumerate() {
        if d.turn[k] != 0 || !part.nearly_closed() {
            continue;
        }
        let v = centred_volume(inp.pos, inp.tris, &part.faces, |f| {
            inp.parts.relative[f as usize]
        });
        if v != 0.0 {
            d.turn[k] = if v > 0.0 { 1 } else { -1 };
            d.how[k] = How::Volume;
        }
    }
}
