"""views/ (--views): decoding with Pillow and Hugging Face datasets, ds.views, and cameras that
project the labelled lattice points onto the pixels where they are seen."""

import glob

import numpy as np
import pytest

import gen_dataset as gd
from gen_dataset.views import project, unproject
from conftest import generate

PIL = pytest.importorskip("PIL.Image")


@pytest.fixture(scope="session")
def rendered(tmp_path_factory):
    return generate(tmp_path_factory.mktemp("views") / "out", "--depth", "5", "--xyz",
                    "--views", "3", "--view-size", "48", "--view-maps", "rgb,depth,normal")


def test_views_decode_with_pillow_and_give_cameras(rendered):
    ds = gd.open(rendered)
    shape = ds.shapes[0]
    v = ds.views(shape)
    assert v["image"].shape == (3, 48, 48, 4) and v["image"].dtype == np.uint8
    assert v["depth"].shape == (3, 48, 48) and v["normal"].shape == (3, 48, 48, 3)
    assert v["K"].shape == (3, 3, 3) and v["Rt"].shape == (3, 3, 4)
    seen = v["image"][..., 3] > 0
    assert seen.any() and (seen == (v["depth"] > 0)).all()
    n = np.linalg.norm(v["normal"][seen], axis=-1)
    assert np.allclose(n, 1.0, atol=0.02)
    # Depth unprojected and projected again lands on its own pixel.
    for i in range(3):
        pts = unproject(v["depth"][i], v["K"][i], v["Rt"][i])
        uvz = project(pts, v["K"][i], v["Rt"][i])
        vv, uu = np.nonzero(v["depth"][i] > 0)
        assert np.allclose(uvz[:, 0], uu, atol=1e-6) and np.allclose(uvz[:, 1], vv, atol=1e-6)


def test_views_read_only_the_maps_asked_for(rendered):
    ds = gd.open(rendered)
    full = ds.views(0)
    depth = ds.views(0, maps=("depth",))
    assert "depth" in depth and "image" not in depth and "normal" not in depth
    assert np.array_equal(depth["depth"], full["depth"]) and np.array_equal(depth["K"], full["K"])
    png = ds.views(0, decode=False, maps=["image", "normal"])
    assert set(k for k in png if k.endswith("_png")) == {"image_png", "normal_png"}
    with pytest.raises(ValueError, match="unknown map"):
        ds.views(0, maps=("rgb",))


def test_labelled_points_project_into_the_silhouette(rendered):
    """The example: lattice corners labelled inside project onto pixels of the shape."""
    ds = gd.open(rendered)
    shape = ds.shapes[0]
    t = ds.read(shape)
    col = lambda c: t.column(c).to_numpy()  # noqa: E731
    xyz = np.stack([col("x"), col("y"), col("z")], axis=1).astype(np.float64)
    inside = col("label") == 0
    v = ds.views(shape)
    K, Rt, alpha = v["K"][0], v["Rt"][0], v["image"][0][..., 3]
    uvz = project(xyz[inside], K, Rt)
    u, w = np.rint(uvz[:, 0]).astype(int), np.rint(uvz[:, 1]).astype(int)
    ok = (u >= 0) & (u < 48) & (w >= 0) & (w < 48)
    assert ok.sum() > 10
    # An inside point is behind the surface along its ray: its pixel shows the shape (or
    # one next to it, for points within a pixel of the outline, where the pixel centre's
    # ray may just miss).
    pad = np.pad(alpha > 0, 1)
    near = np.zeros_like(alpha, dtype=bool)
    for dy in range(3):
        for dx in range(3):
            near |= pad[dy:dy + 48, dx:dx + 48]
    assert near[w[ok], u[ok]].all()
    assert (alpha[w[ok], u[ok]] > 0).mean() > 0.9


def test_views_decode_with_hugging_face_datasets(rendered):
    datasets = pytest.importorskip("datasets")
    files = sorted(glob.glob(str(rendered / "views" / "*.parquet")))
    d = datasets.load_dataset("parquet", data_files=files, split="train")
    d = d.cast_column("image", datasets.Image())
    im = d[0]["image"]
    assert im.size == (48, 48) and im.mode == "RGBA"
