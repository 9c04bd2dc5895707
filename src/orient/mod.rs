//! Re-orients faces by visibility: each face turns towards the free space an observer
//! occupies (outside an object; the room air of a scene).
//!
//! Stages, one file each:
//! 1. [`double_sided`]: exactly coincident faces with opposite winding become one face.
//! 2. [`adjacency`] and [`parts`]: faces joined across manifold edges, and across soup
//!    edges that nearly coincide, form parts with one consistent winding each.
//! 3. [`rays`]: every part casts rays from both sides of its faces (all of them, or a
//!    sample of a large part), so evidence follows the geometry whatever a part's size; a
//!    scene also casts rays from [`viewpoints`] in its room air.
//! 4. [`decide`]: each part faces the side its evidence shows to be free space (rays that
//!    leave an object, rays from the room air of a scene, rays that meet the free side of a
//!    decided face), or its authored normals, or (closed parts no ray decides) outwards;
//!    a part nothing decides keeps its authored winding.
//!
//! The rules, with the margins, are in `schemas/README.md` ("Orientation").

pub mod adjacency;
pub mod decide;
pub mod double_sided;
pub mod incidence;
pub mod parts;
pub mod rays;
pub mod viewpoints;

use crate::field::solids::{OPEN, Solids};
use crate::geometry::bvh::RayBvh;
use crate::geometry::vertices;
use crate::mesh::Mesh;
use decide::How;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Whether and how faces are re-oriented.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "snake_case")]
pub enum OrientMode {
    /// Visibility evidence per part (the default).
    #[default]
    Visibility,
    /// Keep the winding as loaded.
    None,
}

/// Parameters of visibility orientation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OrientParams {
    /// The mode.
    pub mode: OrientMode,
    /// Plain mesh files are scenes: the observer stands inside them (`--scene`). 3D-FRONT
    /// shapes are scenes whatever this says.
    pub scene: bool,
    /// Rays from each side of each sampled face.
    pub rays_per_side: u32,
    /// Faces of one part that cast rays, at most (a larger part casts from a sample).
    pub samples_per_part: u32,
    /// Candidate viewpoints of a scene, at most.
    pub viewpoints: u32,
    /// Rays from each viewpoint.
    pub viewpoint_rays: u32,
    /// The lead a side needs, as a share of the rays that count, to decide a part.
    pub margin: f64,
}

impl Default for OrientParams {
    fn default() -> Self {
        Self {
            mode: OrientMode::Visibility,
            scene: false,
            rays_per_side: 8,
            samples_per_part: 512,
            viewpoints: 48,
            viewpoint_rays: 4096,
            margin: 0.5,
        }
    }
}

/// What orientation did to one shape.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OrientStats {
    /// Faces whose winding was reversed.
    pub flipped: u64,
    /// Faces of parts no ray gave evidence about (kept as loaded, or turned by their
    /// authored normals or, when closed, outwards).
    pub unseen: u64,
    /// Faces decided by rays with their part without casting rays themselves (large parts
    /// cast from a sample of their faces).
    pub propagated: u64,
    /// Faces of parts decided by their authored normals.
    pub by_normals: u64,
    /// Faces of closed or nearly closed parts no ray decided, turned outwards.
    pub by_volume: u64,
    /// Faces of parts kept as loaded although rays reached them (the evidence was within
    /// the margin: sheets seen alike from both sides).
    pub ambiguous: u64,
    /// Faces removed because they coincide with another face of opposite winding.
    pub double_sided_removed: u64,
    /// Scene viewpoints accepted (0 for objects).
    pub interior_viewpoints: u64,
    /// Rays cast.
    pub rays: u64,
}

/// Orients `mesh` (cleaned: welded, no degenerate or repeated faces), as a scene when
/// `scene` (or `params.scene`). Returns the new mesh, the counters and the seconds spent.
pub fn orient(mesh: &Mesh, params: &OrientParams, scene: bool) -> (Mesh, OrientStats, f64) {
    orient_owned(mesh.clone(), params, scene)
}

