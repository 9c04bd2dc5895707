//! `gen_dataset._native`: the gen-dataset library for Python, labelling a mesh held in
//! memory (`gen_dataset.label`) and loading a mesh file as a run reads it
//! (`gen_dataset.load_mesh`). The Python wrapper (`gen_dataset/inmemory.py`) checks and converts
//! the arrays; this module only moves them in and out of
//! [`gen_dataset::run::in_memory`], with the GIL released while it works.

use gen_dataset::mesh::{FaceData, Mesh};
use gen_dataset::run::config::{self, Overrides, PipelineFile};
use gen_dataset::run::in_memory::{self, InMemory};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

/// The row-affecting parameters, as the CLI's flags give them.
struct Options {
    depth: i64,
    orient: String,
    box_: Option<Vec<f64>>,
    margin: f64,
    closest: String,
    scene: bool,
    allow_empty: bool,
    surface_points: Vec<u32>,
    samples: Vec<String>,
    views: ViewOptions,
}

/// `gen_dataset.label`'s view arguments, as the CLI's `--views` / `--view-*` flags.
#[derive(Default, FromPyObject)]
#[pyo3(from_item_all)]
struct ViewOptions {
    count: Option<u32>,
    size: Option<u32>,
    maps: Option<String>,
    elevation: Option<Vec<f64>>,
    azimuth: Option<Vec<f64>>,
    fov: Option<f64>,
    distance: Option<f64>,
    ring: bool,
    supersample: bool,
}

impl ViewOptions {
    /// The views asked for, with the CLI's messages.
    fn params(&self) -> Result<Option<gen_dataset::views::ViewParams>, String> {
        let maps = match &self.maps {
            Some(m) => Some(m.parse::<gen_dataset::views::Maps>()?),
            None => None,
        };
        gen_dataset::views::ViewFlags {
            count: self.count,
            size: self.size,
            maps,
            elevation: self.elevation.clone(),
            azimuth: self.azimuth.clone(),
            fov: self.fov,
            distance: self.distance,
            ring: self.ring,
            supersample: self.supersample,
        }
        .params()
    }
}

impl Options {
    /// The run parameters, checked with the CLI's messages.
    fn params(&self) -> Result<gen_dataset::dataset::params::Params, String> {
        use gen_dataset::field::label::Closest;
        use gen_dataset::orient::OrientMode;
        let depth = u8::try_from(self.depth).map_err(|_| {
            format!(
                "depth {} is outside 1..={}",
                self.depth,
                gen_dataset::field::octree::MAX_DEPTH
            )
        })?;
        let orient = match self.orient.as_str() {
            "visibility" => OrientMode::Visibility,
            "none" => OrientMode::None,
            o => return Err(format!("orient {o:?}: expected \"visibility\" or \"none\"")),
        };
        let closest = match self.closest.as_str() {
            "local" => Closest::Local,
            "global" => Closest::Global,
            c => return Err(format!("closest {c:?}: expected \"local\" or \"global\"")),
        };
        let samples = self
            .samples
            .iter()
            .map(|s| s.parse().map_err(|e| format!("samples {s:?}: {e}")))
            .collect::<Result<Vec<_>, _>>()?;
        let o = Overrides {
            depth: Some(depth),
            orient: Some(orient),
            box_: self.box_.clone(),
            margin: Some(self.margin),
            closest: Some(closest),
            scene: self.scene,
            allow_empty: self.allow_empty,
            surface_points: (!self.surface_points.is_empty()).then(|| self.surface_points.clone()),
            samples,
            views: self.views.params()?,
            ..Overrides::default()
        };
        config::resolve_params(&o, &PipelineFile::default()).map_err(|e| e.to_string())
    }
}

/// What went wrong, before it becomes a Python exception.
enum Failure {
    /// Bad parameters: `ValueError`.
    Params(String),
    /// A mesh the pipeline refuses: `gen_dataset.MeshError`.
    Mesh(String),
    /// A panic (a bug): `RuntimeError`.
    Panic(String),
}

impl Failure {
    fn into_err(self, py: Python<'_>) -> PyErr {
        match self {
            Failure::Params(m) => PyValueError::new_err(m),
            Failure::Mesh(m) => {
                let error = py
                    .import("gen_dataset.errors")
                    .and_then(|e| e.getattr("MeshError"))
                    .and_then(|class| class.call1((m.as_str(),)));
                match error {
                    Ok(e) => PyErr::from_value(e),
                    Err(_) => PyValueError::new_err(m),
                }
            }
            Failure::Panic(m) => PyRuntimeError::new_err(format!(
                "gen-dataset failed unexpectedly (a bug; please report it with the mesh): {m}"
            )),
        }
    }
}

