#!/usr/bin/env python3
"""The meshing step a Python researcher would write: scikit-image's dense marching cubes.

Reads a labelled points table (gen-dataset's or py3psdf's OUT/points/*.parquet, one shape),
scatters the signed distances into a dense (2^D + 1)^3 float32 grid, masks out every cell with
a null corner (3PSDF: null switches the surface off there) and runs
skimage.measure.marching_cubes at level 0; the mesh is mapped back to the cube [-0.5, 0.5]^3
and written as binary PLY with trimesh.

Usage: py_mesh.py OUT_DIR MESH.ply --depth D   (prints one JSON line with stage seconds)
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points_dir", help="a dataset directory holding points/*.parquet")
    ap.add_argument("mesh", help="output .ply")
    ap.add_argument("-d", "--depth", type=int, required=True)
    a = ap.parse_args(argv)
    times = {}
    t = time.perf_counter()
    import numpy as np
    import pyarrow.parquet as pq
    import trimesh
    from skimage.measure import marching_cubes

    times["import"] = time.perf_counter() - t
    t = time.perf_counter()
    files = sorted(glob.glob(os.path.join(a.points_dir, "points", "*.parquet")))
    if not files:
        print(f"py_mesh: {a.points_dir}: no points/*.parquet", file=sys.stderr)
        return 2
    tab = pq.read_table(files[0], columns=["i", "j", "k", "label", "sdf"])
    i, j, k = (tab.column(c).to_numpy().astype(np.intp) for c in "ijk")
    label = tab.column("label").to_numpy()
    sdf = tab.column("sdf").to_numpy()
    times["read"] = time.perf_counter() - t

    t = time.perf_counter()
    n1 = (1 << a.depth) + 1
    vol = np.ones((n1, n1, n1), dtype=np.float32)
    signed = np.zeros((n1, n1, n1), dtype=bool)
    s = label < 2
    vol[i[s], j[s], k[s]] = sdf[s]
    signed[i[s], j[s], k[s]] = True
    # A cell is meshed iff its eight corners are signed; the mask sits on its minimum corner.
    cell = signed[:-1, :-1, :-1].copy()
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                cell &= signed[dx:n1 - 1 + dx, dy:n1 - 1 + dy, dz:n1 - 1 + dz]
    mask = np.zeros_like(signed)
    mask[:-1, :-1, :-1] = cell
    times["grid"] = time.perf_counter() - t

    t = time.perf_counter()
    h = 1.0 / (1 << a.depth)
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=(h, h, h), mask=mask)
    verts -= 0.5
    times["marching_cubes"] = time.perf_counter() - t

    t = time.perf_counter()
    trimesh.Trimesh(verts, faces, process=False).export(a.mesh)
    times["write"] = time.perf_counter() - t
    print(json.dumps({"tool": "py_mesh", "depth": a.depth, "grid_points": n1 ** 3,
                      "vertices": int(len(verts)), "faces": int(len(faces)),
                      "stage_seconds": times}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
