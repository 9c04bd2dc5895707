"""python/examples/project_points.py: runs on a generated dataset and writes a PNG whose
pixels show the labels' colours exactly where the sampled points project."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gen_dataset as gd
from gen_dataset.views import project

PIL = pytest.importorskip("PIL.Image")
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "project_points.py"
sys.path.insert(0, str(EXAMPLE.parent))
import project_points  # noqa: E402


@pytest.mark.parametrize("writer", ["pillow", "numpy"])
def test_the_overlay_shows_the_points_where_they_project(svr, tmp_path, writer):
    out = tmp_path / f"overlay_{writer}.png"
    shape = gd.open(svr).shapes[1]
    r = subprocess.run([sys.executable, str(EXAMPLE), str(svr), "-o", str(out), "--shape",
                        shape.shape_id, "--view", "2", "--points", "300", "--seed", "5",
                        "--scale", "4", "--writer", writer], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert f"written with {writer}" in r.stdout
    with PIL.open(out) as im:
        assert im.format == "PNG" and im.size == (64 * 4, 64 * 4)
        pic = np.array(im.convert("RGB"))
    # The same points, projected here.
    ds = gd.open(svr)
    pts = ds.sample(shape, 300, balance="label", seed=5, fields=("xyz", "label"))
    v = ds.views(shape)
    row = int(np.nonzero(v["view"] == 2)[0][0])
    uv = project(pts["xyz"].astype(np.float64), v["K"][row], v["Rt"][row])[:, :2]
    px = np.rint((uv + 0.5) * 4 - 0.5).astype(int)
    inside = (px >= 0).all(axis=1) & (px < 256).all(axis=1)
    assert inside.sum() > 100
    colours = project_points.COLOURS
    at = pic[px[inside, 1], px[inside, 0]]
    is_label = (at[:, None, :] == colours[None, :, :]).all(axis=-1)
    assert is_label.any(axis=1).all(), "every projected point is drawn"
    for lab in np.unique(pts["label"][inside]):
        assert (at == colours[lab]).all(axis=1).any(), f"label {lab} is drawn"
    # Away from every point the picture is the view over white, enlarged.
    a = v["image"][row][..., 3:4].astype(np.float32) / 255
    base = np.rint(v["image"][row][..., :3] * a + 255 * (1 - a)).astype(np.uint8)
    base = np.repeat(np.repeat(base, 4, 0), 4, 1)
    far = np.ones((256, 256), dtype=bool)
    for x, y in px[inside]:
        far[max(0, y - 2):y + 3, max(0, x - 2):x + 3] = False
    assert far.sum() > 1000 and np.array_equal(pic[far], base[far])
    assert (pic[~far] != base[~far]).any()


def test_the_numpy_writer_round_trips_through_pillow(tmp_path):
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, size=(7, 5, 3), dtype=np.uint8)
    project_points.write_png_numpy(tmp_path / "x.png", rgb)
    with PIL.open(tmp_path / "x.png") as im:
        assert np.array_equal(np.array(im), rgb)