/// Runs `f` on a pool of `threads` threads (the global pool when `None`), turning a panic
/// into a [`Failure::Panic`].
fn run<T: Send>(
    threads: Option<usize>,
    f: impl FnOnce() -> Result<T, Failure> + Send,
) -> Result<T, Failure> {
    let guarded = || match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(Failure::Panic(
            p.downcast_ref::<String>()
                .cloned()
                .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "panic".to_string()),
        )),
    };
    match threads {
        None => guarded(),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .thread_name(|i| format!("gen-dataset-{i}"))
            .build()
            .map_err(|e| Failure::Params(format!("threads {n}: {e}")))?
            .install(guarded),
    }
}

/// Rows of three as one flat vector.
fn flat<T: Copy>(rows: &[[T; 3]]) -> Vec<T> {
    rows.iter().flatten().copied().collect()
}

/// An `(n, 3)` array from rows of three.
fn array3<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    rows: &[[T; 3]],
) -> Bound<'py, numpy::PyArray2<T>> {
    Array2::from_shape_vec((rows.len(), 3), flat(rows))
        .expect("n rows of 3")
        .into_pyarray(py)
}

/// The rows of `(n, 3)` C-contiguous arrays, copied.
fn rows<T: numpy::Element + Copy>(
    a: &PyReadonlyArray2<'_, T>,
    what: &str,
) -> PyResult<Vec<[T; 3]>> {
    let s = a
        .as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what} must be C-contiguous")))?;
    if a.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (n, 3)"
        )));
    }
    Ok(s.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect())
}

/// Labels a mesh in memory; see `gen_dataset.label` for the arguments and the result.
#[pyfunction]
#[pyo3(signature = (vertices, faces, face_normals, depth, orient, box_, margin, closest, scene,
                    allow_empty, surface_points, samples, shape_id, xyz, threads, views))]
#[allow(clippy::too_many_arguments)]
fn label<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    face_normals: Option<PyReadonlyArray2<'py, f32>>,
    depth: i64,
    orient: String,
    box_: Option<Vec<f64>>,
    margin: f64,
    closest: String,
    scene: bool,
    allow_empty: bool,
    surface_points: Vec<u32>,
    samples: Vec<String>,
    shape_id: String,
    xyz: bool,
    threads: Option<usize>,
    views: ViewOptions,
) -> PyResult<Bound<'py, PyDict>> {
    let options = Options {
        depth,
        orient,
        box_,
        margin,
        closest,
        scene,
        allow_empty,
        surface_points,
        samples,
        views,
    };
    let mesh = Mesh {
        positions: rows(&vertices, "vertices")?,
        triangles: rows(&faces, "faces")?,
        faces: FaceData {
            normals: match &face_normals {
                Some(n) => rows(n, "face_normals")?,
                None => Vec::new(),
            },
            ..FaceData::default()
        },
    };
    drop((vertices, faces, face_normals));
    let work = || {
        let params = options.params().map_err(Failure::Params)?;
        let out = in_memory::label(&mesh, &params, &shape_id, "the mesh")
            .map_err(|e| Failure::Mesh(e.to_string()))?;
        let positions = xyz.then(|| out.xyz());
        Ok((out, positions))
    };
    let (out, positions) = py
        .detach(|| run(threads, work))
        .map_err(|f| f.into_err(py))?;
    result(py, out, positions)
}

/// The dict `gen_dataset.label` returns.
fn result<'py>(
    py: Python<'py>,
    out: InMemory,
    xyz: Option<Vec<[f32; 3]>>,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let l = out.labels;
    d.set_item("i", PyArray1::from_vec(py, l.i))?;
    d.set_item("j", PyArray1::from_vec(py, l.j))?;
    d.set_item("k", PyArray1::from_vec(py, l.k))?;
    d.set_item("level", PyArray1::from_vec(py, l.level))?;
    d.set_item("label", PyArray1::from_vec(py, l.label))?;
    d.set_item("sdf", PyArray1::from_vec(py, l.sdf))?;
    d.set_item("surface", PyArray1::from_vec(py, l.surface))?;
    if let Some(p) = xyz {
        d.set_item("xyz", array3(py, &p))?;
    }
    d.set_item("depth", out.depth)?;
    d.set_item("scale", out.transform.scale)?;
    d.set_item(
        "offset",
        PyArray1::from_vec(py, out.transform.offset.to_vec()),
    )?;
    let json = py.import("json")?;
    d.set_item(
        "stats",
        json.call_method1("loads", (out.stats.to_string(),))?,
    )?;
    if !out.surface.is_empty() {
        let sets = PyDict::new(py);
        for s in out.surface {
            let one = PyDict::new(py);
            one.set_item("xyz", array3(py, &s.points))?;
            one.set_item("normal", array3(py, &s.normals))?;
            one.set_item("face", PyArray1::from_vec(py, s.faces))?;
            sets.set_item(s.set, one)?;
        }
        d.set_item("surface_points", sets)?;
    }
    if !out.samples.is_empty() {
        let sets = PyDict::new(py);
        for s in out.samples {
            let one = PyDict::new(py);
            one.set_item("xyz", array3(py, &s.points))?;
            one.set_item("label", PyArray1::from_vec(py, s.label))?;
            one.set_item("sdf", PyArray1::from_vec(py, s.sdf))?;
            one.set_item("udf", PyArray1::from_vec(py, s.udf))?;
            one.set_item("occupancy", s.occupancy.map(|v| PyArray1::from_vec(py, v)))?;
            one.set_item("sigma", s.sigma.map(|v| PyArray1::from_vec(py, v)))?;
            one.set_item("set", &s.set)?;
            sets.set_item(&s.set, one)?;
        }
        d.set_item("samples", sets)?;
    }
    if !out.views.is_empty() {
        d.set_item("views", views_dict(py, &out.views)?)?;
    }
    Ok(d)
}