/// [`orient`], taking the mesh: its triangles and its scratch (incidence, adjacency) are
/// freed before the ray BVH is built, and its positions move into the result, so a big
/// mesh is not held twice.
pub fn orient_owned(mesh: Mesh, params: &OrientParams, scene: bool) -> (Mesh, OrientStats, f64) {
    let (mesh, _, stats, seconds) = orient_with_solids(mesh, params, scene);
    (mesh, stats, seconds)
}

/// [`orient_owned`], with the closed or nearly closed part of every face of the result
/// ([`Solids`], for the labeller's exact ties): the parts orientation grew. Without
/// orientation (`--orient none`, or a mesh too big for its rays) the parts are grown all
/// the same (the same joins across manifold and soup edges, on the mesh as loaded, its
/// double-sided faces kept: an edge of a double-sided face is used four times, so it joins
/// nothing and such faces are open). The seconds include the parts.
pub fn orient_with_solids(
    mesh: Mesh,
    params: &OrientParams,
    scene: bool,
) -> (Mesh, Solids, OrientStats, f64) {
    let t0 = Instant::now();
    let mut stats = OrientStats::default();
    if params.mode == OrientMode::None
        || mesh.triangles.is_empty()
        || mesh.triangles.len() > rays::MAX_FACES
    {
        let solids = solids_of(&mesh);
        return (mesh, solids, stats, t0.elapsed().as_secs_f64());
    }
    let vertices = mesh.positions.len();
    let loaded = incidence::Incidence::build(&mesh.triangles, vertices);
    let (mut tris, kept) = double_sided::merge(&mesh.triangles, &loaded);
    // The incidence of what is left: the loaded one when the merge removed nothing.
    let inc = if kept.len() == mesh.triangles.len() {
        loaded
    } else {
        drop(loaded);
        incidence::Incidence::build(&tris, vertices)
    };
    stats.double_sided_removed = (mesh.triangles.len() - tris.len()) as u64;
    let bounds = mesh.bounds().expect("non-empty");
    let Mesh {
        positions,
        triangles,
        faces,
    } = mesh;
    drop(triangles);
    let faces =
        if kept.len() == tris.len() && kept.iter().enumerate().all(|(i, &k)| k as usize == i) {
            faces
        } else {
            faces.select(&kept)
        };
    drop(kept);
    let pos = unit_frame(&positions, bounds);
    // The face normals and areas are made when needed, so that neither is held while the
    // ray BVH is built or the rays are cast.
    let authored = authored_signs(&faces.normals, &face_normals(&pos, &tris));
    let adj = adjacency::Adjacency::build(&pos, &tris, &inc);
    drop(inc);
    let parts = parts::Parts::build(&adj, &pos, &tris);
    drop(adj);
    let solids = solids_from(&parts);
    let sampled = sample(&parts, params.samples_per_part);
    let k = params.rays_per_side.max(1) as usize;
    let scene = scene || params.scene;
    let viewpoint_rays = if scene {
        u64::from(params.viewpoints) * u64::from(params.viewpoint_rays)
    } else {
        0
    };
    let bvh = RayBvh::build_for_rays(&pos, &tris, (sampled.len() * 2 * k) as u64 + viewpoint_rays);
    let scene_rays = rays::Scene {
        pos: &pos,
        tris: &tris,
        bvh: &bvh,
    };
    let hits = rays::from_faces(&scene_rays, &sampled, k as u32);
    stats.rays = hits.len() as u64;
    let seen = if scene {
        viewpoints::observe(
            &scene_rays,
            &authored,
            params.viewpoints,
            params.viewpoint_rays,
        )
    } else {
        viewpoints::Observed::default()
    };
    // The ray BVH is the orientation's biggest structure: gone before deciding.
    drop(bvh);
    let area = face_areas(&pos, &tris);
    stats.interior_viewpoints = seen.hits.len() as u64;
    stats.rays += seen.rays;
    let decision = decide::decide(&decide::Inputs {
        pos: &pos,
        tris: &tris,
        parts: &parts,
        authored: &authored,
        area: &area,
        sampled: &sampled,
        hits: &hits,
        k,
        viewpoint_hits: &seen.hits,
        scene,
        margin: params.margin,
    });
    count(&parts, &decision, params.samples_per_part, &mut stats);
    let mut faces = faces;
    for (f, t) in tris.iter_mut().enumerate() {
        let turn = decision.turn[parts.part_of[f] as usize] * parts.relative[f];
        if turn < 0 {
            t.swap(1, 2);
            faces.flip(f);
            stats.flipped += 1;
        }
    }
    (
        Mesh {
            positions,
            triangles: tris,
            faces,
        },
        solids,
        stats,
        t0.elapsed().as_secs_f64(),
    )
}

