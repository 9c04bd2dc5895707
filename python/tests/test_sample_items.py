"""The samples table's items without torch (gen_dataset.sample_items): dealt over 2 ranks x 2
workers as the point loaders deal theirs (equal steps, each (shape, draw) once), seeded, drawn
from the sets chosen with the table's targets, and batched with the occupancy of open shapes
masked."""

import math
import os

import numpy as np
import pytest

import gen_dataset as gd
from gen_dataset.completion import completion_item
from gen_dataset.loader import SampleItems, SampleStream, collate_samples

from conftest import SAMPLE_SETS
from test_loader import WORKERS, WORLD, distributed_sampler, worker_copy

ALL = ("xyz", "label", "sdf", "udf", "occupancy", "sigma", "set")


def stream_epoch(root_or_ds, epoch, world=WORLD, workers=WORKERS, **kw):
    """Items of every reader (rank, worker), each reader a worker copy, as a DataLoader has."""
    out = {}
    for rank in range(world):
        st = SampleStream(root_or_ds, points=64, seed=7, rank=rank, world_size=world, **kw)
        st.set_epoch(epoch)
        for w in range(workers):
            out[(rank, w)] = list(worker_copy(st).items(w, workers))
    return out


def keys_of(items):
    return [(it["shape_id"], it["draw"]) for it in items]


@pytest.mark.parametrize("even", ["pad", "drop", None])
def test_the_stream_over_2_ranks_and_2_workers_gives_each_shape_draw_once(samples, even):
    ds = gd.open(samples)
    every = {(s.shape_id, d) for s in ds for d in range(2)}
    for epoch in range(2):
        parts = stream_epoch(samples, epoch, even=even, draws=2)
        keys = [k for items in parts.values() for k in keys_of(items)]
        assert len(set(keys)) == len(keys), f"a (shape, draw) twice: {sorted(keys)}"
        per_rank = [sum(len(parts[(r, w)]) for w in range(WORKERS)) for r in range(WORLD)]
        if even == "pad":      # 7 shapes on 4 readers: 8 entries, the repeat another draw
            assert {len(v) for v in parts.values()} == {4} and set(keys) >= every
            assert len(keys) == 16
        elif even == "drop":   # 4 shapes this epoch, both draws of each
            assert {len(v) for v in parts.values()} == {2}
            assert set(keys) <= every and len({s for s, _ in keys}) == 4
        else:                  # each exactly once, unequal counts
            assert set(keys) == every and len(keys) == len(every)
        if even is not None:
            assert per_rank[0] == per_rank[1]
            for bs in (1, 2, 3):
                steps = [SampleStream(samples, rank=r, world_size=WORLD, even=even,
                                      draws=2).steps(bs, WORKERS) for r in range(WORLD)]
                assert steps[0] == steps[1] > 0
        for items in parts.values():
            for it in items:
                assert it["shape_index"] == ds[it["shape_id"]].index
                assert it["xyz"].shape == (64, 3)


@pytest.mark.parametrize("count", [4, 7])
def test_map_items_under_a_simulated_distributed_sampler(samples, count):
    ds = gd.open(samples)
    view = ds.subset(ids=ds.shapes.ids[:count])
    items = SampleItems(view, points=128, seed=5, draws=2)
    assert len(items) == 2 * count
    for epoch in range(2):
        items.set_epoch(epoch)
        per_rank = []
        for rank in range(WORLD):
            workers = [worker_copy(items) for _ in range(WORKERS)]
            idx = distributed_sampler(len(items), WORLD, rank, epoch)
            per_rank.append([workers[n % WORKERS][i] for n, i in enumerate(idx)])
        assert len(per_rank[0]) == len(per_rank[1]) == math.ceil(2 * count / WORLD)
        keys = [k for got in per_rank for k in keys_of(got)]
        want = {(s.shape_id, d) for s in view for d in range(2)}
        assert set(keys) == want                                  # every (shape, draw) ...
        assert len(keys) - len(want) == (2 * count) % WORLD       # once, plus the sampler's pad
        for got in per_rank:
            for it in got:
                s = view[it["shape_id"]]
                want_item = items.item(view.shapes.position(s), it["draw"], epoch)
                assert np.array_equal(it["xyz"], want_item["xyz"])   # whichever worker drew it
                assert it["shape_index"] == s.index and it["category"] == s.category_index


