"""Shapes as an immutable, indexed collection: membership, lookups that cannot go stale,
global indices and category numbers that subsets keep, the 4x4 transform."""

import numpy as np
import pytest

import gen_dataset as gd


def test_in_is_true_for_every_id_that_indexing_finds(single):
    # regression (issue 20): `"torus" in ds` was False while ds["torus"] worked
    ds = gd.open(single)
    assert "torus" in ds and ds["torus"].shape_id == "torus"
    assert "nope" not in ds
    for s in ds:
        assert s.shape_id in ds and s in ds and s.shape_id in ds.shapes
    with pytest.raises(TypeError, match="has_index"):
        3 in ds                                   # ambiguous: positions or global indices
    assert ds.shapes.has_index(3) and not ds.shapes.has_index(7)


def test_lookups_do_not_go_stale_after_removing_a_shape(single):
    # regression (issue 20): assigning ds.shapes left the id index stale: ds["torus"] raised
    # IndexError and ds["sphere"] returned spot.obj; indices renumbered
    ds = gd.open(single)
    with pytest.raises(AttributeError, match="subset"):
        ds.shapes = [s for s in ds.shapes if s.shape_id != "sphere"]
    index = {s.shape_id: s.index for s in ds}
    sub = ds.subset(exclude=["sphere"])
    assert len(sub) == 6 and "sphere" not in sub and len(ds) == 7
    assert sub["torus"].shape_id == "torus" and sub["spot.obj"].shape_id == "spot.obj"
    with pytest.raises(KeyError, match="'sphere' is in the dataset but not in this subset"):
        sub["sphere"]
    for n, s in enumerate(sub):
        assert sub[n] is s and sub[s.shape_id] is s
        assert s.index == index[s.shape_id]        # the global index survives the subset
        assert sub.shapes.by_index(s.index) is s
    with pytest.raises(KeyError, match="global index"):
        sub.shapes.by_index(index["sphere"])
    with pytest.raises(IndexError, match="not in 0..6"):
        sub[6]
    assert sub.full.shapes == ds.shapes and len(sub.full) == 7


def test_global_indices_follow_sorted_ids_whatever_the_sharding(single, multi):
    a, b = gd.open(single), gd.open(multi)        # one shard vs one shard per shape
    assert [s.shape_id for s in a] == sorted(s.shape_id for s in a)
    assert [(s.shape_id, s.index) for s in a] == [(s.shape_id, s.index) for s in b]
    assert [s.index for s in a] == list(range(7))
    assert a.shapes.indices.tolist() == list(range(7)) and a.shapes.total == 7
    # the shapes table comes in the same order, row n being the shape of index n
    assert a.shapes_table.column("shape_id").to_pylist() == [s.shape_id for s in a]
    sub = b.subset(ids=["torus", "hemisphere.obj"])
    assert sub.shapes_table.column("shape_id").to_pylist() == ["hemisphere.obj", "torus"]


def test_category_numbers_are_positions_in_the_sorted_category_names(single, shapenet):
    for root in (single, shapenet):
        ds = gd.open(root)
        names = sorted({s.category for s in ds if s.category is not None})
        assert ds.categories == tuple(names)
        for s in ds:
            assert ds.categories[s.category_index] == s.category
        one = ds.subset(categories=[ds.categories[-1]])
        assert one.categories == ds.categories     # the mapping is the full dataset's
        assert {s.category_index for s in one} == {len(names) - 1}
    sn = gd.open(shapenet)
    assert sn.categories == ("cabinet", "car", "chair")


def test_shapes_views_are_immutable_sequences(single):
    ds = gd.open(single)
    shapes = ds.shapes
    assert isinstance(shapes, gd.Shapes) and len(shapes) == 7
    assert shapes[-1] is shapes[6] and list(shapes[1:3]) == [shapes[1], shapes[2]]
    assert shapes[1:3].indices.tolist() == [1, 2]
    assert shapes.position("torus") == 6 and shapes.get("nope") is None
    with pytest.raises(TypeError):
        shapes[0] = shapes[1]
    with pytest.raises(AttributeError):
        shapes.extra = 1


def test_transform_to_cube_and_back(single):
    ds = gd.open(single)
    rng = np.random.default_rng(0)
    for s in ds:
        p = rng.normal(size=(50, 3))
        cube = s.to_cube(p)
        assert np.allclose(cube, p * s.scale + np.array(s.offset))
        assert np.allclose(s.to_source(cube), p)
        h = np.c_[p, np.ones(50)]
        assert np.allclose((h @ s.transform.T)[:, :3], cube)
        assert np.allclose(s.transform @ s.inverse_transform, np.eye(4))
        assert np.allclose((np.c_[cube, np.ones(50)] @ s.inverse_transform.T)[:, :3], p)
