"""Exits 0 when two dataset folders hold the same rows: every Parquet file but the shapes
tables (their timings and hostnames differ from run to run), every column compared by value,
floats by their bits (NaN included). Prints what differs. Usage: same_rows.py DIR_A DIR_B"""

import glob
import os
import sys

import numpy as np
import pyarrow.parquet as pq


def tables(root):
    out = {}
    for f in sorted(glob.glob(os.path.join(root, "**", "*.parquet"), recursive=True)):
        rel = os.path.relpath(f, root)
        if not rel.startswith("shapes"):
            out[rel] = pq.read_table(f)
    return out


def same_column(x, y):
    if x.dtype.kind == "f" and y.dtype == x.dtype:
        bits = np.uint32 if x.dtype.itemsize == 4 else np.uint64
        return np.array_equal(x.view(bits), y.view(bits))
    return x.dtype == y.dtype and np.array_equal(x, y)


def main(a_dir, b_dir):
    a, b = tables(a_dir), tables(b_dir)
    if a.keys() != b.keys():
        print("different files:", sorted(a), sorted(b))
        return 1
    if not a:
        print("no Parquet files in", a_dir)
        return 1
    bad = 0
    for name, ta in a.items():
        tb = b[name]
        if ta.schema != tb.schema or ta.num_rows != tb.num_rows:
            print(name, "schema or row count differs")
            bad = 1
            continue
        for c in ta.column_names:
            x = ta[c].to_numpy(zero_copy_only=False)
            y = tb[c].to_numpy(zero_copy_only=False)
            if not same_column(x, y):
                print(name, c, "differs")
                bad = 1
    return bad


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
