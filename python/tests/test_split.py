"""Dealing shapes out to readers (ranks x workers): no overlap, nothing lost, seeded epochs."""

import pytest

import gen_dataset as gd
from gen_dataset.split import assign, resolve_partition


@pytest.mark.parametrize("readers", [1, 2, 3, 4, 7, 9])
@pytest.mark.parametrize("split", ["auto", "shard", "shape"])
def test_every_shape_goes_to_exactly_one_reader(multi, readers, split):
    shapes = gd.open(multi).shapes
    for epoch in range(3):
        parts = [assign(shapes, r, readers, seed=5, epoch=epoch, partition=split)
                 for r in range(readers)]
        flat = [n for p in parts for n in p]
        assert sorted(flat) == list(range(len(shapes)))


def test_shard_split_keeps_a_shard_with_one_reader(single, multi):
    # single: one shard of 7 shapes; with 1 reader the whole shard goes to it in row-group order
    shapes = gd.open(single).shapes
    mine = assign(shapes, 0, 1, shuffle=False, partition="shard")
    assert [shapes[n].row_group for n in mine] == list(range(7))
    # two readers but one shard: whole shards leave reader 1 idle, so auto deals out shapes
    assert assign(shapes, 1, 2, partition="shard") == []
    assert resolve_partition("auto", 1, 2) == "shape"
    assert len(assign(shapes, 1, 2, partition="auto")) == 3
    # multi: 7 shards, 3 readers: each shard (here one shape) wholly with one reader
    shapes = gd.open(multi).shapes
    parts = [assign(shapes, r, 3, epoch=1) for r in range(3)]
    owner = {shapes[n].points_shard: r for r, p in enumerate(parts) for n in p}
    assert len(owner) == 7 and sorted(len(p) for p in parts) == [2, 2, 3]


def test_epochs_reshuffle_deterministically(multi):
    shapes = gd.open(multi).shapes
    e0 = [assign(shapes, r, 2, seed=1, epoch=0) for r in range(2)]
    assert e0 == [assign(shapes, r, 2, seed=1, epoch=0) for r in range(2)]
    e1 = [assign(shapes, r, 2, seed=1, epoch=1) for r in range(2)]
    other_seed = [assign(shapes, r, 2, seed=2, epoch=0) for r in range(2)]
    assert e0 != e1 and e0 != other_seed
    assert sorted(sum(e0, [])) == sorted(sum(e1, [])) == list(range(7))


def test_bad_reader_or_split_is_an_error(multi):
    shapes = gd.open(multi).shapes
    with pytest.raises(ValueError, match="reader 2 is not in 0..2"):
        assign(shapes, 2, 2)
    with pytest.raises(ValueError, match="partition=.rows."):
        assign(shapes, 0, 1, partition="rows")