/// Per face, its part when the part is closed or nearly closed ([`parts::Part::nearly_closed`]).
fn solids_from(parts: &parts::Parts) -> Solids {
    let closed: Vec<bool> = parts.parts.iter().map(|p| p.nearly_closed()).collect();
    Solids::new(
        parts
            .part_of
            .iter()
            .map(|&k| if closed[k as usize] { k } else { OPEN })
            .collect(),
    )
}

/// The closed parts of a mesh that is not oriented: its parts grown as orientation grows
/// them.
fn solids_of(mesh: &Mesh) -> Solids {
    let Some(bounds) = mesh.bounds() else {
        return Solids::default();
    };
    let pos = unit_frame(&mesh.positions, bounds);
    let adj = adjacency::Adjacency::of(&pos, &mesh.triangles);
    solids_from(&parts::Parts::build(&adj, &pos, &mesh.triangles))
}

/// The unit normal of every face (zero for a degenerate face).
fn face_normals(pos: &[DVec3], tris: &[[u32; 3]]) -> Vec<DVec3> {
    tris.par_iter()
        .map(|t| {
            let [a, b, c] = vertices(pos, *t);
            (b - a).cross(c - a).normalize_or_zero()
        })
        .collect()
}

/// The area of every face.
fn face_areas(pos: &[DVec3], tris: &[[u32; 3]]) -> Vec<f64> {
    tris.par_iter()
        .map(|t| {
            let [a, b, c] = vertices(pos, *t);
            0.5 * (b - a).cross(c - a).length()
        })
        .collect()
}

/// The mesh's positions in a unit frame: bounding box centred, longest side 1.
fn unit_frame(positions: &[[f32; 3]], (lo, hi): ([f64; 3], [f64; 3])) -> Vec<DVec3> {
    let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
    let scale = 1.0 / (hi - lo).max_element().max(f64::MIN_POSITIVE);
    let centre = (lo + hi) * 0.5;
    positions
        .par_iter()
        .map(|p| (DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - centre) * scale)
        .collect()
}

/// Per face: +1 when its authored normal agrees with its winding, -1 when it points the
/// other way, 0 when it has none or one within about 73 degrees of the face's plane.
fn authored_signs(authored: &[[f32; 3]], normals: &[DVec3]) -> Vec<i8> {
    if authored.is_empty() {
        return vec![0; normals.len()];
    }
    authored
        .iter()
        .zip(normals)
        .map(|(a, n)| {
            let a = DVec3::new(a[0] as f64, a[1] as f64, a[2] as f64).normalize_or_zero();
            let c = a.dot(*n);
            if c > 0.3 {
                1
            } else if c < -0.3 {
                -1
            } else {
                0
            }
        })
        .collect()
}

/// The faces that cast rays: every face of a part of at most `per_part` faces, else
/// `per_part` faces spread evenly over it.
fn sample(parts: &parts::Parts, per_part: u32) -> Vec<u32> {
    let per_part = per_part.max(1) as usize;
    let mut out = Vec::new();
    for p in &parts.parts {
        if p.faces.len() <= per_part {
            out.extend_from_slice(&p.faces);
        } else {
            let n = p.faces.len();
            out.extend((0..per_part).map(|i| p.faces[i * n / per_part]));
        }
    }
    out
}

/// The per-face counters of `decision`.
fn count(parts: &parts::Parts, decision: &decide::Decision, per_part: u32, s: &mut OrientStats) {
    for (k, p) in parts.parts.iter().enumerate() {
        let n = p.faces.len() as u64;
        let seen = decision.evidence[k] > 0;
        if !seen {
            s.unseen += n;
        }
        match decision.how[k] {
            How::Rays => s.propagated += n - n.min(u64::from(per_part.max(1))),
            How::Normals => s.by_normals += n,
            How::Volume => s.by_volume += n,
            How::Kept if seen => s.ambiguous += n,
            How::Kept => {}
        }
    }
}
