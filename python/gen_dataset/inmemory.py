"""Labels a mesh in memory with the generator's own Rust code (the optional native module
``gen_dataset._native``): the rows a ``gen-dataset`` run writes for the same mesh, as numpy
arrays, without Parquet in between::

    import gen_dataset as gd
    out = gd.label(vertices, faces, depth=8)          # or gd.label(trimesh_mesh, 8)
    out["xyz"], out["label"], out["sdf"]              # (n, 3) float32, (n,) uint8, (n,) float32

The reader needs none of this; ``label`` raises an ImportError saying how to build the
module when it is missing.
"""

import numbers

import numpy as np

from .errors import MeshError

_BUILD_HINT = (
    "gen_dataset.label needs the native module gen_dataset._native, which this install "
    "does not have. Build it with a Rust toolchain (https://rustup.rs, Rust 1.95 or later): "
    "`pip install ./python` from the gen-dataset repository builds it when `cargo` is on "
    "PATH (the reader works without it)."
)

#: The dtypes ``label`` takes for vertices and faces.
VERTEX_DTYPES = (np.float32, np.float64)
FACE_DTYPES = (np.int32, np.int64, np.uint32, np.uint64)


def native():
    """The native module, imported on first use; an ImportError saying how to build it
    when it is missing."""
    try:
        from . import _native
    except ImportError as e:
        raise ImportError(_BUILD_HINT) from e
    return _native


def has_native():
    """Whether ``gen_dataset.label`` can run here (the native module is installed)."""
    try:
        native()
    except ImportError:
        return False
    return True


def _mesh_arrays(mesh):
    """(vertices, faces) of a trimesh-like (``.vertices``, ``.faces``) or Open3D-like
    (``.vertices``, ``.triangles``) object."""
    if not hasattr(mesh, "vertices"):
        raise MeshError(
            f"label: expected vertices and faces arrays, or a mesh object with .vertices and "
            f".faces (trimesh) or .triangles (Open3D); got {type(mesh).__name__}"
        )
    for name in ("faces", "triangles"):
        faces = getattr(mesh, name, None)
        if faces is not None:
            return np.asarray(mesh.vertices), np.asarray(faces)
    raise MeshError(
        f"label: the {type(mesh).__name__} object has .vertices but neither .faces "
        "(trimesh) nor .triangles (Open3D)"
    )


def _check(array, name, dtypes, rows=None):
    """``array`` as a C-contiguous (n, 3) array of a dtype in ``dtypes``, or a MeshError."""
    a = np.asarray(array)
    if a.dtype.kind not in "fiu" or not any(a.dtype == d for d in dtypes):
        kinds = ", ".join(np.dtype(d).name for d in dtypes)
        raise MeshError(f"{name}: dtype {a.dtype} is not one of {kinds}")
    if a.ndim != 2 or a.shape[1] != 3:
        raise MeshError(f"{name}: shape {a.shape} is not (n, 3)")
    if rows is not None and a.shape[0] != rows:
        raise MeshError(f"{name}: {a.shape[0]} rows for {rows} faces (one normal per face)")
    return a


def _faces(faces, n_vertices):
    """Faces as C-contiguous uint32; negative indices and indices past uint32 are a
    MeshError here, any other index out of range is reported by the pipeline with the CLI's
    message."""
    f = _check(faces, "faces", FACE_DTYPES)
    if f.size:
        lo = int(f.min())
        if lo < 0:
            face = int(np.nonzero((f < 0).any(axis=1))[0][0])
            raise MeshError(
                f"faces: face {face} refers to vertex {lo} (negative; indices count from 0)"
            )
        hi = int(f.max())
        if hi >= 2**32:
            face = int(np.nonzero((f >= 2**32).any(axis=1))[0][0])
            raise MeshError(
                f"faces: face {face} refers to vertex {hi} but there are {n_vertices} vertices"
            )
    return np.ascontiguousarray(f, dtype=np.uint32)


