//! Re-orients faces by visibility: each face is turned to face the free space it is seen from.
//!
//! Stages, one file each:
//! 1. [`double_sided`]: exactly coincident faces with opposite winding become one face.
//! 2. [`views`]: rays from many directions outside the bounding sphere (orthographic
//!    grids), then from viewpoints inside free space (centres of large empty cells of a
//!    coarse octree, accepted only where the faces already decided are seen from their
//!    front); each first hit votes for the side of the face the ray arrives on.
//! 3. [`parts`]: each connected part (faces joined across manifold edges) gets a
//!    consistent winding ([`propagate`], from its most clearly seen face) and then faces
//!    the way the sum of its votes says. So faces no ray saw follow their seen
//!    neighbours. A part no ray saw is turned outwards if closed (enclosed inner
//!    structure), else decided by [`local`] look-out rays from a sample of its faces, else
//!    keeps its first face's winding.

pub mod double_sided;
pub mod local;
pub mod parts;
pub mod propagate;
pub mod views;

use crate::geometry::bvh::RayBvh;
use crate::mesh::Mesh;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// Whether and how faces are re-oriented.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
#[serde(rename_all = "snake_case")]
pub enum OrientMode {
    /// Visibility voting with propagation (the default).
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
    /// View directions outside the bounding sphere (Fibonacci-spread over the sphere).
    pub views: u32,
    /// Rays per side of each exterior view's orthographic grid.
    pub resolution: u32,
    /// Also vote from viewpoints inside free space.
    pub interior: bool,
    /// At most this many interior viewpoints.
    pub interior_viewpoints: u32,
    /// Rays cast from each interior viewpoint.
    pub interior_rays: u32,
}

impl Default for OrientParams {
    fn default() -> Self {
        Self {
            mode: OrientMode::Visibility,
            views: 64,
            resolution: 160,
            interior: true,
            interior_viewpoints: 48,
            interior_rays: 8192,
        }
    }
}

/// What orientation did to one shape.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OrientStats {
    /// Faces whose winding was reversed.
    pub flipped: u64,
    /// Faces no ray saw (from outside or from an accepted interior viewpoint).
    pub unseen: u64,
    /// Faces of unseen open parts decided by looking out from their faces.
    pub looked_out: u64,
    /// Unseen faces oriented with the part they belong to (from its seen faces, or as an
    /// enclosed closed part turned outwards).
    pub propagated: u64,
    /// Faces removed because they coincide with another face of opposite winding.
    pub double_sided_removed: u64,
    /// Interior viewpoints accepted.
    pub interior_viewpoints: u64,
    /// Rays cast.
    pub rays: u64,
}

/// Orients `mesh` (cleaned: welded, no degenerate or repeated faces). Returns the new mesh,
/// the counters and the seconds spent.
pub fn orient(mesh: &Mesh, params: &OrientParams) -> (Mesh, OrientStats, f64) {
    let t0 = Instant::now();
    let mut stats = OrientStats::default();
    if params.mode == OrientMode::None || mesh.triangles.is_empty() {
        return (mesh.clone(), stats, t0.elapsed().as_secs_f64());
    }
    let (mut tris, kept) = double_sided::merge(&mesh.triangles);
    stats.double_sided_removed = (mesh.triangles.len() - tris.len()) as u64;

    // Work in a unit frame: centre the bounding box, longest side 1.
    let (lo, hi) = mesh.bounds().expect("non-empty");
    let (lo, hi) = (DVec3::from_array(lo), DVec3::from_array(hi));
    let scale = 1.0 / (hi - lo).max_element().max(f64::MIN_POSITIVE);
    let centre = (lo + hi) * 0.5;
    let pos: Vec<DVec3> = mesh
        .positions
        .iter()
        .map(|p| (DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64) - centre) * scale)
        .collect();
    let bvh = RayBvh::build(&pos, &tris);
    let normals: Vec<DVec3> = tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|v| pos[v as usize]);
            (b - a).cross(c - a).normalize_or_zero()
        })
        .collect();
    let parts = parts::parts(&tris);
    let votes = views::vote(&pos, &tris, &normals, &bvh, &parts, params, &mut stats);

    stats.unseen = votes.iter().filter(|v| v[0] + v[1] == 0).count() as u64;
    let look_rays = std::sync::atomic::AtomicU64::new(0);
    let (decision, how) = parts::decide(
        &pos,
        &tris,
        &parts,
        &votes,
        |sample: &[(u32, i8)], decided: &[i8]| {
            let (score, rays) = local::look_out(&pos, &tris, &normals, &bvh, sample, decided);
            look_rays.fetch_add(rays, std::sync::atomic::Ordering::Relaxed);
            score
        },
    );
    stats.rays += look_rays.into_inner();
    for (p, h) in parts.iter().zip(&how) {
        let unseen = p.faces.iter().filter(|&&f| {
            let v = votes[f as usize];
            v[0] + v[1] == 0
        });
        match h {
            parts::Decided::LookOut => stats.looked_out += p.faces.len() as u64,
            _ => stats.propagated += unseen.count() as u64,
        }
    }
    for (t, d) in tris.iter_mut().zip(&decision) {
        if *d < 0 {
            t.swap(1, 2);
            stats.flipped += 1;
        }
    }
    (
        Mesh {
            positions: mesh.positions.clone(),
            triangles: tris,
            faces: mesh.faces.select(&kept),
        },
        stats,
        t0.elapsed().as_secs_f64(),
    )
}
