"""The torch-free training loaders: map-style items under a simulated DistributedSampler and
the iterable stream over 2 ranks x 2 workers (each shape once per epoch, equal step counts,
padding or dropping), the shared epoch and its warning, the per-worker cache."""

import math
import multiprocessing
import pickle
import warnings

import numpy as np
import pytest

import gen_dataset as gd
from gen_dataset.loader import (EpochClock, PointItems, PointStream, RepeatedEpochWarning,
                                ShapeCache)

WORLD, WORKERS = 2, 2


def worker_copy(obj):
    """What a DataLoader worker gets: a pickled copy (fresh cache; the clock's values)."""
    return pickle.loads(pickle.dumps(obj))


def distributed_sampler(n, world, rank, epoch, seed=0, shuffle=True, drop_last=False):
    """The indices torch's DistributedSampler gives `rank` (its algorithm, numpy's RNG)."""
    idx = (np.random.default_rng([seed, epoch]).permutation(n) if shuffle
           else np.arange(n)).tolist()
    if drop_last:
        idx = idx[: n // world * world]
    else:
        pad = math.ceil(n / world) * world - n
        idx += (idx * math.ceil(pad / n))[:pad]
    return idx[rank::world]


def simulated_map_epoch(items, epoch, batch_size, drop_last=False):
    """One epoch of DataLoader(items, sampler=DistributedSampler, num_workers=2) per rank:
    batch b of a rank is made by that rank's worker b % 2, each worker a copy of the dataset."""
    items.set_epoch(epoch)
    per_rank = []
    for rank in range(WORLD):
        workers = [worker_copy(items) for _ in range(WORKERS)]
        idx = distributed_sampler(len(items), WORLD, rank, epoch, drop_last=drop_last)
        batches = [idx[b:b + batch_size] for b in range(0, len(idx), batch_size)]
        per_rank.append([[workers[b % WORKERS][i] for i in batch]
                         for b, batch in enumerate(batches)])
    return per_rank


@pytest.mark.parametrize("count", [4, 7])
def test_map_items_with_a_simulated_distributed_sampler_over_2_ranks_and_2_workers(single, count):
    ds = gd.open(single)
    view = ds.subset(ids=ds.shapes.ids[:count])
    items = PointItems(view, points=256, balance="label", seed=5)
    assert len(items) == count
    seen = {}
    for epoch in range(3):
        per_rank = simulated_map_epoch(items, epoch, batch_size=1)
        assert len(per_rank[0]) == len(per_rank[1]) == math.ceil(count / WORLD)  # equal steps
        got = [it["shape_id"] for batches in per_rank for b in batches for it in b]
        assert set(got) == set(view.shapes.ids)                # every shape each epoch
        assert len(got) == math.ceil(count / WORLD) * WORLD    # once, plus the sampler's pad
        for batches in per_rank:
            for b in batches:
                for it in b:
                    s = view[it["shape_id"]]
                    assert it["shape_index"] == s.index and it["category"] == s.category_index
                    want = ds.sample(s, 256, balance="label", seed=[5, epoch, s.index, 0],
                                     fields=["xyz", "sdf", "label"])
                    assert np.array_equal(it["xyz"], want["xyz"])   # whichever worker drew it
                    assert np.array_equal(it["label"], want["label"])
                    seen.setdefault(it["shape_id"], set()).add(it["xyz"].tobytes())
    assert all(len(v) == 3 for v in seen.values()), "each epoch draws other points"


def test_map_items_with_several_draws_per_shape(single):
    ds = gd.open(single)
    items = PointItems(ds, points=128, draws=3, seed=1)
    n = len(ds)
    assert len(items) == 3 * n
    a, b = items[2], items[2 + n]
    assert a["shape_id"] == b["shape_id"] and (a["draw"], b["draw"]) == (0, 1)
    assert not np.array_equal(a["xyz"], b["xyz"])
    with pytest.raises(IndexError, match="item 21 is not in 0..21"):
        items[3 * n]
    per_rank = simulated_map_epoch(items, 0, batch_size=4, drop_last=True)
    assert len(per_rank[0]) == len(per_rank[1])


def stream_epoch(root_or_ds, epoch, **kw):
    """Items of every reader (rank, worker) of 2 ranks x 2 workers, each a worker copy."""
    out = {}
    for rank in range(WORLD):
        st = PointStream(root_or_ds, points=64, seed=7, rank=rank, world_size=WORLD, **kw)
        st.set_epoch(epoch)
        for w in range(WORKERS):
            out[(rank, w)] = list(worker_copy(st).items(w, WORKERS))
    return out


@pytest.mark.parametrize("fixture", ["single", "multi"])
def test_stream_over_2_ranks_and_2_workers_gives_each_shape_once_with_equal_steps(request, fixture):
    root = request.getfixturevalue(fixture)
    ds = gd.open(root)
    four = ds.subset(ids=ds.shapes.ids[1:5])
    for epoch in range(2):
        # 4 shapes over 4 readers: each exactly once, one item per reader
        parts = stream_epoch(four, epoch)
        got = [it["shape_id"] for items in parts.values() for it in items]
        assert sorted(got) == sorted(four.shapes.ids)
        assert {len(v) for v in parts.values()} == {1}
        # 7 shapes: "pad" repeats one so every reader has 2; "drop" leaves 3 out; None: 2/2/2/1
        pad = stream_epoch(root, epoch, even="pad")
        assert {len(v) for v in pad.values()} == {2}
        got = [it["shape_id"] for items in pad.values() for it in items]
        assert set(got) == set(ds.shapes.ids) and len(got) == 8
        drop = stream_epoch(root, epoch, even="drop")
        assert {len(v) for v in drop.values()} == {1}
        got = [it["shape_id"] for items in drop.values() for it in items]
        assert len(set(got)) == 4
        none = stream_epoch(root, epoch, even=None)
        got = [it["shape_id"] for items in none.values() for it in items]
        assert sorted(got) == sorted(ds.shapes.ids)
        assert sorted(len(v) for v in none.values()) == [1, 2, 2, 2]
    # equal batches per rank for any batch size (each worker batches its own items)
    for even in ("pad", "drop"):
        for bs in (1, 2, 3):
            steps = [PointStream(root, rank=r, world_size=WORLD, even=even).steps(bs, WORKERS)
                     for r in range(WORLD)]
            assert steps[0] == steps[1] > 0


def test_stream_items_do_not_depend_on_the_reader_layout(multi):
    one = stream_epoch_layout(multi, world=1, workers=1)
    four = stream_epoch_layout(multi, world=2, workers=2)
    assert one.keys() == four.keys()
    for k in one:
        assert np.array_equal(one[k], four[k])


def stream_epoch_layout(root, world, workers):
    out = {}
    for rank in range(world):
        st = PointStream(root, points=64, seed=3, rank=rank, world_size=world, even=None, draws=2)
        st.set_epoch(4)
        for w in range(workers):
            for it in worker_copy(st).items(w, workers):
                out[(it["shape_id"], it["draw"])] = it["xyz"]
    return out


def test_several_draws_per_read_read_each_shape_once_and_mix_shapes(single, monkeypatch):
    ds = gd.open(single)
    reads = []
    real = gd.Dataset.read

    def counting(self, shape, columns=None):
        reads.append(self.shape(shape).shape_id)
        return real(self, shape, columns)

    monkeypatch.setattr(gd.Dataset, "read", counting)
    st = PointStream(ds, points=100, seed=2, rank=0, world_size=1, draws=4, window=3)
    items = list(st.items())
    assert len(items) == 4 * 7 and sorted(reads) == sorted(ds.shapes.ids)   # one read each
    keys = [(it["shape_id"], it["draw"]) for it in items]
    assert len(set(keys)) == len(keys)
    assert all(a[0] != b[0] for a, b in zip(keys, keys[1:])), "the same shape twice in a row"
    reads.clear()
    st.set_epoch(1)
    list(st.items())
    assert reads == [], "the second epoch is served from the cache"


def test_cache_is_bounded_in_bytes_and_least_recently_used_goes_first(single):
    ds = gd.open(single)
    sizes = [ds.arrays(s, ["xyz", "sdf", "label"]).prepare("label").nbytes for s in ds]
    budget = sizes[0] + sizes[1] + sizes[2] // 2
    cache = ShapeCache(ds, budget, ["xyz", "sdf", "label"], "label")
    cache.get(0), cache.get(1)
    assert (cache.misses, cache.hits, len(cache)) == (2, 0, 2)
    cache.get(0)                                       # 0 is now the most recent
    assert cache.hits == 1
    cache.get(2)                                       # over budget: 1 goes, 0 stays
    assert cache.nbytes <= budget and len(cache) == 2
    cache.get(0)
    assert cache.hits == 2
    cache.get(1)
    assert cache.misses == 4
    tiny = ShapeCache(ds, 10, ["label"])
    tiny.get(0), tiny.get(0)
    assert len(tiny) == 0 and tiny.misses == 2         # larger than the budget: never kept
    assert len(worker_copy(cache)) == 0                # each worker starts empty


def test_repeating_an_epoch_without_set_epoch_warns(single):
    st = PointStream(single, points=32, rank=0, world_size=1)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        first = [it["shape_id"] for it in st.items(0, 2)]
        first += [it["shape_id"] for it in st.items(1, 2)]   # another worker: no repeat
    with pytest.warns(RepeatedEpochWarning, match="epoch 0 started again without set_epoch"):
        again = [it["shape_id"] for it in st.items(0, 2)]
    assert again == first[: len(again)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        st.set_epoch(0)                                  # explicitly the same epoch: fine
        list(st.items(0, 2))
        st.set_epoch(1)
        list(st.items(0, 2))


def persistent_worker(clock_holder, requests, replies):
    """A worker process that lives across epochs, as with persistent_workers=True."""
    while requests.get():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            epoch = clock_holder.clock.begin(0, "test")
            order = clock_holder.schedule(0, 1, epoch)
        replies.put((epoch, order, [str(w.message) for w in caught]))


@pytest.mark.parametrize("method", ["spawn", "fork"])
def test_the_epoch_is_shared_with_persistent_worker_processes(single, method):
    if method not in multiprocessing.get_all_start_methods():
        pytest.skip(f"no {method} start method here")
    ctx = multiprocessing.get_context(method)
    st = PointStream(single, points=32, rank=0, world_size=1)
    requests, replies = ctx.Queue(), ctx.Queue()
    p = ctx.Process(target=persistent_worker, args=(st, requests, replies), daemon=True)
    p.start()
    try:
        seen = []
        for epoch in (0, 1, 5):
            st.set_epoch(epoch)                        # in the main process only
            requests.put(True)
            seen.append(replies.get(timeout=60))
        assert [e for e, _, _ in seen] == [0, 1, 5]
        assert [o for _, o, _ in seen] == [st.schedule(0, 1, e) for e in (0, 1, 5)]
        assert all(not w for _, _, w in seen)
        requests.put(True)                             # no set_epoch: the worker warns
        epoch, _, caught = replies.get(timeout=60)
        assert epoch == 5 and any("without set_epoch" in w for w in caught)
    finally:
        requests.put(False)
        p.join(60)


def test_a_clock_pickled_outside_a_worker_start_is_a_copy():
    c = EpochClock()
    c.set_epoch(3)
    d = worker_copy(c)
    assert d.epoch == 3 and d.generation == 1
    d.set_epoch(4)
    assert c.epoch == 3


def test_a_shape_padded_onto_two_workers_yields_other_draws_not_copies(single):
    # regression (issue 37): with one shape and two workers, even="pad" gave both workers the
    # same (shape, draw) with identical points
    ds = gd.open(single)
    one = ds.subset(ids=ds.shapes.ids[:1])
    st = PointStream(one, points=64, seed=4, rank=0, world_size=1, even="pad", draws=2)
    got = [it for w in range(WORKERS) for it in worker_copy(st).items(w, WORKERS)]
    assert len(got) == 2 * WORKERS                           # equal counts: the pad stays
    keys = [(it["shape_id"], it["draw"]) for it in got]
    assert len(set(keys)) == len(keys), f"a (shape, draw) twice: {keys}"
    assert {d for _, d in keys} >= {0, 1}                    # the epoch's own draws are there
    points = {it["xyz"].tobytes() for it in got}
    assert len(points) == len(got), "identical points in two items"
    # 7 shapes over 2 ranks x 2 workers: the padded repeat is another draw of its shape
    pad = stream_epoch(single, 0, even="pad")
    keys = [(it["shape_id"], it["draw"]) for items in pad.values() for it in items]
    assert len(keys) == 8 and len(set(keys)) == 8
    assert sorted(d for _, d in keys) == [0] * 7 + [1]