def test_items_are_seeded_and_do_not_depend_on_the_reader_layout(samples):
    a = SampleItems(samples, points=200, seed=3, fields=ALL)
    b = SampleItems(samples, points=200, seed=3, fields=ALL)
    for k in ALL:
        assert np.array_equal(a[2][k], b[2][k], equal_nan=True), k
    assert not np.array_equal(a.item(2, 0, epoch=1)["xyz"], a[2]["xyz"])   # another epoch
    two = SampleItems(samples, points=200, seed=3, draws=2)
    n = len(gd.open(samples))
    assert np.array_equal(two[2]["xyz"], a[2]["xyz"]) and two[2 + n]["draw"] == 1
    assert not np.array_equal(two[2 + n]["xyz"], a[2]["xyz"])              # another draw
    c = SampleItems(samples, points=200, seed=4)
    assert not np.array_equal(a[2]["xyz"], c[2]["xyz"])                     # another seed
    one = {k: it["xyz"] for items in stream_epoch(samples, 3, world=1, workers=1, even=None,
                                                  draws=2).values()
           for k, it in zip(keys_of(items), items)}
    four = {k: it["xyz"] for items in stream_epoch(samples, 3, even=None, draws=2).values()
            for k, it in zip(keys_of(items), items)}
    assert one.keys() == four.keys()
    assert all(np.array_equal(one[k], four[k]) for k in one)
    # a subset draws the same points for a shape as the whole dataset
    ds = gd.open(samples)
    view = ds.subset(ids=ds.shapes.ids[3:])
    sub = SampleItems(view, points=200, seed=3)
    assert np.array_equal(sub[0]["xyz"], a[3]["xyz"]) and sub[0]["shape_index"] == 3


def rows_by_position(rows):
    """Row number of each point of a set, keyed by its position's bytes."""
    return {p.tobytes(): n for n, p in enumerate(rows["xyz"])}


def test_points_come_from_the_sets_chosen_with_their_targets(samples):
    ds = gd.open(samples)
    uniform, random, near = SAMPLE_SETS
    items = SampleItems(ds, points=301, sets=("uniform", "near-surface"), seed=1, fields=ALL)
    assert items.sets == [uniform, near]
    weighted = SampleItems(ds, points=400, sets={uniform: 1, "near-surface": 3}, fields=["set"])
    for n, shape in enumerate(ds):
        item = items[n]
        assert item["xyz"].shape == (301, 3) and item["xyz"].dtype == np.float32
        assert item["label"].dtype == np.uint8 and item["occupancy"].dtype == np.float32
        counts = np.bincount(item["set"], minlength=2)
        assert counts.tolist() == [151, 150] or counts.tolist() == [150, 151]
        assert np.bincount(weighted[n]["set"], minlength=2).tolist() == [100, 300]
        assert (np.diff(item["set"].astype(int)) != 0).sum() > 50, "the sets are not mixed"
        tables = {k: ds.samples(shape, name) for k, name in enumerate(items.sets)}
        index = {k: rows_by_position(t) for k, t in tables.items()}
        other = rows_by_position(ds.samples(shape, random))
        closed = tables[0]["occupancy"] is not None
        assert item["occupancy_valid"] == closed
        for p in range(301):
            k = int(item["set"][p])
            key = item["xyz"][p].tobytes()
            assert key in index[k], f"{shape.shape_id}: point {p} is not a row of set {k}"
            assert key not in other
            row, t = index[k][key], tables[k]
            assert item["label"][p] == t["label"][row]
            assert np.array_equal(item["sdf"][p], t["sdf"][row], equal_nan=True)
            assert item["udf"][p] == t["udf"][row]
            if closed:
                assert item["occupancy"][p] == t["occupancy"][row]
            else:
                assert np.isnan(item["occupancy"][p])
            if k == 0:
                assert np.isnan(item["sigma"][p])
            else:
                assert item["sigma"][p] == t["sigma"][row]
        assert len(np.unique(item["xyz"], axis=0)) == 301   # without replacement within a set
    one = SampleItems(ds, points=50, sets=random, fields=["xyz", "set"])
    assert one.sets == [random] and (one[0]["set"] == 0).all()