def _sizes(surface_points):
    if surface_points is None:
        return []
    if isinstance(surface_points, numbers.Integral):
        surface_points = [surface_points]
    out = []
    for n in surface_points:
        if not isinstance(n, numbers.Integral) or not 1 <= int(n) <= 2**32 - 1:
            raise ValueError(f"surface_points: {n!r} is not a point count >= 1")
        out.append(int(n))
    return out


def _sets(samples):
    if samples is None:
        return []
    if isinstance(samples, str):
        samples = [samples]
    return [str(s) for s in samples]


def _count(name, n, low):
    if n is None:
        return None
    if not isinstance(n, numbers.Integral) or isinstance(n, bool) or not low <= n <= 2**32 - 1:
        raise ValueError(f"{name} {n!r} is not an integer >= {low}")
    return int(n)


def _range(name, r):
    """A LO,HI range (or one value) as the CLI's --view-* flags take it."""
    if r is None:
        return None
    if isinstance(r, numbers.Real):
        return [float(r)]
    values = [float(x) for x in np.asarray(r, dtype=np.float64).reshape(-1)]
    if len(values) not in (1, 2):
        raise ValueError(f"{name} {r!r}: give LO, HI (or one value)")
    return values


def _views(views, size, maps, elevation, azimuth, fov, distance, ring, supersample):
    """The view options as the native module takes them (the CLI's --view-* flags)."""
    if maps is not None and not isinstance(maps, str):
        maps = ",".join(str(m) for m in maps)
    return {
        "count": _count("views", views, 0),
        "size": _count("view_size", size, 1),
        "maps": maps,
        "elevation": _range("view_elevation", elevation),
        "azimuth": _range("view_azimuth", azimuth),
        "fov": None if fov is None else float(fov),
        "distance": None if distance is None else float(distance),
        "ring": bool(ring),
        "supersample": bool(supersample),
    }


def _box(box):
    if box is None:
        return None
    if isinstance(box, numbers.Real):
        return [float(box)]
    values = [float(x) for x in np.asarray(box, dtype=np.float64).reshape(-1)]
    return values


