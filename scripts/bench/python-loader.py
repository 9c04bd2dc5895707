#!/usr/bin/env python3
"""Times the Python loader on a dataset: open, one shape's row-group read, sample().

Usage: scripts/bench/python-loader.py DATASET [REPEATS] [N]
(with gen_dataset importable: PYTHONPATH=python). Prints medians in milliseconds.
"""

import statistics
import sys
import time

import gen_dataset as gd


def median_ms(f, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        f()
        times.append(time.perf_counter() - t)
    return 1000 * statistics.median(times)


def main():
    root = sys.argv[1]
    repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 11
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 16384
    print(f"open: {median_ms(lambda: gd.open(root), repeats):.1f} ms")
    ds = gd.open(root)
    s = max(ds, key=lambda s: s.points)
    print(f"largest shape: {s.shape_id}, {s.points} rows (depth {s.depth})")
    print(f"read (all columns): {median_ms(lambda: ds.read(s), repeats):.1f} ms")
    print(f"points (i, j, k, label, sdf -> xyz): {median_ms(lambda: ds.points(s), repeats):.1f} ms")
    for balance in (None, "label"):
        ms = median_ms(lambda: ds.sample(s, n, balance=balance, seed=0), repeats)
        print(f"sample(n={n}, balance={balance!r}): {ms:.1f} ms")
    pts = ds.points(s)
    ms = median_ms(lambda: gd.sample(pts, n, balance="label", seed=0), repeats)
    print(f"sample from arrays already read (n={n}, balance='label'): {ms:.1f} ms")


if __name__ == "__main__":
    main()
