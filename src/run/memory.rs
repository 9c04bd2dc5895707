//! The run's memory bound (`--max-memory`): its default from the machine, and whether a shape
//! is labelled whole, plane by plane, or not at all within its share.
//!
//! Every figure here is an upper bound computed from the octree before any corner is
//! labelled: a plane's rows are bounded by the corners of its leaves' faces
//! ([`PlaneIndex::rows_bound`]), so a shape goes plane by plane sooner than strictly needed,
//! never later; the bytes written are the same either way.

use crate::dataset::write::MemoryShare;
use crate::dataset::write::chunk::writer_bytes;
use crate::dataset::write::record::human_bytes;
use crate::field::label::{PlaneIndex, ROW_BYTES};
use crate::field::octree::Octree;
use crate::geometry::bvh::ClosestBvh;
use crate::geometry::pseudonormal::PseudoNormals;
use glam::DVec3;

/// Share of the memory available at start that the default bound takes.
pub const DEFAULT_SHARE: f64 = 0.75;

/// The bound when the machine's memory cannot be read: 4 GiB.
pub const FALLBACK: u64 = 4 << 30;

/// The default `--max-memory`: [`DEFAULT_SHARE`] of the memory available now (Linux
/// `MemAvailable`, or the cgroup's limit less its use when that is smaller, as under
/// Slurm or in a container), else [`FALLBACK`].
pub fn default_max_memory() -> u64 {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| mem_available(&t));
    let cgroup = cgroup_free();
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => (a.min(b) as f64 * DEFAULT_SHARE) as u64,
        (Some(a), None) | (None, Some(a)) => (a as f64 * DEFAULT_SHARE) as u64,
        (None, None) => FALLBACK,
    }
}

/// `MemAvailable` of a `/proc/meminfo` text, in bytes.
pub fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// The cgroup v2 limit of this process less its current use, when it has a limit.
fn cgroup_free() -> Option<u64> {
    let read = |name: &str| std::fs::read_to_string(format!("/sys/fs/cgroup/{name}")).ok();
    let max: u64 = read("memory.max")?.trim().parse().ok()?;
    let current: u64 = read("memory.current")
        .and_then(|t| t.trim().parse().ok())
        .unwrap_or(0);
    Some(max.saturating_sub(current))
}

/// How a shape's rows are labelled and written.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Fit {
    /// Every row at once, in memory.
    Whole,
    /// A range of planes at a time, by the writer.
    PlaneByPlane,
    /// Not even one plane fits: the message says what is needed and the limit.
    Over(String),
}

/// Bytes a shape holds whatever its rows: the normalised mesh (with its faces' closed
/// parts), its pseudo-normals, the BVH
/// (global closest points), the octree and its plane index, and the column writers of its
/// `columns` columns at zstd level `zstd_level` ([`writer_bytes`]: a page's compressed
/// copy and zstd's context, which grows with the level; the open pages are counted with
/// the rows, as they are written).
#[allow(clippy::too_many_arguments)]
pub fn fixed_bytes(
    positions: &[DVec3],
    triangles: &[[u32; 3]],
    normals: &PseudoNormals,
    bvh: Option<&ClosestBvh>,
    tree: &Octree,
    index: &PlaneIndex,
    (columns, zstd_level): (usize, i32),
) -> u64 {
    let v = 24 * positions.len() as u64;
    // 12 bytes a triangle, and 4 for its closed part (`field::solids`).
    let t = 16 * triangles.len() as u64 + normals.bytes();
    let b = bvh.map_or(0, |_| BVH_BYTES_PER_FACE * triangles.len() as u64);
    v + t + b + tree.bytes() + index.bytes() + writer_bytes(zstd_level) * columns as u64
}

/// Bytes a closest-point BVH holds per triangle: a node and a reordered triangle, about 64.
pub const BVH_BYTES_PER_FACE: u64 = 64;

/// Bytes per loaded vertex that the stages from cleaning to the octree hold at their peak
/// ([`mesh_bytes`]).
pub const MESH_BYTES_PER_VERTEX: u64 = 20;

/// Bytes per face that the stages from cleaning to the octree hold at their peak, besides
/// the face data ([`mesh_bytes`]).
pub const MESH_BYTES_PER_FACE: u64 = 135;

/// What cleaning, orienting, normalising and the octree's build hold at their peak for a
/// loaded mesh, whatever the depth (the octree's leaves are bounded as it builds, the rows
/// from the octree): [`MESH_BYTES_PER_VERTEX`] a vertex as loaded (cleaning holds the
/// loaded and the welded mesh), [`MESH_BYTES_PER_FACE`] a face (the welded mesh, its
/// adjacency and ray tree, its pseudo-normals and the octree's triangle bounds), and the
/// face data (authored normals, UVs, materials), kept to the end. With `global` (closest
/// points on the whole mesh), the BVH built beside the pseudo-normals adds
/// [`BVH_BYTES_PER_FACE`] a face.
///
/// The two rates are fitted to the peak RSS of whole runs at depth 9 (the process's own few
/// MB included): the CesiumMilkTruck subdivided 5 times (1.9 M vertices, 3.7 M faces:
/// 509-540 MB over runs, 539 MB counted), the same faces as a soup (11.1 M vertices as
/// loaded: 673 MB while cleaning, 724 MB counted) and blub subdivided 5 times (6.0 M
/// vertices, 11.9 M faces: 1.42-1.48 GB, 1.73 GB counted); docs/PERFORMANCE.md, "Issue 16
/// at its close".
pub fn mesh_bytes(mesh: &crate::mesh::Mesh, global: bool) -> u64 {
    let f = &mesh.faces;
    let bvh = if global { BVH_BYTES_PER_FACE } else { 0 };
    let face_data = 12 * f.normals.capacity() + 24 * f.uvs.capacity() + 4 * f.material.capacity();
    MESH_BYTES_PER_VERTEX * mesh.positions.len() as u64
        + (MESH_BYTES_PER_FACE + bvh) * mesh.triangles.len() as u64
        + face_data as u64
}

