//! Times the stages before labelling on one mesh, in process, for docs/PERFORMANCE.md:
//! `cargo run --release --example stage_bench -- MESH [RUNS] [DEPTH] [OCTREES]`. Prints the
//! median (and every run) of load, clean, normalise (with the pseudo-normals, as the
//! pipeline's `normalise` stage), and the octree build, and the OBJ load rate; with the CPU
//! seconds of each (user + system, all threads), which a loaded machine disturbs less than
//! wall time.
//! `OCTREES` (default 1) builds the octree that many times a run, each timed, for an A/B of
//! the octree alone on a mesh that takes long to load.
//! `LABELS` (default 0) labels the last octree of each run that many times (`label_planes`,
//! rules v1, the threads of the global pool: `RAYON_NUM_THREADS`), each timed, for an A/B
//! of the labelling alone.

use gen_dataset::field::{label, octree};
use gen_dataset::geometry::pseudonormal::PseudoNormals;
use gen_dataset::mesh::{clean, load, normalise};
use std::time::Instant;

/// CPU seconds (user + system, all threads) of this process so far, from /proc/self/stat.
fn cpu() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = after.split_whitespace().collect();
    // Fields 14 and 15 of the file (utime, stime; the first after ')' is field 3), in clock
    // ticks of 1/100 s.
    let tick = |i: usize| f.get(i).and_then(|x| x.parse::<f64>().ok()).unwrap_or(0.0);
    (tick(11) + tick(12)) / 100.0
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Argument `i` (`name`, default `default`): a count of at least 1.
fn count(args: &[String], i: usize, name: &str, default: usize) -> anyhow::Result<usize> {
    let n = args.get(i).map_or(Ok(default), |s| s.parse());
    match n {
        Ok(n) if n >= 1 => Ok(n),
        Ok(_) => anyhow::bail!("{name} must be at least 1"),
        Err(e) => anyhow::bail!("{name} {:?}: {e}", args[i]),
    }
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(
        args.len() >= 2,
        "usage: stage_bench MESH [RUNS] [DEPTH] [OCTREES] [LABELS]"
    );
    let path = std::path::Path::new(&args[1]);
    let runs: usize = count(&args, 2, "RUNS", 3)?;
    let depth: u8 = args
        .get(3)
        .map_or(Ok(9), |s| s.parse())
        .map_err(|e| anyhow::anyhow!("DEPTH {:?}: {e}", args[3]))?;
    let octrees: usize = count(&args, 4, "OCTREES", 1)?;
    let labels: usize = match args.get(5) {
        Some(_) => count(&args, 5, "LABELS", 1)?,
        None => 0,
    };
    let bytes = std::fs::metadata(path)?.len() as f64;
    let names = ["load", "clean", "normalise", "octree", "label"];
    let mut times = vec![Vec::new(); names.len()];
    let mut cpus = vec![Vec::new(); names.len()];
    let mut faces = 0;
    for _ in 0..runs {
        let (t, c) = (Instant::now(), cpu());
        let mesh = load::load_path(path)?.mesh;
        times[0].push(t.elapsed().as_secs_f64());
        cpus[0].push(cpu() - c);
        let (t, c) = (Instant::now(), cpu());
        let (mesh, _) = clean::clean(&mesh)?;
        times[1].push(t.elapsed().as_secs_f64());
        cpus[1].push(cpu() - c);
        faces = mesh.triangles.len();
        // The closed parts the labeller's ties read, as `--orient none` finds them (untimed).
        let none = gen_dataset::orient::OrientParams {
            mode: gen_dataset::orient::OrientMode::None,
            ..Default::default()
        };
        let (mesh, solids, _, _) = gen_dataset::orient::orient_with_solids(mesh, &none, false);
        let (t, c) = (Instant::now(), cpu());
        let norm = normalise::normalise(&mesh, &normalise::Normalisation::default())?;
        let normals = PseudoNormals::compute(&norm.positions, &norm.triangles);
        times[2].push(t.elapsed().as_secs_f64());
        cpus[2].push(cpu() - c);
        let mut tree = None;
        for _ in 0..octrees {
            let (t, c) = (Instant::now(), cpu());
            tree = Some(octree::build(&norm.positions, &norm.triangles, depth)?);
            times[3].push(t.elapsed().as_secs_f64());
            cpus[3].push(cpu() - c);
        }
        let tree = tree.expect("OCTREES is at least 1");
        let surface = label::Surface {
            positions: &norm.positions,
            triangles: &norm.triangles,
            normals: &normals,
            bvh: None,
            solids: Some(&solids),
        };
        for _ in 0..labels {
            let (t, c) = (Instant::now(), cpu());
            let planes = label::label_planes(&tree, &surface, label::Closest::Local);
            times[4].push(t.elapsed().as_secs_f64());
            cpus[4].push(cpu() - c);
            std::hint::black_box(planes);
        }
    }
    println!(
        "{} ({faces} faces after clean, {:.1} MB), {runs} runs:",
        path.display(),
        bytes / 1e6
    );
    for ((name, t), c) in names.iter().zip(&times).zip(&cpus) {
        if t.is_empty() {
            continue;
        }
        let all: Vec<String> = t.iter().map(|x| format!("{x:.3}")).collect();
        println!(
            "  {name:<9} median {:.3} s wall ({}), {:.2} s CPU",
            median(t.clone()),
            all.join(", "),
            median(c.clone())
        );
    }
    println!(
        "  load rate {:.0} MB/s",
        bytes / 1e6 / median(times[0].clone())
    );
    Ok(())
}
