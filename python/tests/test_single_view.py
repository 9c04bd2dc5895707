"""Single-view items (gen_dataset.single_view, no torch): a view, its camera and query points
drawn from the shape's labels, which project where the depth map says they are seen."""

import pickle

import numpy as np
import pytest

import gen_dataset as gd
from gen_dataset.single_view import ViewItems
from gen_dataset.views import project

pytest.importorskip("PIL.Image")

SIZE = 64


def test_one_item_per_shape_and_view_with_the_shards_rows(svr):
    ds = gd.open(svr)
    items = ViewItems(ds, points=500, balance="label", seed=3, fields=("xyz", "sdf", "label"))
    assert len(items) == len(ds) * 4
    for i in (0, 5, len(items) - 1):
        it = items[i]
        shape = ds.shapes[i // 4]
        assert it["shape_id"] == shape.shape_id and it["view"] == i % 4
        assert it["shape_index"] == shape.index and it["category"] == shape.category_index
        v = ds.views(shape)
        row = int(np.nonzero(v["view"] == i % 4)[0][0])
        assert it["image"].shape == (4, SIZE, SIZE) and it["image"].dtype == np.float32
        assert np.array_equal(it["image"], v["image"][row].transpose(2, 0, 1) / np.float32(255))
        assert np.array_equal(it["K"], v["K"][row].astype(np.float32))
        assert np.array_equal(it["Rt"], v["Rt"][row].astype(np.float32))
        # The query points are rows of the shape: the same positions, labels and distances.
        p = ds.points(shape, fields=("xyz", "sdf", "label"))
        idx = it["index"]
        assert it["xyz"].shape == (500, 3)
        assert np.array_equal(it["xyz"], p["xyz"][idx])
        assert np.array_equal(it["label"], p["label"][idx])
        assert np.array_equal(it["sdf"], p["sdf"][idx], equal_nan=True)
        # Drawn as the point loaders draw: balanced by label, same seed, same rows.
        want = ds.arrays(shape, ("xyz", "sdf", "label")).draw(
            500, "label", [3, 0, shape.index, i % 4], ("label",))
        assert np.array_equal(idx, want["index"])
    with pytest.raises(IndexError):
        items[len(items)]


def _neighbourhood(a, reduce, fill):
    """reduce() over each pixel's 3x3 neighbourhood."""
    pad = np.pad(a, 1, constant_values=fill)
    stack = [pad[dy:dy + a.shape[0], dx:dx + a.shape[1]] for dy in range(3) for dx in range(3)]
    return reduce(np.stack(stack), axis=0)


def test_query_points_project_where_the_depth_sees_them(svr):
    """An inside point of a closed shape is behind the visible surface on its ray: its pixel
    shows the shape and it lies at or beyond the depth seen there; no point in front of the
    surface or on the background is inside. (An open shape's inside is only the back of its
    sheet, which may face the camera.)"""
    ds = gd.open(svr).subset(categories=["closed"])
    assert len(ds) >= 2
    items = ViewItems(ds, points=4000, balance="label", maps=("image", "depth"), pixels=True)
    checked = 0
    for i in range(len(items)):
        it = items[i]
        uvz = project(it["xyz"].astype(np.float64), it["K"].astype(np.float64),
                      it["Rt"].astype(np.float64))
        assert np.allclose(it["uv"], uvz[:, :2], atol=1e-3) and np.allclose(it["z"], uvz[:, 2])
        depth = it["depth"]
        assert np.array_equal(depth > 0, it["image"][3] > 0)
        u, w = np.rint(it["uv"][:, 0]).astype(int), np.rint(it["uv"][:, 1]).astype(int)
        ok = (u >= 1) & (u < SIZE - 1) & (w >= 1) & (w < SIZE - 1)
        seen_near = _neighbourhood(depth > 0, np.any, False)
        nearest = _neighbourhood(np.where(depth > 0, depth, np.inf), np.min, np.inf)
        inside = ok & (it["label"] == 0)
        assert seen_near[w[inside], u[inside]].all(), it["shape_id"]
        # The nearest depth of the 3x3 pixels around covers the ray through the point's exact
        # position; a quarter of a pixel's footprint (0.018 here) of slack.
        assert (it["z"][inside] >= nearest[w[inside], u[inside]] - 0.005).all(), it["shape_id"]
        blank = ok & ~seen_near[w, u]
        assert not (it["label"][blank] == 0).any()
        checked += int(inside.sum())
    assert checked > 1000


def test_points_depend_on_seed_epoch_shape_and_view_only(svr):
    ds = gd.open(svr)
    a = ViewItems(ds, points=300, seed=1)
    b = pickle.loads(pickle.dumps(a))
    assert np.array_equal(a[2]["index"], b[2]["index"])
    assert not np.array_equal(a[2]["index"], a[3]["index"])     # another view, other points
    first = a[2]["index"]
    a.set_epoch(1)
    assert a.epoch == 1 and not np.array_equal(a[2]["index"], first)
    assert np.array_equal(a.item(2 // 4, 2 % 4, epoch=0)["index"], first)
    # A subset keeps the global shape index, so the same points for the same shape.
    shape = ds.shapes[1]
    sub = ViewItems(ds.subset(ids=[shape.shape_id]), points=300, seed=1)
    assert np.array_equal(sub[2]["index"], ViewItems(ds, points=300, seed=1)[4 + 2]["index"])


def test_background_composites_rgb_and_maps_decode(svr):
    ds = gd.open(svr)
    it = ViewItems(ds, points=10, background=1.0, maps=("image", "depth", "normal"))[0]
    assert it["image"].shape == (3, SIZE, SIZE)
    blank = it["depth"] == 0
    assert blank.any() and np.all(it["image"][:, blank] == 1.0)
    assert it["normal"].shape == (3, SIZE, SIZE)
    n = np.linalg.norm(it["normal"][:, ~blank], axis=0)
    assert np.allclose(n, 1.0, atol=0.02)


def test_datasets_without_views_or_maps_are_refused(svr, plain):
    with pytest.raises(gd.DatasetError, match="no views"):
        ViewItems(plain)
    with pytest.raises(ValueError, match="unknown map"):
        ViewItems(svr, maps=("rgb",))
    with pytest.raises(ValueError, match="background"):
        ViewItems(svr, background=(1, 2))


def test_the_view_cache_holds_only_the_maps_asked_for(svr):
    """The stored depth and normal maps are not read (nor cached) for image-only items."""
    ds = gd.open(svr)
    assert {"image_png", "depth_png", "normal_png"} <= set(ds.views(0, decode=False))
    items = ViewItems(ds, points=10, maps=("image",))
    it = items[0]
    assert it["image"].shape == (4, SIZE, SIZE) and "depth" not in it
    (cached, size), = items.view_cache._items.values()
    assert "image_png" in cached and "depth_png" not in cached and "normal_png" not in cached
    assert size == sum(len(b) for b in cached["image_png"])
    both = ViewItems(ds, points=10, maps=("image", "normal"))
    both[0]
    (cached, _), = both.view_cache._items.values()
    assert {"image_png", "normal_png"} <= set(cached) and "depth_png" not in cached
