"""sample(): uniform and label-balanced draws of n points from one shape."""

import numpy as np
import pyarrow.parquet as pq
import pytest

import gen_dataset as gd
from gen_dataset.sampling import sample_indices, split_counts


def test_loader_coordinates_equal_the_generators_xyz_columns(single, multi):
    for root in (single, multi):
        ds = gd.open(root)
        for s in ds:
            lattice = ds.points(s)["xyz"]
            stored = pq.read_table(ds.path(s.points_shard), columns=["shape_id", "x", "y", "z"])
            stored = stored.filter(np.asarray(stored.column("shape_id").to_pylist()) == s.shape_id)
            xyz = np.stack([stored.column(c).to_numpy() for c in "xyz"], axis=-1)
            assert lattice.dtype == np.float32 and lattice.shape == (s.points, 3)
            assert np.array_equal(lattice, xyz)             # bit for bit
            assert np.array_equal(ds.points(s, xyz=True)["xyz"], xyz)
            assert lattice.min() >= -0.5 and lattice.max() <= 0.5


def test_positions_follow_the_lattice_formula():
    ds = gd.Dataset.__new__(gd.Dataset)
    ds._meta = {}
    p = ds.positions(np.array([0, 16, 32]), np.array([32, 8, 0]), np.array([1, 2, 3]), 5)
    expected = np.array([[-0.5, 0.5, -0.5 + 1 / 32], [0.0, -0.25, -0.5 + 2 / 32],
                         [0.5, -0.5, -0.5 + 3 / 32]], dtype=np.float32)
    assert np.array_equal(p, expected)


def test_label_balanced_sampling_gives_a_third_of_each_label(single):
    ds = gd.open(single)
    n = 3000
    for s in ds:
        pts = ds.points(s)
        out = ds.sample(s, n, balance="label", seed=1)
        assert out["xyz"].shape == (n, 3) and out["xyz"].dtype == np.float32
        shares = np.bincount(out["label"], minlength=3) / n
        present = np.array(s.counts) > 0
        expected = np.where(present, 1.0 / present.sum(), 0.0)
        assert np.all(np.abs(shares - expected) <= 1.0 / n + 1e-12), (s.shape_id, shares)
        # every drawn point is a real row of the shape
        idx = out["index"]
        assert np.array_equal(out["xyz"], pts["xyz"][idx])
        assert np.array_equal(out["label"], pts["label"][idx])
        assert np.array_equal(out["sdf"], pts["sdf"][idx], equal_nan=True)
        assert np.all(np.isnan(out["sdf"]) == (out["label"] == gd.NULL))
        # rows repeat only in a label that has fewer rows than its share
        for label in range(3):
            drawn = idx[out["label"] == label]
            if s.counts[label] >= drawn.size:
                assert np.unique(drawn).size == drawn.size
            else:
                assert np.unique(drawn).size == s.counts[label]


def test_uniform_sampling_follows_the_shapes_proportions(single):
    ds = gd.open(single)
    n = 2000
    for s in ds:
        out = ds.sample(s, n, balance=None, seed=7)
        assert np.unique(out["index"]).size == min(n, s.points)
        p = np.array(s.counts) / s.points
        shares = np.bincount(out["label"], minlength=3) / n
        tol = 4 * np.sqrt(p * (1 - p) / n) + 1e-9           # 4 sigma of a binomial draw
        assert np.all(np.abs(shares - p) <= tol), (s.shape_id, shares, p)


def test_weights_select_the_labels_asked_for(single):
    ds = gd.open(single)
    s = max(ds, key=lambda s: s.points)
    out = ds.sample(s, 1000, balance=(1, 1, 0), seed=0)
    assert np.bincount(out["label"], minlength=3).tolist() == [500, 500, 0]
    out = ds.sample(s, 1001, balance=(0.2, 0.3, 0.5), seed=0)
    assert np.bincount(out["label"], minlength=3).tolist() == [200, 300, 501]


def test_sampling_is_seeded(single):
    ds = gd.open(single)
    a = ds.sample(2, 500, balance="label", seed=3)
    b = ds.sample(2, 500, balance="label", seed=3)
    c = ds.sample(2, 500, balance="label", seed=4)
    assert np.array_equal(a["index"], b["index"])
    assert not np.array_equal(a["index"], c["index"])


def test_more_points_than_rows_uses_every_row_then_repeats():
    labels = np.array([0, 0, 1, 1, 1, 2])
    idx = sample_indices(labels, 20, seed=0)
    assert idx.size == 20 and set(idx.tolist()) == set(range(6))


def test_a_missing_label_gives_its_share_to_the_others():
    labels = np.array([0] * 50 + [1] * 50)
    idx = sample_indices(labels, 30, balance="label", seed=0)
    assert np.bincount(labels[idx], minlength=3).tolist() == [15, 15, 0]
    assert split_counts(10, np.array([0, 0, 1.0]), np.array([5, 5, 0])).tolist() == [5, 5, 0]


def test_bad_arguments_are_errors():
    labels = np.array([0, 1, 2])
    with pytest.raises(ValueError, match="balance='thirds'"):
        sample_indices(labels, 3, balance="thirds")
    with pytest.raises(ValueError, match="three non-negative weights"):
        sample_indices(labels, 3, balance=(1, -1, 0))
    with pytest.raises(ValueError, match="n=-1"):
        sample_indices(labels, -1)
    with pytest.raises(ValueError, match="no rows"):
        sample_indices(np.array([], dtype=np.uint8), 3)
