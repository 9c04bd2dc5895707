//! Counts, for docs/PERFORMANCE.md, how many triangles rules v1 measures per signed corner:
//! `cargo run --release --example corner_candidates -- MESH [DEPTH]`. Over the octree of the
//! cleaned, normalised mesh (no orientation), prints the signed corners (corners of at least
//! one surface cell), and per corner the surface cells touching it, the triangles their
//! lists gather, and how many of those are distinct (the closest points `label` computes).

use gen_dataset::field::octree;
use gen_dataset::mesh::{clean, load, normalise};
use std::collections::HashMap;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() >= 2, "usage: corner_candidates MESH [DEPTH]");
    let depth: u8 = args
        .get(2)
        .map_or(Ok(9), |s| s.parse())
        .map_err(|e| anyhow::anyhow!("DEPTH {:?}: {e}", args[2]))?;
    let mesh = load::load_path(std::path::Path::new(&args[1]))?.mesh;
    let (mesh, _) = clean::clean(&mesh)?;
    let norm = normalise::normalise(&mesh, &normalise::Normalisation::default())?;
    let tree = octree::build(&norm.positions, &norm.triangles, depth)?;
    // Every corner of every surface cell, with the surface cells touching it.
    let mut corners: HashMap<[u16; 3], Vec<u32>> = HashMap::new();
    for (c, m) in tree.surface.iter().enumerate() {
        for d in 0..8u16 {
            let k = [m[0] + (d & 1), m[1] + ((d >> 1) & 1), m[2] + (d >> 2)];
            corners.entry(k).or_default().push(c as u32);
        }
    }
    let (mut cells, mut gathered, mut distinct) = (0usize, 0usize, 0usize);
    let mut tris = Vec::new();
    for touching in corners.values() {
        tris.clear();
        for &c in touching {
            tris.extend_from_slice(tree.cell_triangles(c as usize));
        }
        cells += touching.len();
        gathered += tris.len();
        tris.sort_unstable();
        tris.dedup();
        distinct += tris.len();
    }
    let n = corners.len().max(1) as f64;
    println!(
        "{} at depth {depth}: {} signed corners; per corner {:.2} surface cells, {:.2} triangles \
         gathered, {:.2} distinct",
        args[1],
        corners.len(),
        cells as f64 / n,
        gathered as f64 / n,
        distinct as f64 / n
    );
    Ok(())
}
