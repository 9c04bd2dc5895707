//! Stanford PLY reading with ply-rs-bw: ASCII and binary, `x`/`y`/`z` of any numeric type,
//! faces from `vertex_indices` or `vertex_index` lists of any integer type, fan-triangulated.
//!
//! Elements are read into small purpose-built structs (not ply-rs-bw's map-per-element
//! `DefaultElement`), and elements other than `vertex` and `face` are read and discarded.

use std::path::Path;

use ply_rs_bw::parser::{Parser, Reader};
use ply_rs_bw::ply::{ElementDef, Property, PropertyAccess, PropertyAccessResult, PropertyType};

use super::quote::quote;
use super::{LoadError, Loaded, index_base};
use crate::mesh::{Mesh, corner_normal_sum};

/// Names accepted for the face index list, in order of preference.
const FACE_LISTS: [&str; 2] = ["vertex_indices", "vertex_index"];

/// One vertex: its position and, when the file has `nx ny nz`, its normal.
#[derive(Default)]
struct Vertex {
    position: [f64; 3],
    normal: [f64; 3],
    /// Which of `nx`, `ny`, `nz` were set (bits 0, 1, 2).
    normal_set: u8,
}

impl PropertyAccess for Vertex {
    fn new() -> Self {
        Vertex::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        let (axis, normal) = match name {
            "x" => (0, false),
            "y" => (1, false),
            "z" => (2, false),
            "nx" => (0, true),
            "ny" => (1, true),
            "nz" => (2, true),
            _ => return PropertyAccessResult::Ignored,
        };
        let v = match property {
            Property::Char(v) => f64::from(v),
            Property::UChar(v) => f64::from(v),
            Property::Short(v) => f64::from(v),
            Property::UShort(v) => f64::from(v),
            Property::Int(v) => f64::from(v),
            Property::UInt(v) => f64::from(v),
            Property::Float(v) => f64::from(v),
            Property::Double(v) => v,
            _ => return PropertyAccessResult::Ignored,
        };
        if normal {
            self.normal[axis] = v;
            self.normal_set |= 1 << axis;
        } else {
            self.position[axis] = v;
        }
        PropertyAccessResult::Set
    }
}

/// One face: its vertex indices as written (any integer list type).
#[derive(Default)]
struct Face {
    indices: Vec<i64>,
    /// The index list had a floating-point element type.
    float_list: bool,
}

impl PropertyAccess for Face {
    fn new() -> Self {
        Face::default()
    }

    fn set_property(&mut self, name: &str, property: Property) -> PropertyAccessResult {
        if !FACE_LISTS.contains(&name) {
            return PropertyAccessResult::Ignored;
        }
        self.indices = match property {
            Property::ListChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUChar(v) => v.into_iter().map(i64::from).collect(),
            Property::ListShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUShort(v) => v.into_iter().map(i64::from).collect(),
            Property::ListInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListUInt(v) => v.into_iter().map(i64::from).collect(),
            Property::ListFloat(_) | Property::ListDouble(_) => {
                self.float_list = true;
                Vec::new()
            }
            _ => return PropertyAccessResult::Ignored,
        };
        PropertyAccessResult::Set
    }
}

/// Any other element: read and dropped.
struct Skip;

impl PropertyAccess for Skip {
    fn new() -> Self {
        Skip
    }
}

