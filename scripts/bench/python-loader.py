#!/usr/bin/env python3
"""Times the Python loader on a dataset: open, one shape's row-group read, sample(), and the
training items of gen_dataset.loader (what gen_dataset.torch.ShapePoints yields, before
torch.from_numpy), cold (a fresh worker: its cache empty) and warm (a persistent worker whose
cache holds the shapes).

Usage: scripts/bench/python-loader.py DATASET [REPEATS] [N] [DRAWS]
(with gen_dataset importable: PYTHONPATH=python). Prints medians in milliseconds.
"""

import pickle
import statistics
import sys
import time

import gen_dataset as gd
from gen_dataset.loader import PointStream


def median_ms(f, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def per_item_ms(stream, repeats, warm):
    """Median over epochs of (epoch time / items); cold: each epoch a fresh worker copy."""
    if warm:
        list(stream.items())                       # fills the cache
    times = []
    for e in range(repeats):
        s = stream if warm else pickle.loads(pickle.dumps(stream))
        s.set_epoch(e + 1)
        t = time.perf_counter()
        n = sum(1 for _ in s.items())
        times.append((time.perf_counter() - t) / n)
    return 1000 * statistics.median(times)


def main():
    root = sys.argv[1]
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 11
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 16384
    draws = int(sys.argv[4]) if len(sys.argv) > 4 else 8
    print(f"open: {median_ms(lambda: gd.open(root), repeats):.1f} ms")
    ds = gd.open(root)
    s = max(ds, key=lambda s: s.points)
    print(f"largest shape: {s.shape_id}, {s.points} rows (depth {s.depth})")
    print(f"read (all columns): {median_ms(lambda: ds.read(s), repeats):.1f} ms")
    print(f"points (all fields): {median_ms(lambda: ds.points(s), repeats):.1f} ms")
    for balance in (None, "label"):
        ms = median_ms(lambda: ds.sample(s, n, balance=balance, seed=0), repeats)
        print(f"sample(n={n}, balance={balance!r}): {ms:.1f} ms")
    pts = ds.points(s)
    ms = median_ms(lambda: gd.sample(pts, n, balance="label", seed=0), repeats)
    print(f"sample from arrays already read (n={n}, balance='label'): {ms:.1f} ms")
    fields = ["xyz", "sdf", "label"]
    ms = median_ms(lambda: ds.arrays(s, fields).prepare("label"), repeats)
    print(f"loader read of one shape (i, j, k, label, sdf + label pools): {ms:.1f} ms")
    arrays = ds.arrays(s, fields).prepare("label")
    ms = median_ms(lambda: arrays.draw(n, "label", [0, 1, s.index, 0], fields), 5 * repeats)
    print(f"one draw from a cached shape (n={n}, balance='label'): {ms:.2f} ms")
    for name, view in (("largest shape", ds.subset(ids=[s.shape_id])), ("every shape", ds)):
        for k in (1, draws):
            st = PointStream(view, points=n, balance="label", rank=0, world_size=1, draws=k)
            cold = per_item_ms(st, repeats, warm=False)
            warm = per_item_ms(st, repeats, warm=True)
            print(f"items, {name}, draws={k}: cold worker {cold:.1f} ms/item, "
                  f"warm cache {warm:.1f} ms/item")


if __name__ == "__main__":
    main()