def test_a_batch_of_an_open_and_a_closed_shape_collates_with_the_occupancy_masked(samples):
    ds = gd.open(samples)
    closed = [s for s in ds if ds.samples(s, "uniform")["occupancy"] is not None]
    open_ = [s for s in ds if ds.samples(s, "uniform")["occupancy"] is None]
    assert closed and open_, "the demo set has both"
    items = SampleItems(ds, points=100, seed=2)
    pair = [items[ds.shapes.position(open_[0])], items[ds.shapes.position(closed[0])]]
    batch = collate_samples(pair)
    assert batch["xyz"].shape == (2, 100, 3) and batch["label"].shape == (2, 100)
    assert batch["occupancy"].shape == (2, 100) and batch["occupancy"].dtype == np.float32
    assert batch["occupancy_valid"].tolist() == [False, True]
    assert np.isnan(batch["occupancy"][0]).all()
    assert set(np.unique(batch["occupancy"][1]).tolist()) <= {0.0, 1.0}
    assert batch["shape_id"] == [open_[0].shape_id, closed[0].shape_id]
    assert batch["shape_index"].tolist() == [open_[0].index, closed[0].index]
    # what a loss does with it: BCE over the valid shapes only, no NaN
    valid = batch["occupancy_valid"]
    assert not np.isnan(batch["occupancy"][valid]).any()
    # completion items hold occupancy None for an open shape: the same batch, masked
    comp = [completion_item(ds, s, cloud=200, queries="uniform", points=30)
            for s in (open_[0], closed[0])]
    assert comp[0]["occupancy"] is None and comp[1]["occupancy"] is not None
    cb = collate_samples(comp)
    assert cb["occupancy_valid"].tolist() == [False, True]
    assert np.isnan(cb["occupancy"][0]).all() and not np.isnan(cb["occupancy"][1]).any()
    assert cb["cloud"].shape == (2, 200, 3)
    none = collate_samples([dict(c, occupancy=None) for c in comp])
    assert none["occupancy"] is None and not none["occupancy_valid"].any()
    with pytest.raises(ValueError, match="different shapes"):
        collate_samples([items[0], SampleItems(ds, points=99)[1]])


def test_bad_choices_are_refused(samples, single):
    with pytest.raises(KeyError, match="no sample set 'gauss'"):
        SampleItems(samples, sets="gauss")
    with pytest.raises(ValueError, match="chosen twice"):
        SampleItems(samples, sets=["uniform", SAMPLE_SETS[0]])
    with pytest.raises(ValueError, match="unknown sample field 'ijk'"):
        SampleItems(samples, fields=["xyz", "ijk"])
    with pytest.raises(ValueError, match="weights must be non-negative"):
        SampleItems(samples, sets={"uniform": -1})
    with pytest.raises(gd.DatasetError, match="no samples table .*--samples"):
        SampleItems(single)
    with pytest.raises(ValueError, match="even='no'"):
        SampleStream(samples, even="no", rank=0, world_size=1)


class FakeTensor:
    """What the stand-in torch makes of an array."""

    def __init__(self, a):
        self.a = a

    def numpy(self):
        return self.a