/// An `(n, ...)` numpy array of `dims` from flat values.
fn array_nd<'py, T: numpy::Element>(
    py: Python<'py>,
    dims: &[usize],
    values: Vec<T>,
) -> PyResult<Bound<'py, PyAny>> {
    let a = numpy::ndarray::ArrayD::from_shape_vec(dims.to_vec(), values)
        .map_err(|e| PyRuntimeError::new_err(format!("views: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

/// Decoded samples of one map of every view (all the same size).
fn decoded(pngs: &[&[u8]]) -> PyResult<Vec<gen_dataset::views::encode::Decoded>> {
    pngs.iter()
        .map(|b| gen_dataset::views::encode::decode(b).map_err(PyRuntimeError::new_err))
        .collect()
}

/// The PNG bytes of map `name` (`image`, `depth` or `normal`) of a view, when it has one.
fn png_of<'a>(v: &'a gen_dataset::views::View, name: &str) -> Option<&'a [u8]> {
    match name {
        "image" => v.image.as_deref(),
        "depth" => v.depth.as_deref(),
        _ => v.normal.as_deref(),
    }
}

/// The `views` entry of the result: cameras, PNG bytes and decoded maps, as
/// `Dataset.views` reads them from a dataset.
fn views_dict<'py>(
    py: Python<'py>,
    views: &[gen_dataset::views::View],
) -> PyResult<Bound<'py, PyDict>> {
    use gen_dataset::views::DEPTH_SCALE;
    use pyo3::types::PyBytes;
    let d = PyDict::new(py);
    let n = views.len();
    let (h, w) = (
        views[0].camera.height as usize,
        views[0].camera.width as usize,
    );
    d.set_item("view", PyArray1::from_vec(py, (0..n as u32).collect()))?;
    let k = views.iter().flat_map(|v| v.camera.k()).collect();
    d.set_item("K", array_nd(py, &[n, 3, 3], k)?)?;
    let rt = views.iter().flat_map(|v| v.camera.rt()).collect();
    d.set_item("Rt", array_nd(py, &[n, 3, 4], rt)?)?;
    for name in ["image", "depth", "normal"] {
        let Some(pngs) = views
            .iter()
            .map(|v| png_of(v, name))
            .collect::<Option<Vec<_>>>()
        else {
            continue;
        };
        let bytes: Vec<_> = pngs.iter().map(|b| PyBytes::new(py, b)).collect();
        d.set_item(format!("{name}_png"), bytes)?;
        let dec = decoded(&pngs)?;
        let arr = match name {
            "image" => array_nd(
                py,
                &[n, h, w, 4],
                dec.into_iter().flat_map(|x| x.data).collect(),
            )?,
            "depth" => {
                let scale = DEPTH_SCALE as f32;
                let z = dec.iter().flat_map(|x| x.u16s()).map(|v| v as f32 / scale);
                array_nd(py, &[n, h, w], z.collect())?
            }
            _ => {
                let mut out = Vec::with_capacity(n * h * w * 3);
                for px in dec.iter().flat_map(|x| x.data.chunks_exact(3)) {
                    let seen = px.iter().any(|&c| c != 0);
                    out.extend(
                        px.iter()
                            .map(|&c| if seen { c as f32 / 127.5 - 1.0 } else { 0.0 }),
                    );
                }
                array_nd(py, &[n, h, w, 3], out)?
            }
        };
        d.set_item(name, arr)?;
    }
    Ok(d)
}

