"""gen_dataset.label on a mesh in memory against a gen-dataset run of the same file plus
reading its rows back (what a trainer would do without label), side by side, REPS times.

    PYTHONPATH=SITE python scripts/bench/label-in-memory.py MESH DEPTH REPS

SITE holds the package with its native module (pip install --target SITE ./python); the
binary is target/release/gen-dataset (or GEN_DATASET_BIN). Prints the medians and their ratio.
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

import gen_dataset as gd


def main(mesh, depth, reps):
    binary = os.environ.get("GEN_DATASET_BIN", "target/release/gen-dataset")
    v, f, n = gd.load_mesh(mesh)
    mem, cli = [], []
    for _ in range(reps):
        t = time.perf_counter()
        out = gd.label(v, f, depth, face_normals=n)
        mem.append(time.perf_counter() - t)
        with tempfile.TemporaryDirectory() as d:
            t = time.perf_counter()
            subprocess.run([binary, "--progress", "quiet", "-i", mesh, "--depth", str(depth),
                            "-o", d + "/o"], check=True, capture_output=True)
            back = gd.open(d + "/o").points(0, xyz=True)
            cli.append(time.perf_counter() - t)
        assert len(back["label"]) == len(out["label"])
    m, c = statistics.median(mem), statistics.median(cli)
    print(f"{len(out['label'])} rows; label() median {m:.3f} s; run + read back median "
          f"{c:.3f} s; ratio {c / m:.2f} ({reps} runs each, alternating)")


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), int(sys.argv[3]))