@pytest.fixture
def fake_torch(monkeypatch):
    """gen_dataset.torch_samples imported against a stand-in for torch (the real one is
    tested in test_torch_samples.py when installed)."""
    import importlib
    import sys
    import types

    fake = types.ModuleType("torch")
    fake.from_numpy = FakeTensor
    fake.Tensor = FakeTensor
    utils, data = types.ModuleType("torch.utils"), types.ModuleType("torch.utils.data")
    data.Dataset = data.IterableDataset = object
    data.get_worker_info = lambda: None
    fake.utils, utils.data = utils, data
    for name, mod in (("torch", fake), ("torch.utils", utils), ("torch.utils.data", data)):
        monkeypatch.setitem(sys.modules, name, mod)
    for name in ("gen_dataset.torch_samples", "gen_dataset.torch_items"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    yield importlib.import_module("gen_dataset.torch_samples")
    for name in ("gen_dataset.torch_samples", "gen_dataset.torch_items"):
        monkeypatch.delitem(sys.modules, name, raising=False)


def test_the_torch_wrappers_yield_the_items_as_tensors_without_torch(samples, fake_torch):
    ds = gd.open(samples)
    it = fake_torch.ShapeSamples(samples, points=40, sets="near-surface", seed=9, rank=1,
                                 world_size=2, draws=2)
    assert it.sets == [SAMPLE_SETS[2]] and (it.rank, it.world_size) == (1, 2)
    it.set_epoch(2)
    got = list(it)
    want = SampleStream(samples, points=40, sets="near-surface", seed=9, rank=1,
                        world_size=2, draws=2)
    want.set_epoch(2)
    assert [(g["shape_id"], g["draw"]) for g in got] == keys_of(want.items())
    assert len(got) == it.steps(1) == 8
    assert all(isinstance(g["xyz"], FakeTensor) and g["label"].a.dtype == np.int64
               for g in got)
    mp = fake_torch.ShapeSamplesMap(samples, points=40, seed=9)
    assert len(mp) == len(ds) and isinstance(mp[0]["occupancy"], FakeTensor)
    batch = fake_torch.collate_samples([mp[0], mp[1]])
    assert batch["xyz"].a.shape == (2, 40, 3) and batch["label"].a.dtype == np.int64
    assert batch["occupancy_valid"].a.shape == (2,)


def readme_section(title):
    """The ```sh and ```python blocks of one section of python/README.md, in order."""
    from conftest import REPO

    text = (REPO / "python" / "README.md").read_text(encoding="utf-8")
    start = text.index(f"\n## {title}")
    end = text.find("\n## ", start + 1)
    section = text[start:end if end >= 0 else len(text)]
    blocks, lang, lines = [], None, []
    for line in section.splitlines():
        if lang is None and line.startswith("```") and len(line) > 3:
            lang, lines = line[3:].strip(), []
        elif lang is not None and line.startswith("```"):
            blocks.append((lang, "\n".join(lines)))
            lang = None
        elif lang is not None:
            lines.append(line)
    return blocks


def test_the_readme_section_runs_as_written(tmp_path, monkeypatch, capsys):
    import shlex
    import subprocess

    from conftest import gen_bin

    blocks = readme_section("Query points and their targets")
    kinds = [k for k, _ in blocks]
    assert kinds == ["sh", "python", "python"], kinds
    monkeypatch.chdir(tmp_path)
    cmd = shlex.split(blocks[0][1])
    assert cmd[0] == "gen-dataset"
    r = subprocess.run([gen_bin(), "--progress", "quiet", *cmd[1:]], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    exec(compile(blocks[1][1], "python/README.md (samples, numpy)", "exec"), {})
    printed = capsys.readouterr().out
    assert "['near-surface:4000:0.02/0.003', 'uniform:16']" in printed
    try:
        import torch  # noqa: F401
    except ImportError:
        return                     # the torch snippet runs where torch is installed
    if os.environ.get("GEN_DATASET_NO_TORCH"):
        return
    exec(compile(blocks[2][1], "python/README.md (samples, torch)", "exec"), {})
