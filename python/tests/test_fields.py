"""Columns and fields: unknown columns and missing x, y, z are errors naming the file; x, y, z
from the lattice; level, surface and mask; sdf fill values; what balance=None is uniform over."""

import numpy as np
import pyarrow.parquet as pq
import pytest

import gen_dataset as gd


def test_an_unknown_column_is_an_error_naming_the_file_and_the_column(single):
    # regression (issue 20): columns=["x", "lable"] returned all rows and no column, silently
    ds = gd.open(single)
    s = ds["torus"]
    path = ds.path(s.points_shard)
    with pytest.raises(gd.DatasetError, match=f"{path}: no column 'lable' in this points shard"):
        ds.read("torus", columns=["x", "lable"])
    with pytest.raises(ValueError, match="unknown field 'lable'"):
        ds.points("torus", fields=["xyz", "lable"])


def test_missing_xyz_columns_are_an_error_when_read_and_computed_when_sampled(plain, single):
    ds, stored = gd.open(plain), gd.open(single)
    assert not ds.has_xyz() and stored.has_xyz()
    s = ds["spot.obj"]
    with pytest.raises(gd.DatasetError, match=f"{ds.path(s.points_shard)}: no column 'x'"):
        ds.read(s, columns=["i", "x"])
    # regression (issue 20): sample(..., xyz=True) raised a bare KeyError without --xyz
    for shape in ds:
        got = ds.points(shape, xyz=True)["xyz"]
        t = stored.read(shape.shape_id, columns=["x", "y", "z"])
        want = np.stack([t.column(c).to_numpy() for c in "xyz"], axis=-1)
        assert np.array_equal(got, want)                # the lattice gives the stored floats
        a = ds.sample(shape, 500, balance="label", seed=2, xyz=True)
        b = stored.sample(shape.shape_id, 500, balance="label", seed=2, xyz=True)
        assert np.array_equal(a["xyz"], b["xyz"]) and np.array_equal(a["index"], b["index"])


def test_level_surface_and_mask_fields(single):
    ds = gd.open(single)
    for s in ds:
        pts = ds.points(s)
        assert list(pts) == ["xyz", "ijk", "sdf", "label", "level", "surface"]
        t = pq.read_table(ds.path(s.points_shard)).filter(
            np.asarray(pq.read_table(ds.path(s.points_shard), columns=["shape_id"])
                       .column("shape_id").to_pylist()) == s.shape_id)
        for f in ("level", "surface", "label"):
            assert pts[f].dtype == np.uint8 and np.array_equal(pts[f], t.column(f).to_numpy())
        signed = pts["label"] != gd.NULL
        assert np.all(pts["level"][signed] == s.depth)
        assert np.all((pts["surface"] == 0) == ~signed)
        some = ds.sample(s, 300, balance="label", seed=1, fields=["label", "mask", "surface"])
        assert list(some) == ["label", "surface", "mask", "index"]
        assert np.array_equal(some["mask"], some["label"] != gd.NULL)
        assert np.array_equal(some["surface"], pts["surface"][some["index"]])


def test_sdf_fill_replaces_nan_on_null_rows_only(single):
    # regression (issue 20): NaN sdf on null rows turned a masked loss (sdf * mask) into NaN
    ds = gd.open(single)
    for s in ds:
        raw = ds.points(s, fields=["sdf", "label"])
        filled = ds.points(s, fields=["sdf", "label"], sdf_fill=0.0)
        null = raw["label"] == gd.NULL
        assert np.all(np.isnan(raw["sdf"]) == null)
        assert not np.isnan(filled["sdf"]).any() and np.all(filled["sdf"][null] == 0.0)
        assert np.array_equal(filled["sdf"][~null], raw["sdf"][~null])
        out = ds.sample(s, 999, balance="label", seed=4, fields=["sdf", "mask"], sdf_fill=-1.0)
        assert out["sdf"].dtype == np.float32 and np.all(out["sdf"][~out["mask"]] == -1.0)
        loss = float(((out["sdf"] - 0.01) ** 2 * out["mask"]).sum())
        assert np.isfinite(loss)


def test_uniform_sampling_is_uniform_over_octree_corners_not_over_the_volume(single):
    # balance=None draws rows with equal probability; rows are leaf corners, dense at the
    # finest level near the surface, so the draw is far denser there than the volume is
    ds = gd.open(single)
    for s in ds:
        pts = ds.points(s, fields=["level"])
        n = 20000
        out = ds.sample(s, n, balance=None, seed=9, fields=["level"])
        finest_rows = float(np.mean(pts["level"] == s.depth))
        finest_drawn = float(np.mean(out["level"] == s.depth))
        assert abs(finest_drawn - finest_rows) < 0.02, s.shape_id
        # the finest (surface) cells cover this share of the cube's volume
        volume = s.row["surface_cells"] / 8.0 ** s.depth
        assert finest_drawn > 2 * volume, (s.shape_id, finest_drawn, volume)