def label(
    vertices,
    faces=None,
    depth=8,
    *,
    orient="visibility",
    box=None,
    margin=0.05,
    closest="local",
    xyz=True,
    threads=None,
    scene=False,
    allow_empty=False,
    surface_points=None,
    samples=None,
    shape_id="mesh",
    face_normals=None,
    views=None,
    view_size=None,
    view_maps=None,
    view_elevation=None,
    view_azimuth=None,
    view_fov=None,
    view_distance=None,
    view_ring=False,
    view_supersample=False,
):
    """Labels a mesh as ``gen-dataset`` does (clean, orient, normalise into the cube, octree,
    label) and returns the rows a run writes for it, in the same order.

    ``vertices`` is an (n, 3) float32 or float64 array (float64 is rounded to float32, as the
    loaders read files) and ``faces`` an (m, 3) int32 / int64 / uint32 array of indices; or
    pass one object with ``.vertices`` and ``.faces`` (trimesh) or ``.triangles`` (Open3D),
    optionally followed by the depth (``label(mesh, 7)``). The parameters are the CLI's:
    ``depth`` (``--depth``), ``orient`` ("visibility" or "none"), ``box`` (one half-size or
    six numbers, ``--box``; it overrides ``margin``), ``margin`` (``--margin``), ``closest``
    ("local" or "global"), ``scene`` (``--scene``: the mesh is a room seen from inside;
    3D-FRONT shapes are scenes in a run), ``allow_empty``, ``surface_points`` (a size or
    sizes, ``--surface-points``) and ``samples`` (set names, ``--samples``). ``shape_id``
    seeds the surface clouds and sample sets as a run's shape id does (pass the run's id for
    its points, another per epoch for fresh ones). ``face_normals`` (m, 3) are the
    authored normals of the faces (a file's ``vn``), which orientation weighs as a run does;
    trimesh's ``face_normals`` are computed from the winding, so do not pass those.
    ``threads`` bounds the call's own thread pool (the global one, all cores, when None);
    the GIL is released while it works.

    ``views=N`` also renders the shape's views as ``--views N`` does, from the same
    normalised mesh (cameras seeded from ``shape_id``; arrays carry no materials, so the
    neutral one): ``view_size`` (``--view-size``, 224), ``view_maps`` ("rgb,depth,normal"
    or a list, ``--view-maps``, default rgb and depth), ``view_elevation`` and
    ``view_azimuth`` (LO, HI degrees or one value), ``view_fov``, ``view_distance``,
    ``view_ring`` and ``view_supersample``, each the flag of the same name with its
    default; as on the command line, a ``view_*`` option without ``views`` means 24 views.

    Returns a dict of numpy arrays: ``i, j, k`` (uint16), ``level``, ``label`` (0 inside,
    1 outside, 2 null), ``surface`` (uint8), ``sdf`` (float32, NaN for null) and, with
    ``xyz``, ``xyz`` (n, 3) float32 computed from the lattice exactly as ``--xyz`` writes it;
    ``depth``, ``scale`` and ``offset`` (the source-to-cube map ``scale * p + offset``);
    ``stats`` (the shapes table's counters: ``counts``, ``surface_cells``, ``empty_leaves``,
    ``vertices_outside_box``, ``clean``, ``orient``, ``seconds`` per stage, ``warnings``);
    and, when asked for, ``surface_points`` ({size: {xyz, normal, face}}), ``samples``
    ({set name: {xyz, label, sdf, udf, occupancy, sigma, set}}), as ``Dataset.surface`` and
    ``Dataset.samples`` read them, and ``views``: ``view`` (n,), ``K`` (n, 3, 3) and ``Rt``
    (n, 3, 4) float64 (OpenCV, world-to-camera, in the cube frame of the rows), and for each
    map asked for ``image`` (n, H, W, 4) uint8, ``depth`` (n, H, W) float32, ``normal``
    (n, H, W, 3) float32, decoded as ``Dataset.views`` decodes them (no Pillow needed), plus
    the PNG bytes a run stores (``image_png``, ``depth_png``, ``normal_png``: lists).

    A mesh the pipeline refuses (wrong shapes or dtypes, indices out of range, NaN vertices,
    no triangles, ...) raises :class:`gen_dataset.MeshError` (a ValueError) with the CLI's
    message; bad parameters raise ValueError.
    """
    if faces is None or (
        isinstance(faces, numbers.Integral) and hasattr(vertices, "vertices")
    ):
        if faces is not None:
            depth = faces
        vertices, faces = _mesh_arrays(vertices)
    if not isinstance(depth, numbers.Integral) or isinstance(depth, bool):
        raise ValueError(f"depth {depth!r} is not an integer")
    if threads is not None and (not isinstance(threads, numbers.Integral) or threads < 1):
        raise ValueError(f"threads {threads!r} must be None or an integer >= 1")
    v = np.ascontiguousarray(_check(vertices, "vertices", VERTEX_DTYPES), dtype=np.float32)
    f = _faces(faces, v.shape[0])
    n = None
    if face_normals is not None:
        n = _check(face_normals, "face_normals", VERTEX_DTYPES, rows=f.shape[0])
        n = np.ascontiguousarray(n, dtype=np.float32)
    return native().label(
        v,
        f,
        n,
        int(depth),
        str(orient),
        _box(box),
        float(margin),
        str(closest),
        bool(scene),
        bool(allow_empty),
        _sizes(surface_points),
        _sets(samples),
        str(shape_id),
        bool(xyz),
        None if threads is None else int(threads),
        _views(views, view_size, view_maps, view_elevation, view_azimuth, view_fov,
               view_distance, view_ring, view_supersample),
    )


def load_mesh(path, models=None):
    """Loads a mesh file as a ``gen-dataset`` run reads it (OBJ, glTF/GLB, PLY), or, with
    ``models`` (the 3D-FUTURE model folder), a 3D-FRONT scene JSON assembled as one mesh as
    ``--source 3d-front`` does. Returns ``(vertices, faces, face_normals)``: (n, 3) float32,
    (m, 3) uint32 and the authored face normals (m, 3) float32, or None when the source
    has none; ``label(*load_mesh(p)[:2], face_normals=...)`` gives a run's rows for ``p``."""
    return native().load_mesh(str(path), None if models is None else str(models))
