#!/usr/bin/env python3
"""Compares two points tables (gen-dataset's and py3psdf's) by lattice point (i, j, k).

Usage: agreement.py GEN_DATASET_OUT PY3PSDF_OUT   (prints one JSON line)
"""

from __future__ import annotations

import glob
import json
import os
import sys

import numpy as np


def read_points(out_dir: str) -> dict[str, np.ndarray]:
    """Concatenated i, j, k, level, label, sdf of every points shard under OUT/points."""
    import pyarrow.parquet as pq

    files = sorted(glob.glob(os.path.join(out_dir, "points", "*.parquet")))
    if not files:
        raise FileNotFoundError(f"{out_dir}: no points/*.parquet")
    cols = ["i", "j", "k", "level", "label", "sdf"]
    tables = [pq.read_table(f, columns=cols) for f in files]
    return {c: np.concatenate([t.column(c).to_numpy() for t in tables]) for c in cols}


def compare(a_dir: str, b_dir: str, sdf_tol: float = 1e-6) -> dict:
    """Rows of both tables joined on (i, j, k): counts and agreement fractions."""
    a, b = read_points(a_dir), read_points(b_dir)

    def keys(t):
        return (t["k"].astype(np.int64) << 32) | (t["j"].astype(np.int64) << 16) | t["i"]

    ka, kb = keys(a), keys(b)
    common, ia, ib = np.intersect1d(ka, kb, assume_unique=True, return_indices=True)
    la, lb = a["label"][ia], b["label"][ib]
    same = la == lb
    signed = (la < 2) & (lb < 2)
    sa, sb = a["sdf"][ia][signed], b["sdf"][ib][signed]
    diff = np.abs(sa.astype(np.float64) - sb.astype(np.float64))
    confusion = np.zeros((3, 3), dtype=np.int64)
    np.add.at(confusion, (la.astype(np.int64), lb.astype(np.int64)), 1)
    return {
        "rows_a": int(len(ka)),
        "rows_b": int(len(kb)),
        "common": int(len(common)),
        "label_agreement": float(same.mean()) if len(common) else 0.0,
        "label_disagreements": int((~same).sum()),
        "level_agreement": float((a["level"][ia] == b["level"][ib]).mean()) if len(common) else 0.0,
        "sdf_within_tol": float((diff <= sdf_tol).mean()) if len(diff) else 1.0,
        "sdf_max_abs_diff": float(diff.max()) if len(diff) else 0.0,
        "confusion_a_rows_b_cols": confusion.tolist(),
    }


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    print(json.dumps(compare(sys.argv[1], sys.argv[2])))
