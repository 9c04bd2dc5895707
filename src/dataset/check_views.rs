//! Checks a shape's rows of `views/`: the views the parameters ask for, their maps and
//! cameras, and with the shape's mesh, that depth lands on it.
//!
//! Rows alone: one row per view, numbered from 0; every map asked for present and no other,
//! each a PNG of the view's size (RGBA 8-bit, greyscale 16-bit, RGB 8-bit); `K` of the
//! documented form (`fx, fy > 0`, principal point at `(size - 1) / 2`), `R` a rotation.
//! With the mesh: every depth pixel (up to [`DEPTH_PROBES`] of them a view, evenly spread)
//! unprojected with `K` and `[R|t]` lies within half a pixel's footprint (`z / (2 fx)`) of
//! the mesh; the pixel's centre ray meets the mesh exactly at the stored depth, which the
//! 16-bit depth rounds by at most `0.5 / DEPTH_SCALE`, far below that footprint.

use crate::dataset::params::Params;
use crate::dataset::read::ViewRows;
use crate::dataset::report::{Kind, Tally};
use crate::views::encode::{self, Decoded};
use crate::views::{DEPTH_SCALE, ViewParams};
use glam::{DMat3, DVec3};

/// Depth pixels measured against the mesh per view.
pub const DEPTH_PROBES: usize = 2000;

/// The rules of one shape's views; `distance` measures a point's distance to its mesh.
pub(crate) fn rules(
    rows: &ViewRows,
    params: &Params,
    distance: Option<&dyn Fn(DVec3) -> f64>,
    t: &mut Tally,
) {
    let Some(p) = &params.views else {
        return;
    };
    if rows.view.len() != p.count as usize {
        t.add(Kind::View, || {
            format!(
                "{} views, the parameters ask for {}",
                rows.view.len(),
                p.count
            )
        });
    }
    for (r, &v) in rows.view.iter().enumerate() {
        if v as usize != r {
            t.add(Kind::View, || format!("row {r} holds view {v}"));
        }
        if rows.size[r] != [p.size, p.size] {
            t.add(Kind::View, || {
                format!(
                    "view {v}: size {:?}, the parameters ask for {}",
                    rows.size[r], p.size
                )
            });
            continue;
        }
        camera_rules(v, rows.k[r], rows.rt[r], p, t);
        let maps = [
            ("image", &rows.image[r], p.maps.rgb, png::ColorType::Rgba, 8),
            (
                "depth",
                &rows.depth[r],
                p.maps.depth,
                png::ColorType::Grayscale,
                16,
            ),
            (
                "normal",
                &rows.normal[r],
                p.maps.normal,
                png::ColorType::Rgb,
                8,
            ),
        ];
        for (name, bytes, want, color, bits) in maps {
            let img = map_rules(v, name, bytes.as_deref(), want, (color, bits), p.size, t);
            if let (Some(img), "depth", Some(d)) = (img, name, distance) {
                depth_rules(v, &img, rows.k[r], rows.rt[r], d, t);
            }
        }
    }
}

/// `K` and `R`.
fn camera_rules(v: u32, k: [f64; 9], rt: [f64; 12], p: &ViewParams, t: &mut Tally) {
    let c = (p.size as f64 - 1.0) / 2.0;
    let ok = k.iter().chain(&rt).all(|x| x.is_finite())
        && k[0] > 0.0
        && k[4] > 0.0
        && [k[1], k[3], k[6], k[7]] == [0.0; 4]
        && k[8] == 1.0
        && k[2] == c
        && k[5] == c;
    if !ok {
        t.add(Kind::View, || {
            format!("view {v}: K {k:?} is not of the documented form")
        });
    }
    let r = rotation(rt);
    let err = (r * r.transpose() - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .fold(0f64, |a, x| a.max(x.abs()));
    if !(err < 1e-9 && r.determinant() > 0.0) {
        t.add(Kind::View, || {
            format!("view {v}: R in {rt:?} is not a rotation")
        });
    }
}

/// `R` of a row-major `[R|t]`.
fn rotation(rt: [f64; 12]) -> DMat3 {
    DMat3::from_cols_array(&[
        rt[0], rt[4], rt[8], rt[1], rt[5], rt[9], rt[2], rt[6], rt[10],
    ])
}

/// One map: present iff asked for, a PNG of the right kind and size.
fn map_rules(
    v: u32,
    name: &str,
    bytes: Option<&[u8]>,
    want: bool,
    (color, bits): (png::ColorType, u8),
    size: u32,
    t: &mut Tally,
) -> Option<Decoded> {
    let bytes = match (bytes, want) {
        (None, false) => return None,
        (Some(b), true) => b,
        (b, _) => {
            t.add(Kind::View, || {
                format!(
                    "view {v}: {name} is {} but the parameters {} it",
                    if b.is_some() { "stored" } else { "missing" },
                    if want { "ask for" } else { "do not ask for" }
                )
            });
            return None;
        }
    };
    match encode::decode(bytes) {
        Ok(img)
            if img.width == size
                && img.height == size
                && img.color == color
                && img.bit_depth as u8 == bits =>
        {
            Some(img)
        }
        Ok(img) => {
            t.add(Kind::View, || {
                format!(
                    "view {v}: {name} is a {}x{} {:?} {:?} PNG, expected {size}x{size} {color:?} {bits}-bit",
                    img.width, img.height, img.color, img.bit_depth
                )
            });
            None
        }
        Err(e) => {
            t.add(Kind::View, || {
                format!("view {v}: {name} does not decode: {e}")
            });
            None
        }
    }
}

/// Depth pixels unprojected land on the mesh.
fn depth_rules(
    v: u32,
    img: &Decoded,
    k: [f64; 9],
    rt: [f64; 12],
    distance: &dyn Fn(DVec3) -> f64,
    t: &mut Tally,
) {
    let d = img.u16s();
    let r = rotation(rt);
    let tr = DVec3::new(rt[3], rt[7], rt[11]);
    let seen: Vec<usize> = (0..d.len()).filter(|&i| d[i] > 0).collect();
    let step = seen.len().div_ceil(DEPTH_PROBES).max(1);
    for &i in seen.iter().step_by(step) {
        let (u, w) = (
            (i % img.width as usize) as f64,
            (i / img.width as usize) as f64,
        );
        let z = d[i] as f64 / DEPTH_SCALE;
        let cam = DVec3::new((u - k[2]) / k[0] * z, (w - k[5]) / k[4] * z, z);
        let x = r.transpose() * (cam - tr);
        let dist = distance(x);
        let tol = 0.5 * z / k[0];
        if dist.is_nan() || dist > tol {
            t.add(Kind::OffMesh, || {
                format!(
                    "view {v}: depth at pixel ({u}, {w}) unprojects to {x:?}, {dist:.2e} from the \
                     mesh (half a pixel's footprint: {tol:.2e})"
                )
            });
        }
    }
}
