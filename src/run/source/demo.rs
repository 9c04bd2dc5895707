//! The built-in demo set: small real meshes compiled into the binary plus procedural shapes.
//!
//! It covers the cases 3PSDF exists for: a closed shape (spot), open surfaces (a
//! hemisphere, a single-sheet garment, an open cylinder), a genus-1 shape (torus) and two
//! close parallel sheets that only a null layer keeps apart. Credits: `assets/demo/CREDITS.md`.

use crate::mesh::Mesh;
use crate::mesh::load::Format;
use crate::mesh::procedural;
use crate::run::source::{Origin, ShapeJob};

fn sphere() -> Mesh {
    procedural::sphere(0.5, 96, 48)
}

fn torus() -> Mesh {
    procedural::torus(0.35, 0.15, 96, 48)
}

fn open_cylinder() -> Mesh {
    procedural::open_cylinder(0.3, 0.8, 96, 16)
}

/// Two 1×1 squares 0.02 apart: about 4.6 finest cells at depth 8 once fitted (0.9 of
/// the cube), so a null layer separates them.
fn parallel_planes() -> Mesh {
    procedural::parallel_planes(1.0, -0.01, 0.01, 8)
}

/// The demo shape jobs, sorted by id.
pub fn jobs() -> Vec<ShapeJob> {
    let embedded = |name: &'static str, bytes: &'static [u8], category: &str| ShapeJob {
        id: name.to_string(),
        origin: Origin::Embedded {
            name,
            format: Format::Obj,
            bytes,
        },
        dataset: "demo".to_string(),
        category: Some(category.to_string()),
    };
    let proc_ = |name: &'static str, make: fn() -> Mesh, category: &str| ShapeJob {
        id: name.to_string(),
        origin: Origin::Procedural { name, make },
        dataset: "demo".to_string(),
        category: Some(category.to_string()),
    };
    let mut jobs = vec![
        embedded(
            "female_casualsuit01.obj",
            include_bytes!("../../../assets/demo/female_casualsuit01.obj"),
            "garment",
        ),
        embedded(
            "hemisphere.obj",
            include_bytes!("../../../assets/demo/hemisphere.obj"),
            "open",
        ),
        embedded(
            "spot.obj",
            include_bytes!("../../../assets/demo/spot.obj"),
            "closed",
        ),
        proc_("open_cylinder", open_cylinder, "open"),
        proc_("parallel_planes", parallel_planes, "sheets"),
        proc_("sphere", sphere, "closed"),
        proc_("torus", torus, "closed"),
    ];
    jobs.sort_by(|a, b| a.id.cmp(&b.id));
    jobs
}
