"""py3psdf must label like gen-dataset, so that the side-by-side benchmark is fair.

Run with `scripts/bench/compare.sh --check` (it builds the binary and the venv and sets
GEN_DATASET_BIN). The end-to-end tests run both tools on real fixtures and join their points
tables on (i, j, k); the unit tests pin py3psdf's geometry to the rules independently.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)

import agreement  # noqa: E402
import py3psdf  # noqa: E402

SPOT = os.path.join(ROOT, "tests/fixtures/classic/spot_triangulated.obj")
GARMENT = os.path.join(ROOT, "tests/fixtures/garments/makehuman/female_casualsuit01.obj")


def binary():
    b = os.environ.get("GEN_DATASET_BIN") or os.path.join(
        os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")), "release", "gen-dataset")
    assert os.path.exists(b), f"gen-dataset binary not found at {b}: build it or set GEN_DATASET_BIN"
    return b


def gen_dataset(mesh, out, depth):
    b = binary()
    extra = ["--orient", "none"] if "--orient" in subprocess.run(
        [b, "--help"], capture_output=True, text=True).stdout else []
    subprocess.run([b, "-i", mesh, "-o", str(out), "--depth", str(depth), "--progress", "quiet",
                    "--threads", "2"] + extra, check=True, capture_output=True)


def py(mesh, out, depth, closest):
    p = subprocess.run([sys.executable, os.path.join(HERE, "py3psdf.py"), "-i", mesh, "-o", str(out),
                        "--depth", str(depth), "--closest", closest], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


@pytest.fixture(scope="module")
def spot7(tmp_path_factory):
    d = tmp_path_factory.mktemp("spot7")
    gen_dataset(SPOT, d / "rs", 7)
    return d


@pytest.mark.parametrize("closest", ["open3d", "numpy"])
def test_spot_depth7_labels_agree(spot7, closest):
    out = spot7 / f"py-{closest}"
    py(SPOT, out, 7, closest)
    a = agreement.compare(str(spot7 / "rs"), str(out))
    # The same octree: the same lattice points, and the same level for each.
    assert a["rows_a"] > 100_000
    assert a["common"] == a["rows_a"] == a["rows_b"], a
    assert a["level_agreement"] == 1.0, a
    assert a["label_agreement"] >= 0.999, a
    assert a["sdf_within_tol"] >= 0.999, a
    # Every label occurs: inside, outside and null are all compared, not only null.
    assert all(a["confusion_a_rows_b_cols"][c][c] > 10_000 for c in range(3)), a
    if closest == "numpy":
        # The pure numpy variant does the same float64 arithmetic as gen-dataset: every label
        # and every distance (to float32 rounding) must be the same. A sign rule that uses the
        # face normal instead of the pseudo-normal of the closest feature fails here.
        assert a["label_disagreements"] == 0, a
        assert a["sdf_max_abs_diff"] <= 1e-6, a


def test_open_garment_depth6_exact_variant_agrees(tmp_path):
    # A single-sheet garment (quads, open boundaries): boundary edges and vertices take the
    # fallback pseudo-normals; the pure numpy local rule must match gen-dataset exactly.
    gen_dataset(GARMENT, tmp_path / "rs", 6)
    py(GARMENT, tmp_path / "py", 6, "numpy")
    a = agreement.compare(str(tmp_path / "rs"), str(tmp_path / "py"))
    assert a["common"] == a["rows_a"] == a["rows_b"], a
    assert a["label_disagreements"] == 0, a
    assert a["sdf_max_abs_diff"] <= 1e-6, a


def test_bad_input_is_reported_with_the_file(tmp_path):
    bad = tmp_path / "broken.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    p = subprocess.run([sys.executable, os.path.join(HERE, "py3psdf.py"), "-i", str(bad), "-o",
                        str(tmp_path / "o"), "--depth", "3"], capture_output=True, text=True)
    assert p.returncode != 0
    assert "broken.obj" in p.stderr


def one(*xs):
    return tuple(np.asarray([x], dtype=np.float64) for x in xs)


def test_tri_box_touching_counts_and_separation():
    lo, hi = one([0.0, 0.0, 0.0], [1.0, 1.0, 1.0])

    def hit(a, b, c):
        return bool(py3psdf.tri_box(*one(a, b, c), lo, hi)[0])

    assert hit([0.5, 0.2, 0.2], [0.6, 0.3, 0.2], [0.5, 0.3, 0.4])
    assert not hit([1.5, 0.2, 0.2], [1.6, 0.3, 0.2], [1.5, 0.3, 0.4])
    assert hit([1.0, 0.2, 0.2], [1.0, 0.8, 0.2], [1.0, 0.5, 0.8])  # on a face
    assert hit([1.0, 1.0, 1.0], [2.0, 1.0, 1.0], [1.0, 2.0, 1.0])  # at a corner
    assert not hit([1 + 1e-9, 0.2, 0.2], [1 + 1e-9, 0.8, 0.2], [1 + 1e-9, 0.5, 0.8])
    assert hit([-10, -10, 0.5], [10, -10, 0.5], [0, 10, 0.5])  # no vertex inside
    assert not hit([3.1, 0, 0], [0, 3.1, 0], [0, 0, 3.1])  # plane misses the corner
    assert hit([3.0, 0, 0], [0, 3.0, 0], [0, 0, 3.0])  # plane touches the corner
    assert not hit([1.5, 0.6, -1.0], [0.6, 1.5, -1.0], [1.05, 1.05, 2.0])  # edge-cross axis


def test_closest_point_matches_dense_sampling_and_features():
    rng = np.random.default_rng(7)
    a, b, c = (np.array(x, dtype=float) for x in ([0.1, -0.3, 0.2], [0.9, 0.1, -0.4], [-0.2, 0.8, 0.5]))
    p = rng.uniform(-1.5, 1.5, size=(40, 3))
    q, d2, kind, _ = py3psdf.closest_on_triangles(p, *(np.repeat(x[None], 40, 0) for x in (a, b, c)))
    u, v = np.meshgrid(np.linspace(0, 1, 301), np.linspace(0, 1, 301))
    keep = u + v <= 1
    s = a + np.outer(u[keep], b - a) + np.outer(v[keep], c - a)
    brute = ((p[:, None, :] - s[None]) ** 2).sum(-1).min(1)
    assert np.all(d2 <= brute + 1e-12)
    assert np.all(np.sqrt(brute) - np.sqrt(d2) < 5e-3)
    assert np.allclose(((p - q) ** 2).sum(1), d2)
    assert set(kind.tolist()) == {0, 1, 2}  # vertices, edges and the face are all reached