/// Loads a mesh file (or, with `models`, a 3D-FRONT scene) as a run reads it: vertices
/// `(n, 3)` float32, faces `(m, 3)` uint32, and the authored face normals `(m, 3)` float32
/// (None when the source has none).
#[pyfunction]
#[pyo3(signature = (path, models=None))]
#[allow(clippy::type_complexity)]
fn load_mesh<'py>(
    py: Python<'py>,
    path: PathBuf,
    models: Option<PathBuf>,
) -> PyResult<(
    Bound<'py, numpy::PyArray2<f32>>,
    Bound<'py, numpy::PyArray2<u32>>,
    Option<Bound<'py, numpy::PyArray2<f32>>>,
)> {
    let mesh = py
        .detach(|| {
            run(None, || {
                in_memory::load(&path, models.as_deref()).map_err(|e| Failure::Mesh(e.to_string()))
            })
        })
        .map_err(|f| f.into_err(py))?;
    let normals = (!mesh.faces.normals.is_empty()).then(|| array3(py, &mesh.faces.normals));
    Ok((
        array3(py, &mesh.positions),
        array3(py, &mesh.triangles),
        normals,
    ))
}

/// Meshes predicted labels at lattice points `ijk` (n, 3) uint32 on `[0, resolution]^3`;
/// `surface` (m, 3) uint16 restricts the cells to the shape's surface cells. Returns
/// `(vertices, faces)` in cube coordinates.
#[pyfunction]
#[pyo3(signature = (ijk, label, sdf, resolution, field, surface=None))]
#[allow(clippy::type_complexity)]
fn reconstruct<'py>(
    py: Python<'py>,
    ijk: PyReadonlyArray2<'py, u32>,
    label: numpy::PyReadonlyArray1<'py, u8>,
    sdf: Option<numpy::PyReadonlyArray1<'py, f32>>,
    resolution: u32,
    field: String,
    surface: Option<PyReadonlyArray2<'py, u16>>,
) -> PyResult<(
    Bound<'py, numpy::PyArray2<f32>>,
    Bound<'py, numpy::PyArray2<u32>>,
)> {
    use gen_dataset::inspect::predictions::{self, Predictions};
    let field = match field.as_str() {
        "label" => gen_dataset::field::marching::Field::Label,
        "sdf" => gen_dataset::field::marching::Field::Sdf,
        f => {
            return Err(PyValueError::new_err(format!(
                "field {f:?} is not label or sdf"
            )));
        }
    };
    let p = Predictions {
        ijk: rows(&ijk, "ijk")?,
        label: label.as_slice()?.to_vec(),
        sdf: match &sdf {
            Some(s) => Some(s.as_slice()?.to_vec()),
            None => None,
        },
    };
    let surface = match &surface {
        Some(s) => Some(rows(s, "surface")?),
        None => None,
    };
    let mesh = py
        .detach(|| {
            run(None, || {
                predictions::mesh(
                    &p,
                    resolution,
                    field,
                    ("the predictions", surface.as_deref()),
                    std::path::Path::new("<arrays>"),
                )
                .map_err(|e| Failure::Mesh(e.to_string()))
            })
        })
        .map_err(|f| f.into_err(py))?;
    Ok((array3(py, &mesh.positions), array3(py, &mesh.triangles)))
}

/// Scores a mesh (cube coordinates) of shape `shape_id` of the dataset at `root` against
/// its source rebuilt as the run read it; the figures as JSON (`inspect::eval::ShapeEval`).
#[pyfunction]
#[pyo3(signature = (root, shape_id, vertices, faces, samples, tau, sources=None, models=None))]
#[allow(clippy::too_many_arguments)]
fn evaluate<'py>(
    py: Python<'py>,
    root: PathBuf,
    shape_id: String,
    vertices: PyReadonlyArray2<'py, f32>,
    faces: PyReadonlyArray2<'py, u32>,
    samples: usize,
    tau: f64,
    sources: Option<PathBuf>,
    models: Option<PathBuf>,
) -> PyResult<String> {
    use gen_dataset::dataset::lookup;
    use gen_dataset::inspect::eval;
    let mesh = Mesh {
        positions: rows(&vertices, "vertices")?,
        triangles: rows(&faces, "faces")?,
        ..Mesh::default()
    };
    let work = || {
        let fail = |e: String| Failure::Mesh(e);
        let row = lookup::find_shape(&root, &shape_id).map_err(|e| fail(e.to_string()))?;
        let params =
            lookup::params(&root.join(&row.points_shard)).map_err(|e| fail(e.to_string()))?;
        let mut src = gen_dataset::run::rebuild::Sources::for_dataset(&root, sources.clone());
        src.models = models.clone();
        let e = eval::evaluate_mesh(&row, &params, &mesh, (samples, tau), &src)
            .map_err(|e| fail(e.to_string()))?;
        serde_json::to_string(&e).map_err(|e| fail(e.to_string()))
    };
    py.detach(|| run(None, work)).map_err(|f| f.into_err(py))
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(label, m)?)?;
    m.add_function(wrap_pyfunction!(load_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(reconstruct, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
