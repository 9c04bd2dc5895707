//! The mesh verb: marching cubes over one shape's surface cells, written as OBJ or PLY.

use anyhow::Context;
use clap::Args;
use gen_dataset::dataset::lookup;
use gen_dataset::field::marching::Field;
use gen_dataset::inspect::predictions::{self, CellChoice};
use gen_dataset::inspect::reconstruct;
use gen_dataset::mesh::{export, topology};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Flags of the mesh verb.
#[derive(Args, Debug)]
pub struct MeshArgs {
    /// The dataset folder.
    #[arg(value_name = "OUT")]
    pub out: PathBuf,
    /// The shape to mesh (its shape_id).
    #[arg(long, value_name = "ID")]
    pub shape: String,
    /// Output file, .obj or .ply (binary) [default: SHAPE.obj, `/` replaced by `_`].
    #[arg(long, short, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Vertex placement on a cube edge: midpoints from the labels (what a classifier
    /// gives), or the zero of the interpolated signed distances.
    #[arg(long, value_enum, default_value_t = Field::Label)]
    pub field: Field,
    /// Write the mesh in the source's coordinates (scale/offset of the shapes table)
    /// instead of the normalised cube.
    #[arg(long)]
    pub original: bool,
    /// Also print the mesh's topology (components, boundary loops, Euler characteristic).
    #[arg(long)]
    pub stats: bool,
    /// Mesh predicted labels instead of the dataset's: a Parquet file of `i, j, k, label`
    /// (or `logits`, three per row; optional `sdf`) on the shape's lattice. Every cell whose
    /// eight corners are given, signed and mixed is meshed; a null corner makes none.
    #[arg(long, value_name = "FILE")]
    pub predictions: Option<PathBuf>,
    /// With --predictions: their lattice is [0, N]^3 (a dense grid of any resolution)
    /// [default: the shape's, 2^depth].
    #[arg(long, value_name = "N", requires = "predictions", value_parser = clap::value_parser!(u32).range(1..=65535))]
    pub resolution: Option<u32>,
    /// With --predictions: mesh every cell whose eight corners are predicted, signed and
    /// mixed (`signed`, the 3PSDF rule), or only the shape's own surface cells (`surface`,
    /// those `mesh` uses for the dataset's labels).
    #[arg(long, value_enum, default_value_t = CellChoice::Signed)]
    pub cells: CellChoice,
    #[command(flatten)]
    pub sources: crate::eval::SourceArgs,
}

/// A file name for a shape id.
pub fn safe_name(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Runs the mesh verb.
pub fn run(a: MeshArgs) -> anyhow::Result<ExitCode> {
    let t0 = Instant::now();
    let row = lookup::find_shape(&a.out, &a.shape)?;
    let (built, read_seconds, mesh_seconds) = match &a.predictions {
        None => {
            let sources = a.sources.sources().with_dataset(&a.out);
            let rec = reconstruct::reconstruct_with(&a.out, &row, a.field, &sources)?;
            (rec.mesh, rec.read_seconds, rec.mesh_seconds)
        }
        Some(p) => {
            let t = Instant::now();
            let m = predictions::mesh_file((&a.out, &row), p, a.resolution, a.field, a.cells)?;
            (m, 0.0, t.elapsed().as_secs_f64())
        }
    };
    let mesh = if a.original {
        reconstruct::to_source_frame(&built, &row)
    } else {
        built
    };
    let path = a
        .output
        .unwrap_or_else(|| PathBuf::from(format!("{}.obj", safe_name(&a.shape))));
    let comment = format!(
        "gen-dataset mesh of shape {} (depth {}, field {:?}, {} frame)",
        row.shape_id,
        row.depth,
        a.field,
        if a.original { "source" } else { "cube" }
    );
    let t1 = Instant::now();
    export::write_mesh(&path, &mesh, &comment).with_context(|| "writing the mesh")?;
    let write_seconds = t1.elapsed().as_secs_f64();
    outln!(
        "{}: {} vertices, {} faces",
        path.display(),
        mesh.positions.len(),
        mesh.triangles.len()
    );
    if a.stats {
        let t = topology::topology(&mesh);
        outln!(
            "topology: {} components, {} boundary loops, {} non-manifold edges, {} misoriented edges, Euler characteristic {}",
            t.components,
            t.boundary_loops,
            t.nonmanifold_edges,
            t.misoriented_edges,
            t.euler
        );
    }
    outln!(
        "seconds: read {:.3}, marching cubes {:.3}, write {:.3}, total {:.3}",
        read_seconds,
        mesh_seconds,
        write_seconds,
        t0.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