/// Reads a PLY from `bytes`.
pub(super) fn load(bytes: &[u8], name: &Path) -> Result<Loaded, LoadError> {
    // ply-rs-bw's messages span several lines ("...\n\tError: ..."): one line per failure row.
    let bad = |m: String| LoadError::invalid(name, one_line(&m));
    let mut reader = Reader::new(bytes);
    let header = Parser::<Skip>::new()
        .read_header(&mut reader)
        .map_err(|e| bad(format!("invalid PLY header: {e}")))?;

    let vertex_def = header
        .elements
        .get("vertex")
        .ok_or_else(|| bad("the PLY header declares no 'vertex' element".to_string()))?;
    for axis in ["x", "y", "z"] {
        match vertex_def.properties.get(axis).map(|p| &p.data_type) {
            Some(PropertyType::Scalar(_)) => {}
            Some(PropertyType::List(..)) => {
                return Err(bad(format!(
                    "vertex property '{axis}' is a list, expected a number"
                )));
            }
            None => return Err(bad(format!("the vertex element has no '{axis}' property"))),
        }
    }
    let face_list = match header.elements.get("face") {
        Some(def) => Some(face_list_name(def).ok_or_else(|| {
            bad("the face element has no 'vertex_indices' or 'vertex_index' list".to_string())
        })?),
        None => None,
    };

    let mut vertices: Vec<Vertex> = Vec::new();
    let mut faces: Vec<Face> = Vec::new();
    for (element, def) in &header.elements {
        let read_error = |e: ply_rs_bw::parser::ParseError| {
            bad(format!(
                "cannot read element '{}' ({} declared in the header): {e}",
                quote(element),
                def.count
            ))
        };
        match element.as_str() {
            "vertex" => {
                vertices = Parser::<Vertex>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_error)?;
            }
            "face" => {
                faces = Parser::<Face>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_error)?;
            }
            _ => {
                Parser::<Skip>::new()
                    .read_payload_for_element(&mut reader, def, &header)
                    .map_err(read_error)?;
            }
        }
    }

    let n = vertices.len();
    let mut mesh = Mesh {
        positions: vertices
            .iter()
            .map(|v| v.position.map(|c| c as f32))
            .collect(),
        triangles: Vec::new(),
        ..Default::default()
    };
    index_base(n, name)?;
    let mut short = 0usize;
    for (f, face) in faces.iter().enumerate() {
        if face.float_list {
            return Err(bad(format!(
                "face {}: the '{}' list has a floating-point type, expected integers",
                f + 1,
                quote(face_list.unwrap_or("vertex_indices"))
            )));
        }
        let mut idx = Vec::with_capacity(face.indices.len());
        for &i in &face.indices {
            match u32::try_from(i) {
                Ok(u) if (u as usize) < n => idx.push(u),
                _ => {
                    return Err(LoadError::FaceIndex {
                        path: name.to_path_buf(),
                        face: f + 1,
                        line: None,
                        vertex: i,
                        vertex_count: n,
                    });
                }
            }
        }
        if idx.len() < 3 {
            short += 1;
            continue;
        }
        for k in 1..idx.len() - 1 {
            mesh.triangles.push([idx[0], idx[k], idx[k + 1]]);
        }
    }
    if vertices.iter().any(|v| v.normal_set == 7) {
        let normal = |i: u32| {
            let v = &vertices[i as usize];
            (v.normal_set == 7).then(|| v.normal.map(|c| c as f32))
        };
        mesh.faces.normals = mesh
            .triangles
            .iter()
            .map(|t| corner_normal_sum(t.map(normal)))
            .collect();
    }
    let mut warnings = Vec::new();
    if short > 0 {
        warnings.push(format!(
            "{}: {short} faces with fewer than three vertices ignored",
            name.display()
        ));
    }
    if mesh.triangles.is_empty() {
        return Err(LoadError::NoTriangles {
            path: name.to_path_buf(),
            detail: format!("{n} vertices and {} faces", faces.len()),
        });
    }
    Ok(Loaded {
        mesh,
        files: Vec::new(),
        warnings,
    })
}

/// The face element's index list property, if it has one.
fn face_list_name(def: &ElementDef) -> Option<&'static str> {
    FACE_LISTS.into_iter().find(|n| {
        matches!(
            def.properties.get(*n).map(|p| &p.data_type),
            Some(PropertyType::List(..))
        )
    })
}

/// `m` with its line breaks and tabs folded into `; ` separators.
fn one_line(m: &str) -> String {
    m.lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join("; ")
}
