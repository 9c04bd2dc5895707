"""gen_dataset.label: a mesh labelled in memory by the native module gives exactly the rows of
a gen-dataset run of the same file; numpy arrays of every supported dtype, trimesh and
Open3D-like objects give the same result; bad meshes raise MeshError with clear messages;
the GIL is released while it works.

Without the native module these tests skip, unless GEN_DATASET_REQUIRE_NATIVE is set (as
scripts/test-python.sh sets it after building the module), when they fail.
"""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import gen_dataset as gd
from conftest import REPO, gen_bin

FIXTURES = REPO / "tests" / "fixtures"
SPOT = FIXTURES / "classic" / "spot_triangulated.obj"
GARMENT = FIXTURES / "garments" / "makehuman" / "female_casualsuit01.obj"
FRONT = FIXTURES / "3dfront_mini"
SCENE = FRONT / "3D-FRONT" / "ea3c673c-9ad3-5240-a86f-ef02dbac040d.json"
MODELS = FRONT / "3D-FUTURE-model"
COLUMNS = ("i", "j", "k", "level", "label", "sdf", "surface")

if not gd.has_native():
    if os.environ.get("GEN_DATASET_REQUIRE_NATIVE"):
        raise RuntimeError("GEN_DATASET_REQUIRE_NATIVE is set but gen_dataset._native is "
                           "missing: the native module was not built")
    pytest.skip("gen_dataset._native is not built (pip install ./python with a Rust "
                "toolchain)", allow_module_level=True)


def run_cli(out: Path, *args: str) -> gd.Dataset:
    """A gen-dataset run into `out`; the dataset it wrote."""
    cmd = [gen_bin(), "--progress", "quiet", "-o", str(out), *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}"
    return gd.open(out)


def assert_same_rows(got: dict, ds: gd.Dataset, shape=0):
    """`got` (label's result) holds exactly the rows and transform of `shape` in `ds`."""
    s = ds.shapes[shape]
    t = ds.read(s, columns=list(COLUMNS))
    assert len(got["label"]) == t.num_rows == s.points
    for c in COLUMNS:
        want = t.column(c).to_numpy()
        have = got[c]
        assert have.dtype == want.dtype, c
        if c == "sdf":   # bit for bit, NaN included
            have, want = have.view(np.uint32), want.view(np.uint32)
        assert np.array_equal(have, want), f"column {c} differs"
    assert got["scale"] == s.scale
    assert np.array_equal(got["offset"], np.asarray(s.offset, dtype=np.float64))
    assert got["stats"]["counts"] == list(s.counts)
    row = s.row
    for k in ("flipped", "unseen", "double_sided_removed"):
        col = "orient_" + k
        if col in row:
            assert got["stats"]["orient"][k] == row[col], col


def file_mesh(path: Path):
    v, f, n = gd.load_mesh(path)
    return v, f, n


def test_spot_gives_the_cli_rows_with_surface_points_and_samples(tmp_path):
    sets = ["uniform:6", "near-surface:2000:0.08/0.02/0.003:1/49/50"]
    ds = run_cli(tmp_path / "out", "-i", str(SPOT), "--depth", "6", "--xyz",
                 "--surface-points", "500,1500", "--samples", sets[0], "--samples", sets[1])
    v, f, n = file_mesh(SPOT)
    assert n is None
    got = gd.label(v, f, 6, surface_points=[1500, 500], samples=sets,
                   shape_id=ds.shapes[0].shape_id)
    assert_same_rows(got, ds)
    want_xyz = ds.points(0, fields=["xyz"])["xyz"]
    assert got["xyz"].dtype == np.float32
    assert np.array_equal(got["xyz"], want_xyz)
    for size in (500, 1500):
        want = ds.surface(0, size)
        for key in ("xyz", "normal", "face"):
            assert np.array_equal(got["surface_points"][size][key], want[key]), (size, key)
    for kind in ("uniform", "near-surface"):
        want = ds.samples(0, kind)
        have = got["samples"][want["set"]]
        for key in ("xyz", "label", "udf"):
            assert np.array_equal(have[key], want[key]), (kind, key)
        assert np.array_equal(have["sdf"], want["sdf"], equal_nan=True), kind
        for key in ("occupancy", "sigma"):
            if want[key] is None:
                assert have[key] is None, (kind, key)
            else:
                assert np.array_equal(have[key], want[key]), (kind, key)


def test_a_garment_gives_the_cli_rows(tmp_path):
    ds = run_cli(tmp_path / "out", "-i", str(GARMENT), "--depth", "6")
    v, f, _ = file_mesh(GARMENT)
    got = gd.label(v, f, depth=6, xyz=False)
    assert "xyz" not in got
    assert_same_rows(got, ds)
    assert got["stats"]["counts"][2] > 0, "an open garment has null corners"


