//! Times mesh loading alone, in process, for docs/PERFORMANCE.md (issue 16, OBJ files with
//! UVs and materials): `cargo run --release --example load_bench -- MESH [RUNS]`. Prints each
//! run's wall and CPU seconds (user + system, all threads) and MB/s, the medians, and a
//! SHA-256 of everything loaded (positions, triangles, face normals, UVs, material indices,
//! materials, warnings), so two builds can be shown to load the same mesh.

use sha2::{Digest, Sha256};
use std::time::Instant;

/// CPU seconds (user + system, all threads) of this process so far, from /proc/self/stat.
fn cpu() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The digest of a loaded mesh: every number by its bits, materials and warnings as text.
fn digest(l: &gen_dataset::mesh::load::Loaded) -> String {
    let mut h = Sha256::new();
    let m = &l.mesh;
    let f32s = |h: &mut Sha256, v: &mut dyn Iterator<Item = f32>| {
        for x in v {
            h.update(x.to_bits().to_le_bytes());
        }
    };
    f32s(&mut h, &mut m.positions.iter().flatten().copied());
    for t in m.triangles.iter().flatten() {
        h.update(t.to_le_bytes());
    }
    f32s(&mut h, &mut m.faces.normals.iter().flatten().copied());
    f32s(&mut h, &mut m.faces.uvs.iter().flatten().flatten().copied());
    for i in &m.faces.material {
        h.update(i.to_le_bytes());
    }
    h.update(format!("{:?}{:?}", m.faces.materials, l.warnings).as_bytes());
    let counts = [
        m.positions.len(),
        m.triangles.len(),
        m.faces.normals.len(),
        m.faces.uvs.len(),
        m.faces.material.len(),
        m.faces.materials.len(),
    ];
    h.update(format!("{counts:?}").as_bytes());
    let hex: String = h.finalize().iter().map(|b| format!("{b:02x}")).collect();
    format!("{hex} (counts {counts:?})")
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() >= 2, "usage: load_bench MESH [RUNS]");
    let path = std::path::Path::new(&args[1]);
    let runs: usize = args.get(2).map_or(Ok(3), |s| s.parse())?;
    let mb = std::fs::metadata(path)?.len() as f64 / 1e6;
    let (mut walls, mut cpus, mut last) = (Vec::new(), Vec::new(), String::new());
    for _ in 0..runs {
        let (t, c) = (Instant::now(), cpu());
        let loaded = gen_dataset::mesh::load::load_path(path)?;
        let (wall, cpu_s) = (t.elapsed().as_secs_f64(), cpu() - c);
        println!(
            "  run: {wall:.3} s wall, {cpu_s:.2} s CPU, {:.0} MB/s",
            mb / wall
        );
        walls.push(wall);
        cpus.push(cpu_s);
        last = digest(&loaded);
    }
    let (w, c) = (median(walls), median(cpus));
    println!(
        "{} ({mb:.1} MB): median {w:.3} s wall, {c:.2} s CPU, {:.0} MB/s wall, {:.0} MB per CPU s",
        path.display(),
        mb / w,
        mb / c
    );
    println!("  digest {last}");
    Ok(())
}
