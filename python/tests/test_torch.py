"""The PyTorch iterable dataset: each shape exactly once per epoch across workers and ranks."""

import os

import numpy as np
import pytest

if os.environ.get("GEN_DATASET_NO_TORCH"):
    pytest.skip("torch tests hidden by GEN_DATASET_TORCH=0", allow_module_level=True)
torch = pytest.importorskip(
    "torch",
    reason="torch is not installed in this venv; PyPI's Linux wheel pulls several GB of CUDA "
           "libraries, so scripts/test-python.sh installs it only with GEN_DATASET_TORCH=1")

from torch.utils.data import DataLoader  # noqa: E402

import gen_dataset as gd  # noqa: E402
from gen_dataset.torch import ShapePoints  # noqa: E402


def epoch_items(ds, epoch, workers):
    ds.set_epoch(epoch)
    loader = DataLoader(ds, batch_size=None, num_workers=workers)
    return [(item["shape_id"], item["xyz"].numpy().copy(), item["label"].numpy().copy())
            for item in loader]


@pytest.mark.parametrize("fixture", ["multi", "single"])
def test_each_shape_exactly_once_per_epoch_across_two_workers(request, fixture):
    root = request.getfixturevalue(fixture)
    ids = sorted(s.shape_id for s in gd.open(root))
    ds = ShapePoints(root, points=512, balance="label", seed=11, rank=0, world_size=1)
    orders = []
    for epoch in range(2):
        items = epoch_items(ds, epoch, workers=2)
        got = [i for i, _, _ in items]
        assert sorted(got) == ids, f"epoch {epoch}: {got}"
        orders.append(got)
        for _, xyz, label in items:
            assert xyz.shape == (512, 3) and xyz.dtype == np.float32
            assert label.dtype == np.int64
    assert orders[0] != orders[1], "epochs should reshuffle"
    again = [i for i, _, _ in epoch_items(ds, 0, workers=2)]
    assert again == orders[0], "the same epoch and seed give the same order"


def test_samples_do_not_depend_on_the_number_of_workers(multi):
    ds = ShapePoints(multi, points=256, seed=3, rank=0, world_size=1)
    one = {i: (x, l) for i, x, l in epoch_items(ds, 4, workers=0)}
    two = {i: (x, l) for i, x, l in epoch_items(ds, 4, workers=2)}
    assert one.keys() == two.keys()
    for k in one:
        assert np.array_equal(one[k][0], two[k][0]) and np.array_equal(one[k][1], two[k][1])


def test_two_ranks_with_two_workers_each_split_the_shapes_without_overlap(multi):
    ids = sorted(s.shape_id for s in gd.open(multi))
    per_rank = []
    for rank in range(2):
        ds = ShapePoints(multi, points=64, seed=0, rank=rank, world_size=2)
        per_rank.append([i for i, _, _ in epoch_items(ds, 0, workers=2)])
    assert not set(per_rank[0]) & set(per_rank[1])
    assert sorted(per_rank[0] + per_rank[1]) == ids


def test_batches_stack_points_per_shape(multi):
    ds = ShapePoints(multi, points=1000, balance="label", rank=0, world_size=1)
    batch = next(iter(DataLoader(ds, batch_size=3, num_workers=0)))
    assert batch["xyz"].shape == (3, 1000, 3) and batch["xyz"].dtype == torch.float32
    assert batch["label"].shape == (3, 1000) and len(batch["shape_id"]) == 3
    counts = torch.stack([(batch["label"] == v).sum(dim=1) for v in range(3)], dim=1)
    assert ((counts - 333).abs() <= 1).all()


def test_rank_from_the_environment(multi, monkeypatch):
    monkeypatch.setenv("RANK", "1")
    monkeypatch.setenv("WORLD_SIZE", "3")
    ds = ShapePoints(multi)
    assert (ds.rank, ds.world_size) == (1, 3)
    with pytest.raises(ValueError, match="give both rank and world_size"):
        ShapePoints(multi, rank=0)
