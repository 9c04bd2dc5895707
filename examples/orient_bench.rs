//! Times visibility orientation at the default settings:
//! `cargo run --release --example orient_bench -- MESH [RUNS]`; prints the median wall time
//! and rays per second (docs/PERFORMANCE.md).

use gen_dataset::orient::{OrientParams, orient};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() >= 2, "usage: orient_bench MESH [RUNS]");
    let runs: usize = args.get(2).map_or(Ok(5), |r| r.parse())?;
    let mesh = gen_dataset::mesh::load::load_path(std::path::Path::new(&args[1]))?.mesh;
    let (mesh, _) = gen_dataset::mesh::clean::clean(&mesh)?;
    let mut times = Vec::new();
    let mut rays = 0;
    for _ in 0..runs {
        let (_, stats, secs) = orient(&mesh, &OrientParams::default(), false);
        times.push(secs);
        rays = stats.rays;
    }
    times.sort_by(f64::total_cmp);
    let median = times[times.len() / 2];
    println!(
        "{} faces: median {:.3} s over {} runs (all {:?}), {} rays, {:.2} M rays/s, {} threads",
        mesh.triangles.len(),
        median,
        runs,
        times.iter().map(|t| format!("{t:.3}")).collect::<Vec<_>>(),
        rays,
        rays as f64 / median / 1e6,
        rayon::current_num_threads()
    );
    Ok(())
}