/// Whether a loaded mesh can be cleaned, oriented, normalised and given an octree within
/// `limit` ([`mesh_bytes`], `global` for closest points on the whole mesh); else the message
/// naming what it needs and the limit.
pub fn mesh_fit(mesh: &crate::mesh::Mesh, global: bool, limit: &MemoryShare) -> Result<(), String> {
    let need = mesh_bytes(mesh, global);
    if need <= limit.bytes() {
        return Ok(());
    }
    Err(format!(
        "the mesh ({} vertices, {} faces) does not fit in {limit}: cleaning, orienting, \
         normalising and building its octree need about {} at any depth; raise --max-memory \
         or lower --in-flight",
        mesh.positions.len(),
        mesh.triangles.len(),
        human_bytes(need)
    ))
}

/// Decides how a shape with `fixed` bytes and the planes of `index` is labelled within
/// `limit`; `threads` planes are labelled at once.
pub fn fit(index: &PlaneIndex, fixed: u64, limit: &MemoryShare, threads: usize) -> Fit {
    let n = index.planes();
    let rows: u64 = (0..n).map(|z| index.rows_bound(z)).sum();
    let (peak_z, peak) = (0..n)
        .map(|z| (z, index.plane_bytes(z)))
        .max_by_key(|&(z, b)| (b, std::cmp::Reverse(z)))
        .unwrap_or((0, 0));
    let leaves: u64 = (0..n).map(|z| index.leaves(z) as u64).sum();
    // Whole: every plane's leaf ids, the rows, their encoded form (no larger), and the
    // planes being labelled.
    let whole = fixed + 4 * leaves + 2 * ROW_BYTES * rows + peak * threads.max(1) as u64;
    let share = limit.bytes();
    if whole <= share {
        Fit::Whole
    } else if fixed + peak <= share {
        Fit::PlaneByPlane
    } else {
        Fit::Over(format!(
            "does not fit in {limit} even plane by plane: the mesh, octree and plane index \
             take {} with the column writers, and its largest plane (z = {peak_z} of {n}) needs up to {} to label; \
             raise --max-memory, lower --in-flight or --depth",
            human_bytes(fixed),
            human_bytes(peak)
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_mem_available() {
        let text = "MemTotal:       32000000 kB\nMemFree: 1000 kB\nMemAvailable:   22665836 kB\n";
        assert_eq!(mem_available(text), Some(22665836 * 1024));
        assert_eq!(mem_available("MemTotal: 5 kB\n"), None);
        assert!(default_max_memory() > 0);
    }

    #[test]
    fn a_mesh_is_counted_by_its_vertices_faces_and_face_data() {
        let mut mesh = crate::mesh::Mesh {
            positions: vec![[0.0; 3]; 1000],
            triangles: vec![[0, 1, 2]; 2000],
            ..Default::default()
        };
        let bare = MESH_BYTES_PER_VERTEX * 1000 + MESH_BYTES_PER_FACE * 2000;
        assert_eq!(mesh_bytes(&mesh, false), bare);
        assert_eq!(mesh_bytes(&mesh, true), bare + BVH_BYTES_PER_FACE * 2000);
        mesh.faces.uvs = Vec::with_capacity(2000);
        mesh.faces.material = vec![0; 2000];
        assert!(mesh_bytes(&mesh, false) >= bare + 28 * 2000);
        let share = |b: u64| MemoryShare {
            max_memory: b,
            in_flight: 2,
        };
        let need = mesh_bytes(&mesh, false);
        assert_eq!(mesh_fit(&mesh, false, &share(2 * need)), Ok(()));
        assert!(mesh_fit(&mesh, true, &share(2 * need)).is_err());
        let e = mesh_fit(&mesh, false, &share(2 * need - 2)).unwrap_err();
        assert!(
            e.contains("1000 vertices, 2000 faces")
                && e.contains("--max-memory")
                && e.contains("2 shapes in flight"),
            "{e}"
        );
    }

    #[test]
    fn a_small_tree_fits_whole_and_a_tiny_share_does_not() {
        let p = vec![
            DVec3::new(-0.3, -0.2, 0.01),
            DVec3::new(0.3, -0.25, 0.02),
            DVec3::new(0.0, 0.35, -0.03),
        ];
        let tree = crate::field::octree::build(&p, &[[0, 1, 2]], 5).unwrap();
        let index = PlaneIndex::new(&tree);
        let share = |b: u64| MemoryShare {
            max_memory: b,
            in_flight: 1,
        };
        assert_eq!(fit(&index, 1000, &share(1 << 30), 2), Fit::Whole);
        let peak = (0..index.planes())
            .map(|z| index.plane_bytes(z))
            .max()
            .unwrap();
        assert_eq!(fit(&index, 1000, &share(1000 + peak), 2), Fit::PlaneByPlane);
        match fit(&index, 1000, &share(1000 + peak - 1), 2) {
            Fit::Over(m) => assert!(m.contains("--max-memory"), "{m}"),
            other => panic!("{other:?}"),
        }
    }
}
