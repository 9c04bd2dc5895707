//! The mesh and preview verbs on a real dataset: files written, sizes, decodable PNGs, report links.

use crate::common;

use common::{fixture, run as bin};
use std::fs;
use std::path::Path;

fn dataset(dir: &Path) -> String {
    common::spot_and(dir, "topology/disk.obj", 6)
        .to_string_lossy()
        .into_owned()
}

fn decode(path: &Path, nonblank: bool) -> (u32, u32) {
    let d = png::Decoder::new(std::io::BufReader::new(fs::File::open(path).unwrap()));
    let mut r = d.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    // Not a blank picture: more than one colour.
    let first = &buf[..3];
    assert!(
        !nonblank || buf.chunks(3).any(|c| c != first),
        "{} is blank",
        path.display()
    );
    (info.width, info.height)
}

#[test]
fn preview_writes_decodable_pngs_of_the_stated_size() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let pics = dir.path().join("pics");
    let o = bin(&[
        "preview",
        &out,
        "--shape",
        "spot_triangulated.obj",
        "-o",
        pics.to_str().unwrap(),
        "--size",
        "96",
    ]);
    assert!(o.status.success(), "{o:?}");
    for f in gen_dataset::inspect::preview::FILES {
        assert_eq!(decode(&pics.join(f), true), (96, 96), "{f}");
    }
    // A missing --shape without --report is a usage error.
    let o = bin(&["preview", &out, "-o", pics.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn report_links_resolve() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let pics = dir.path().join("report");
    let o = bin(&[
        "preview",
        &out,
        "--report",
        "-o",
        pics.to_str().unwrap(),
        "--size",
        "64",
        "--samples",
        "2000",
    ]);
    assert!(o.status.success(), "{o:?}");
    let html = fs::read_to_string(pics.join("index.html")).unwrap();
    let mut links = 0;
    for attr in ["href=\"", "src=\""] {
        for part in html.split(attr).skip(1) {
            let target = &part[..part.find('"').unwrap()];
            let decoded = target.replace("%20", " ");
            let p = pics.join(&decoded);
            assert!(p.is_file(), "link {target} does not resolve");
            // (A flat disk seen edge-on renders blank.)
            assert_eq!(decode(&p, false), (64, 64));
            links += 1;
        }
    }
    assert_eq!(
        links,
        2 * 2 * 6,
        "two shapes, six pictures each, linked and shown"
    );
    for id in ["spot_triangulated.obj", "disk.obj"] {
        assert!(html.contains(id), "{id} is in the report");
    }
    assert!(
        html.contains("Chamfer-L2"),
        "accuracy figures are in the report"
    );
}

#[test]
fn mesh_verb_writes_obj_and_ply_in_both_frames() {
    let dir = tempfile::tempdir().unwrap();
    let out = dataset(dir.path());
    let obj = dir.path().join("spot.obj");
    let o = bin(&[
        "mesh",
        &out,
        "--shape",
        "spot_triangulated.obj",
        "-o",
        obj.to_str().unwrap(),
        "--stats",
    ]);
    assert!(o.status.success(), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stdout).contains("Euler characteristic 2"));
    let cube = gen_dataset::mesh::load::load_path(&obj).unwrap().mesh;
    let (lo, hi) = cube.bounds().unwrap();
    assert!(lo.iter().chain(&hi).all(|c| c.abs() <= 0.5));
    // --original maps back to the source frame: bounds match the source's within a cell.
    let ply = dir.path().join("spot.ply");
    let o = bin(&[
        "mesh",
        &out,
        "--shape",
        "spot_triangulated.obj",
        "-o",
        ply.to_str().unwrap(),
        "--original",
        "--field",
        "sdf",
    ]);
    assert!(o.status.success(), "{o:?}");
    let back = gen_dataset::mesh::load::load_path(&ply).unwrap().mesh;
    let src = gen_dataset::mesh::load::load_path(&fixture("classic/spot_triangulated.obj"))
        .unwrap()
        .mesh;
    let ((a, b), (c, d)) = (back.bounds().unwrap(), src.bounds().unwrap());
    let extent = (0..3).map(|i| d[i] - c[i]).fold(0.0, f64::max);
    let cell = extent / 0.9 / 64.0;
    for i in 0..3 {
        assert!(
            (a[i] - c[i]).abs() < cell && (b[i] - d[i]).abs() < cell,
            "axis {i}"
        );
    }
    let o = bin(&["mesh", &out, "--shape", "nope", "-o", obj.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no shape nope"));
}
