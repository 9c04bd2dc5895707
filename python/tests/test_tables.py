"""The per-shape tables (surface/, samples/), the IF-Net voxeliser and completion items."""

import os

import numpy as np
import pyarrow.parquet as pq
import pytest

import gen_dataset as gd
from gen_dataset.completion import completion_item
from gen_dataset.tables import sample_sets, surface_sets, table_file
from gen_dataset.voxel import grid_coords, grid_indices, grid_points, voxelize

from conftest import generate

NDF = "near-surface:2000:0.08/0.02/0.003:1/49/50"


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    """Demo set, depth 4, with two surface clouds and three sample sets."""
    return generate(tmp_path_factory.mktemp("tables") / "out", "--depth", "4",
                    "--surface-points", "300,1000", "--samples", NDF,
                    "--samples", "uniform:8,random:500")


def test_the_loader_reads_both_tables(tables):
    ds = gd.open(tables)
    assert surface_sets(ds) == [300, 1000]
    assert sample_sets(ds) == [NDF, "uniform:8", "random:500"]
    closed = 0
    for shape in ds:
        for n in (300, 1000):
            c = ds.surface(shape, n)
            assert c["xyz"].shape == (n, 3) and c["xyz"].dtype == np.float32
            assert np.allclose(np.linalg.norm(c["normal"], axis=1), 1.0, atol=1e-5)
            assert c["face"].dtype == np.uint32
        s = ds.samples(shape, "near-surface")
        assert s["set"] == NDF and s["xyz"].shape == (2000, 3)
        assert sorted(np.unique(s["sigma"]).tolist()) == pytest.approx([0.003, 0.02, 0.08])
        assert np.array_equal(np.isnan(s["sdf"]), s["label"] == 2)
        assert (s["udf"] >= 0).all()
        signed = s["label"] != 2
        assert (np.abs(s["sdf"][signed]) >= s["udf"][signed] * (1 - 1e-6)).all()
        u = ds.samples(shape, "uniform")
        assert u["xyz"].shape == (512, 3) and u["sigma"] is None
        centres = (np.arange(8) + 0.5) / 8 - 0.5
        assert np.array_equal(np.unique(u["xyz"][:, 0]), centres.astype(np.float32))
        r = ds.samples(shape, "random:500")
        assert r["xyz"].shape == (500, 3) and np.abs(r["xyz"]).max() <= 0.5
        if s["occupancy"] is not None:
            closed += 1
            assert set(np.unique(s["occupancy"]).tolist()) <= {0, 1}
            assert u["occupancy"] is not None and r["occupancy"] is not None
    assert 0 < closed < len(ds), "the demo set has closed and open shapes"
    # The same rows as plain pyarrow reads them from the file next to the points shard.
    shape = ds.shapes[0]
    raw = pq.ParquetFile(table_file(ds, shape, "surface")).read_row_group(shape.row_group)
    assert raw.num_rows == 1300
    assert ds.verify() == []


def test_each_shard_is_opened_once_however_many_shapes(tables, monkeypatch):
    """Reading every shape's surface and samples parses each table's footer once (it used to
    reopen the file for every shape: quadratic in shapes per shard)."""
    opened = []
    real = pq.ParquetFile

    def counting(path, *args, **kwargs):
        opened.append(str(path))
        return real(path, *args, **kwargs)

    monkeypatch.setattr(pq, "ParquetFile", counting)
    ds = gd.open(tables)
    assert len(ds) > 2
    for shape in ds:
        ds.surface(shape, 300)
        ds.samples(shape, "uniform")
        ds.samples(shape, "random:500")
        ds.read(shape, ["label"])
    files = sorted(set(opened))
    assert len(files) == len(opened), f"opened {len(opened)} times: {files}"
    assert {f.split(os.sep)[-2] for f in files} == {"shapes", "points", "surface", "samples"}


def test_sets_are_named_or_refused(tables):
    ds = gd.open(tables)
    with pytest.raises(ValueError, match="give the set"):
        ds.surface(0)
    with pytest.raises(KeyError, match="no surface set 42"):
        ds.surface(0, 42)
    with pytest.raises(KeyError, match="no sample set"):
        ds.samples(0, "gauss")
    with pytest.raises(ValueError, match="give the set"):
        ds.samples(0)


def test_a_dataset_without_tables_says_so(single):
    ds = gd.open(single)
    assert surface_sets(ds) == [] and sample_sets(ds) == []
    with pytest.raises(KeyError, match="no surface set"):
        ds.surface(0, 300)


