//! An HTML page listing every shape of a preview run with its numbers and thumbnails.

use crate::inspect::eval::Metrics;
use crate::mesh::topology::Topology;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One shape of the report.
#[derive(Clone, Debug)]
pub struct ReportEntry {
    /// Shape id.
    pub shape_id: String,
    /// Its source.
    pub source: String,
    /// Octree depth.
    pub depth: u8,
    /// Rows, and inside / outside / null counts.
    pub points: u64,
    /// Inside, outside, null.
    pub counts: [u64; 3],
    /// Surface cells.
    pub surface_cells: u64,
    /// Topology of the mesh from the labels.
    pub topology: Option<Topology>,
    /// Accuracy against the input, or why it is missing.
    pub metrics: Result<Metrics, String>,
    /// Pictures, relative to the report's folder.
    pub images: Vec<String>,
    /// A few of the shape's rendered views (`views/`), relative to the report's folder
    /// (none without `--views`), or why they could not be read.
    pub views: Result<Vec<String>, String>,
}

/// Escapes text for HTML.
pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Escapes a relative path for an `href`/`src` attribute (percent-encoding what is not
/// a plain path character).
pub fn url_path(s: &str) -> String {
    let mut out = String::new();
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || b"-_./".contains(&b) {
            out.push(b as char);
        } else {
            let _ = write!(out, "%{b:02X}");
        }
    }
    out
}

/// Writes `dir/index.html` for `entries`; returns its path.
pub fn write_report(
    dir: &Path,
    dataset: &str,
    entries: &[ReportEntry],
) -> std::io::Result<PathBuf> {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>gen-dataset preview: {}</title>\n\
         <style>body{{font-family:sans-serif;margin:1em}}table{{border-collapse:collapse}}\
         td,th{{border:1px solid #ccc;padding:4px;vertical-align:top;font-size:13px}}\
         img{{width:128px;height:128px;image-rendering:pixelated}}\
         img.view{{background:#fff;border:1px solid #eee}}</style></head><body>\n\
         <h1>{}</h1>\n<p>Slices: inside <b style=\"color:#285ac8\">blue</b>, outside \
         <b style=\"color:#c8a040\">yellow</b>, null grey, no sample light grey; surface cells darker. \
         Renders of the mesh from the labels: front faces blue, back faces orange. Distances in \
         cube units (the cube [-0.5, 0.5]^3).</p>\n<table>\n<tr><th>shape</th><th>numbers</th><th>pictures</th></tr>\n",
        escape(dataset),
        escape(dataset)
    );
    for e in entries {
        let _ = write!(
            h,
            "<tr><td><b>{}</b><br>{}<br>depth {}</td><td>points {}<br>inside {} / outside {} / null {}<br>surface cells {}",
            escape(&e.shape_id),
            escape(&e.source),
            e.depth,
            e.points,
            e.counts[0],
            e.counts[1],
            e.counts[2],
            e.surface_cells
        );
        if let Some(t) = &e.topology {
            let _ = write!(
                h,
                "<br>mesh: {} faces, {} components, {} boundary loops, Euler {}",
                t.faces, t.components, t.boundary_loops, t.euler
            );
        }
        match &e.metrics {
            Ok(m) => {
                let _ = write!(
                    h,
                    "<br>Chamfer-L2 {:.3e}<br>F@{:.4} {:.4}<br>normal consistency {:.4}",
                    m.chamfer_l2, m.tau, m.fscore, m.normal_consistency
                );
            }
            Err(why) => {
                let _ = write!(h, "<br>no accuracy: {}", escape(why));
            }
        }
        h.push_str("</td><td>");
        for img in &e.images {
            let u = url_path(img);
            let _ = write!(
                h,
                "<a href=\"{u}\"><img src=\"{u}\" alt=\"{}\"></a> ",
                escape(img)
            );
        }
        match &e.views {
            Ok(views) if !views.is_empty() => {
                h.push_str("<br>rendered views (views/): ");
                for img in views {
                    let u = url_path(img);
                    let _ = write!(
                        h,
                        "<a href=\"{u}\"><img class=\"view\" src=\"{u}\" alt=\"{}\"></a> ",
                        escape(img)
                    );
                }
            }
            Ok(_) => {}
            Err(why) => {
                let _ = write!(h, "<br>no views: {}", escape(why));
            }
        }
        h.push_str("</td></tr>\n");
    }
    h.push_str("</table>\n</body></html>\n");
    let path = dir.join("index.html");
    std::fs::write(&path, h)?;
    Ok(path)
}