def test_the_3dfront_scene_assembled_as_one_mesh_gives_the_cli_rows(tmp_path):
    ds = run_cli(tmp_path / "out", "--source", "3d-front", "-i", str(SCENE.parent),
                 "--models", str(MODELS), "--depth", "6")
    assert len(ds) == 1
    v, f, n = gd.load_mesh(SCENE, models=MODELS)
    assert n is not None and n.shape == f.shape, "3D-FRONT stores normals"
    # 3D-FRONT shapes are oriented as scenes in a run.
    got = gd.label(v, f, 6, scene=True, face_normals=n, threads=2)
    assert_same_rows(got, ds)


def test_the_parameters_are_the_clis(tmp_path):
    ds = run_cli(tmp_path / "out", "-i", str(SPOT), "--depth", "5", "--orient", "none",
                 "--box", "1", "--closest", "global")
    v, f, _ = file_mesh(SPOT)
    got = gd.label(v, f, 5, orient="none", box=1.0, closest="global")
    assert_same_rows(got, ds)
    ds = run_cli(tmp_path / "margin", "-i", str(SPOT), "--depth", "5", "--margin", "0.2")
    assert_same_rows(gd.label(v, f, 5, margin=0.2), ds)


class Open3DLike:
    """What Open3D's TriangleMesh offers: .vertices and .triangles (Vector3dVector and
    Vector3iVector, which numpy.asarray reads; lists of rows here)."""

    def __init__(self, v, f):
        self.vertices = [list(map(float, p)) for p in v]
        self.triangles = [list(map(int, t)) for t in f]


class TrimeshLike:
    """trimesh.Trimesh's .vertices (float64) and .faces (int64)."""

    def __init__(self, v, f):
        self.vertices = np.asarray(v, dtype=np.float64)
        self.faces = np.asarray(f, dtype=np.int64)


def same(a: dict, b: dict):
    for c in COLUMNS + ("xyz",):
        assert np.array_equal(a[c], b[c], equal_nan=True), c
    assert a["scale"] == b["scale"] and np.array_equal(a["offset"], b["offset"])


def test_every_input_form_gives_the_same_result():
    v, f, _ = file_mesh(GARMENT)
    ref = gd.label(v, f, 5)
    forms = {
        "float64 / int64": (v.astype(np.float64), f.astype(np.int64)),
        "float32 / int32": (v, f.astype(np.int32)),
        "Fortran order": (np.asfortranarray(v), np.asfortranarray(f.astype(np.int64))),
        "strided views": (np.repeat(v, 2, axis=0)[::2], np.repeat(f, 2, axis=0)[::2]),
    }
    for name, (vv, ff) in forms.items():
        same(gd.label(vv, ff, 5), ref)
    same(gd.label(TrimeshLike(v, f), 5), ref)
    same(gd.label(TrimeshLike(v, f), depth=5), ref)
    same(gd.label(Open3DLike(v, f), 5), ref)
    try:
        import trimesh
    except ImportError:
        return
    same(gd.label(trimesh.Trimesh(v, f, process=False), 5), ref)


def test_threads_do_not_change_the_rows():
    v, f, _ = file_mesh(SPOT)
    one = gd.label(v, f, 6, threads=1)
    same(gd.label(v, f, 6, threads=2), one)
    same(gd.label(v, f, 6), one)


def tetrahedron():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int64)
    return v, f


@pytest.mark.parametrize("change, message", [
    (lambda v, f: (v[:, :2], f), r"vertices: shape \(4, 2\) is not \(n, 3\)"),
    (lambda v, f: (v.reshape(-1), f), r"vertices: shape \(12,\) is not \(n, 3\)"),
    (lambda v, f: (v, f[:, :2]), r"faces: shape \(4, 2\) is not \(n, 3\)"),
    (lambda v, f: (v.astype(np.int64), f), "vertices: dtype int64 is not one of float32, float64"),
    (lambda v, f: (v.astype(np.float16), f), "vertices: dtype float16 is not one of"),
    (lambda v, f: (v, f.astype(np.float32)), "faces: dtype float32 is not one of int32, int64"),
    (lambda v, f: (v, f + 1), "the mesh: face 1 refers to vertex 4 but there are 4 vertices"),
    (lambda v, f: (v, f - 1), "face 0 refers to vertex -1"),
    (lambda v, f: (np.where(np.arange(12).reshape(4, 3) == 4, np.nan, v), f),
     "uses vertex 2 .* whose position .* is not finite"),
    (lambda v, f: (v + np.float32(np.inf), f), "is not finite"),
    (lambda v, f: (v, f[:0]), r"no faces left after cleaning \(0 faces in"),
    (lambda v, f: (np.zeros_like(v), f), r"no faces left after cleaning \(4 faces in, all degenerate"),
])
def test_bad_meshes_raise_mesh_error(change, message):
    v, f = change(*tetrahedron())
    with pytest.raises(gd.MeshError, match=message) as e:
        gd.label(v, f, 4)
    assert isinstance(e.value, ValueError)