def test_the_voxeliser_matches_a_brute_force_nearest_grid_point():
    rng = np.random.default_rng(5)
    pts = rng.uniform(-0.55, 0.55, size=(400, 3)).astype(np.float32)   # some outside the cube
    for res in (16, 33):
        grid = grid_points(res)
        assert grid.shape == (res ** 3, 3)
        assert np.array_equal(grid[1], [-0.5, -0.5, -0.5 + 1 / (res - 1)])  # z fastest
        d = ((pts[:, None, :].astype(np.float64) - grid[None, :, :]) ** 2).sum(axis=2)
        nearest = d.argmin(axis=1)
        want = np.zeros(res ** 3, dtype=np.uint8)
        want[nearest] = 1
        got = voxelize(pts, res=res)
        assert got.shape == (res, res, res) and got.dtype == np.uint8
        assert np.array_equal(got.reshape(-1), want)
        ix, iy, iz = grid_indices(pts, res).T
        assert np.array_equal((ix * res + iy) * res + iz, nearest)
    # 128^3 on a few points: the same rule.
    few = pts[:5]
    idx = grid_indices(few, 128)
    g = grid_points(128)
    for p, (i, j, k) in zip(few, idx):
        n = ((g - p.astype(np.float64)) ** 2).sum(axis=1).argmin()
        assert n == (i * 128 + j) * 128 + k
    assert voxelize(few, res=128).sum() == len(set(map(tuple, idx.tolist())))
    with pytest.raises(ValueError):
        voxelize(few, res=1)


def test_grid_coords_swap_x_and_z_and_double():
    p = np.array([[0.1, 0.2, 0.3]], dtype=np.float32)
    assert np.allclose(grid_coords(p), [[0.6, 0.4, 0.2]])


def test_completion_items_have_the_promised_shapes(tables):
    ds = gd.open(tables)
    for n, shape in enumerate(ds):
        item = completion_item(ds, shape, cloud=300, queries="near-surface", points=256,
                               seed=[1, 0, n], voxels=32)
        assert item["cloud"].shape == (300, 3) and item["cloud"].dtype == np.float32
        assert item["xyz"].shape == (256, 3) and item["label"].dtype == np.int64
        assert item["sdf"].shape == item["udf"].shape == (256,)
        assert item["grid"].shape == (32, 32, 32) and item["grid"].sum() > 0
        assert item["shape_index"] == n
        if item["occupancy"] is not None:
            assert item["occupancy"].dtype == np.float32
        again = completion_item(ds, shape, cloud=300, queries="near-surface", points=256,
                                seed=[1, 0, n])
        assert np.array_equal(again["xyz"], item["xyz"])
    full = completion_item(ds, 0, cloud=1000, queries="uniform:8")
    assert full["xyz"].shape == (512, 3)


def test_completion_items_of_a_subset_carry_the_global_index(tables):
    # regression (issue 37): shape_index was the position in the subset, so a latent table
    # indexed by it mixed the shapes of train and val
    ds = gd.open(tables)
    view = ds.subset(ids=ds.shapes.ids[2:5])
    for n, shape in enumerate(view):
        item = completion_item(view, n, cloud=300, queries="uniform", points=32)
        assert item["shape_id"] == shape.shape_id
        assert item["shape_index"] == shape.index == ds.shapes.index(shape)
        assert item["shape_index"] != n


def test_the_torch_wrapper_maps_items_without_torch(tables, monkeypatch):
    """The completion dataset's own logic, with a stand-in for torch (the real one is tested
    in test_torch_completion.py when installed)."""
    import importlib
    import sys
    import types

    fake = types.ModuleType("torch")
    fake.from_numpy = lambda a: ("tensor", a)
    utils, data = types.ModuleType("torch.utils"), types.ModuleType("torch.utils.data")
    data.Dataset = object
    fake.utils, utils.data = utils, data
    for name, mod in (("torch", fake), ("torch.utils", utils), ("torch.utils.data", data)):
        monkeypatch.setitem(sys.modules, name, mod)
    monkeypatch.delitem(sys.modules, "gen_dataset.torch_completion", raising=False)
    tc = importlib.import_module("gen_dataset.torch_completion")
    ds = tc.PointCloudCompletion(tables, cloud=300, queries=NDF, points=100, voxels=16, seed=2)
    assert len(ds) == len(gd.open(tables))
    opened = gd.open(tables)
    for i in range(len(ds)):
        item = ds[i]
        assert item["shape_id"] == opened.shapes[i].shape_id and item["shape_index"] == i
        kinds = {k: v[0] for k, v in item.items() if isinstance(v, tuple)}
        assert set(kinds) >= {"cloud", "xyz", "label", "sdf", "udf", "grid"}
        assert item["grid"][1].dtype == np.float32 and item["grid"][1].shape == (16, 16, 16)
        assert item["xyz"][1].shape == (100, 3)
        assert ("occupancy" in item) == (opened.samples(i, NDF)["occupancy"] is not None)
    ds.set_epoch(3)
    moved = ds[0]["xyz"][1]
    ds.set_epoch(0)
    assert not np.array_equal(moved, ds[0]["xyz"][1])
    # a subset: the global index (regression, issue 37), and the same rows as the full set's
    view = opened.subset(ids=opened.shapes.ids[3:])
    sub = tc.PointCloudCompletion(view, cloud=300, queries=NDF, points=100, seed=2)
    for i, shape in enumerate(view):
        item = sub[i]
        assert item["shape_index"] == shape.index != i
        assert np.array_equal(item["xyz"][1], ds[shape.index]["xyz"][1])
    monkeypatch.delitem(sys.modules, "gen_dataset.torch_completion", raising=False)
