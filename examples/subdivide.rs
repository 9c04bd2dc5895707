//! Writes a midpoint-subdivided copy of a mesh as OBJ, for benchmarks:
//! `cargo run --release --example subdivide -- IN.obj LEVELS OUT.obj`.

use std::io::Write;

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    anyhow::ensure!(args.len() == 4, "usage: subdivide IN LEVELS OUT.obj");
    let mesh = gen_dataset::mesh::load::load_path(std::path::Path::new(&args[1]))?.mesh;
    let sub = gen_dataset::mesh::procedural::subdivide(&mesh, args[2].parse()?);
    let mut f = std::io::BufWriter::new(std::fs::File::create(&args[3])?);
    for p in &sub.positions {
        writeln!(f, "v {} {} {}", p[0], p[1], p[2])?;
    }
    for t in &sub.triangles {
        writeln!(f, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1)?;
    }
    eprintln!("{} faces written to {}", sub.triangles.len(), args[3]);
    Ok(())
}