def test_bad_parameters_raise_value_error_with_the_clis_message():
    v, f = tetrahedron()
    for kwargs, message in [
        ({"depth": 0}, r"depth 0 is outside 1\.\.="),
        ({"depth": 300}, r"depth 300 is outside 1\.\.="),
        ({"margin": 0.7}, r"margin 0\.7 is outside \[0, 0\.5\)"),
        ({"box": [1, 1, 1, 0, 0, 0]}, "each max must be greater than its min"),
        ({"box": [1, 2]}, "give six numbers"),
        ({"box": float("inf")}, "inf is not a finite number"),
        ({"box": 0}, "the half-size 0 must be greater than 0"),
        ({"box": [-1e308, 0, 0, 1e308, 1, 1]}, "its sides overflow"),
        ({"orient": "sideways"}, "orient \"sideways\""),
        ({"closest": "far"}, "closest \"far\""),
        ({"samples": ["gauss:3"]}, "gauss:3"),
        ({"surface_points": [0]}, "surface_points"),
        ({"threads": 0}, "threads 0"),
        ({"face_normals": np.zeros((3, 3))}, "face_normals: 3 rows for 4 faces"),
    ]:
        with pytest.raises(ValueError, match=message):
            gd.label(v, f, **kwargs)
    with pytest.raises(gd.MeshError, match="expected vertices and faces"):
        gd.label("not a mesh")
    with pytest.raises(gd.MeshError, match="neither .faces"):
        gd.label(type("V", (), {"vertices": v})())


def test_a_mesh_the_cli_refuses_is_refused_with_its_message(tmp_path):
    # Every face degenerate: the clean stage refuses it, in a run as in label().
    bad = tmp_path / "flat.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 3 0 0\nf 1 2 3\nf 1 2 4\nf 2 3 4\n")
    out = tmp_path / "out"
    r = subprocess.run([gen_bin(), "--progress", "quiet", "-i", str(bad), "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode != 0
    failures = "".join(p.read_text() for p in sorted((out / "failures").glob("*.jsonl")))
    v, f, _ = gd.load_mesh(bad)
    with pytest.raises(gd.MeshError) as e:
        gd.label(v, f, 4)
    assert str(e.value).startswith("the mesh: no faces left after cleaning"), str(e.value)
    # The run's message names the file where label's says "the mesh"; the rest is the same.
    message = str(e.value).replace("the mesh", str(bad))
    assert json.dumps(message) in failures, (message, failures)


def test_load_mesh_errors_name_the_file(tmp_path):
    with pytest.raises(gd.MeshError, match="missing.obj"):
        gd.load_mesh(tmp_path / "missing.obj")


def test_the_gil_is_released_while_label_works():
    v, f, _ = file_mesh(SPOT)
    ticks = [0]
    stop = threading.Event()

    def count():
        while not stop.is_set():
            ticks[0] += 1

    t = threading.Thread(target=count)
    t.start()
    try:
        t0, n0 = time.perf_counter(), ticks[0]
        time.sleep(0.3)                         # sleeping releases the GIL: the free rate
        rate = (ticks[0] - n0) / (time.perf_counter() - t0)
        t0, n0 = time.perf_counter(), ticks[0]
        gd.label(v, f, 8, threads=1)
        seconds, during = time.perf_counter() - t0, ticks[0] - n0
    finally:
        stop.set()
        t.join()
    # Holding the GIL, the call would let the counter run only in the interpreter's switch
    # slices of its few Python lines (a few ms); released, it runs the whole call.
    assert seconds > 0.05, "the call is too short to tell"
    assert during > 0.2 * rate * seconds, (during, rate, seconds)


def test_the_augment_example_runs(tmp_path):
    example = REPO / "python" / "examples" / "augment.py"
    r = subprocess.run([sys.executable, str(example), str(SPOT), "--depth", "5", "--epochs", "2",
                        "--batch", "300", "--steps", "2"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert [x.split(":")[0] for x in lines] == ["epoch 0", "epoch 1"], r.stdout


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_threads_bounds_the_calls_own_pool():
    v, f, _ = file_mesh(SPOT)
    seen = set()
    done = threading.Event()

    def work():
        try:
            gd.label(v, f, 8, threads=2)
        finally:
            done.set()

    t = threading.Thread(target=work)
    t.start()
    while not done.is_set():
        for task in Path("/proc/self/task").iterdir():
            try:
                name = (task / "comm").read_text().strip()
            except OSError:
                continue
            if name.startswith("gen-dataset-"):
                seen.add((task.name, name))
        time.sleep(0.002)
    t.join()
    names = {name for _, name in seen}
    assert names and names <= {"gen-dataset-0", "gen-dataset-1"}, seen
    assert len({tid for tid, _ in seen}) <= 2, seen


@pytest.mark.parametrize("flags, kwargs", [
    (["--views", "3", "--view-size", "40", "--view-maps", "rgb,depth,normal",
      "--view-elevation", "10,40", "--view-azimuth", "30,90", "--view-fov", "40",
      "--view-supersample"],
     dict(views=3, view_size=40, view_maps=["rgb", "depth", "normal"], view_elevation=(10, 40),
          view_azimuth=(30, 90), view_fov=40, view_supersample=True)),
    (["--views", "4", "--view-size", "24", "--view-maps", "depth", "--view-ring",
      "--view-distance", "3", "--view-elevation", "-20"],
     dict(views=4, view_size=24, view_maps="depth", view_ring=True, view_distance=3,
          view_elevation=-20)),
])
def test_views_are_the_clis_bytes_and_cameras(tmp_path, flags, kwargs):
    pytest.importorskip("PIL.Image")
    ds = run_cli(tmp_path / "out", "-i", str(SPOT), "--depth", "5", *flags)
    v, f, _ = file_mesh(SPOT)
    got = gd.label(v, f, 5, shape_id=ds.shapes[0].shape_id, **kwargs)
    assert_same_rows(got, ds)
    have = got["views"]
    png = ds.views(0, decode=False)
    want = ds.views(0)
    assert np.array_equal(have["view"], want["view"])
    assert have["K"].dtype == np.float64 and np.array_equal(have["K"], want["K"])
    assert np.array_equal(have["Rt"], want["Rt"])
    maps = [m for m in ("image", "depth", "normal") if m in want]
    assert maps == [m for m in ("image", "depth", "normal") if m in have]
    for m in maps:
        assert have[f"{m}_png"] == png[f"{m}_png"], f"{m} PNG bytes differ"
        assert have[m].dtype == want[m].dtype and np.array_equal(have[m], want[m]), m
    # Another shape id: other random cameras (a ring does not draw).
    other = gd.label(v, f, 5, shape_id="another", **kwargs)["views"]
    assert np.array_equal(other["Rt"], have["Rt"]) == bool(kwargs.get("view_ring"))


def test_bad_view_options_raise_value_error_with_the_clis_message():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=np.float32)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]], dtype=np.int32)
    for kwargs, message in [
        (dict(views=2, view_size=4), "view size 4 is outside 8..=4096"),
        (dict(views=2, view_maps="rgb,colour"), "unknown view map 'colour'"),
        (dict(views=2, view_elevation=(40, 10)), "view elevation 40,10"),
        (dict(views=2, view_fov=200), "view fov 200 is outside"),
        (dict(views=-1), "views -1 is not an integer >= 0"),
        (dict(views=2, view_azimuth=(1, 2, 3)), "give LO, HI"),
    ]:
        with pytest.raises(ValueError, match=message):
            gd.label(v, f, 3, **kwargs)
    assert "views" not in gd.label(v, f, 3, views=0)


def test_a_scenes_views_stand_where_the_clis_do(tmp_path):
    """3D-FRONT: cameras in the room air, from the geometry alone, so the same cameras and
    depth maps as a run (the run's images use the scene's materials, label's the neutral one)."""
    pytest.importorskip("PIL.Image")
    ds = run_cli(tmp_path / "out", "--source", "3d-front", "-i", str(SCENE.parent),
                 "--models", str(MODELS), "--depth", "5", "--views", "3", "--view-size", "32",
                 "--view-maps", "rgb,depth")
    v, f, n = gd.load_mesh(SCENE, models=MODELS)
    got = gd.label(v, f, 5, scene=True, face_normals=n, shape_id=ds.shapes[0].shape_id,
                   views=3, view_size=32, view_maps="rgb,depth")
    assert_same_rows(got, ds)
    want = ds.views(0, decode=False)
    assert np.array_equal(got["views"]["K"], want["K"])
    assert np.array_equal(got["views"]["Rt"], want["Rt"])
    assert got["views"]["depth_png"] == want["depth_png"]
    seen = got["views"]["image"][..., 3] > 0
    assert np.array_equal(seen, got["views"]["depth"] > 0) and seen.any()
