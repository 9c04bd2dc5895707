"""Projects a shape's labelled points into one of its rendered views and writes an overlay.

The cameras of ``views/`` (``--views``) are OpenCV pinhole cameras in the labels' own frame,
so a lattice corner ``X`` of ``points/`` is seen at ``z (u, v, 1) = K (R X + t)``: this draws
points drawn from the shape's labels (inside blue, outside yellow, null grey) over the view
(composited on white), enlarged ``--scale`` times::

    gen-dataset --depth 6 --views 4 --view-size 137 -o svr
    python python/examples/project_points.py svr -o overlay.png --view 0 --points 3000

``--visible`` keeps only the points not hidden by the surface (in front of the depth map's
surface, or where nothing is seen; needs the depth map). Needs numpy, pyarrow and Pillow to
decode the views (``gen_dataset.views``); the overlay is written with Pillow when it is
installed, else by a small numpy PNG writer (``--writer`` chooses).
"""

import argparse
import struct
import sys
import zlib

import numpy as np

import gen_dataset as gd
from gen_dataset.views import project

#: Colours of the labels 0 (inside), 1 (outside), 2 (null).
COLOURS = np.array([[40, 90, 200], [245, 200, 80], [150, 150, 150]], dtype=np.uint8)


def write_png_numpy(path, rgb):
    """Writes an (H, W, 3) uint8 image as an 8-bit RGB PNG with zlib alone."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))   # filter 0 on every row

    def chunk(kind, data):
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n")
        f.write(chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)))
        f.write(chunk(b"IDAT", zlib.compress(raw, 6)))
        f.write(chunk(b"IEND", b""))


def write_png(path, rgb, writer="auto"):
    """Writes ``rgb`` with Pillow (``auto`` when it is installed) or :func:`write_png_numpy`."""
    if writer in ("auto", "pillow"):
        try:
            from PIL import Image
        except ImportError:
            if writer == "pillow":
                raise
        else:
            Image.fromarray(rgb, "RGB").save(path)
            return "pillow"
    write_png_numpy(path, rgb)
    return "numpy"


def overlay(image, uv, labels, scale=4, radius=1):
    """The RGBA view composited on white, enlarged ``scale`` times (nearest), with a dot of
    ``radius`` enlarged pixels in its label's colour at each projected point ``uv`` (pixel
    centres at integers). Returns the picture and the enlarged pixel of each point drawn
    (-1 for points outside the image)."""
    a = image[..., 3:4].astype(np.float32) / 255.0
    base = image[..., :3].astype(np.float32) * a + 255.0 * (1.0 - a)
    pic = np.repeat(np.repeat(np.rint(base).astype(np.uint8), scale, 0), scale, 1)
    h, w = pic.shape[:2]
    px = np.rint((uv + 0.5) * scale - 0.5).astype(np.int64)
    inside = (px[:, 0] >= 0) & (px[:, 0] < w) & (px[:, 1] >= 0) & (px[:, 1] < h)
    for (x, y), lab in zip(px[inside], labels[inside]):
        pic[max(0, y - radius):y + radius + 1, max(0, x - radius):x + radius + 1] = COLOURS[lab]
    px[~inside] = -1
    return pic, px


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("dataset", help="a gen-dataset output folder made with --views")
    ap.add_argument("-o", "--output", required=True, help="the overlay PNG to write")
    ap.add_argument("--shape", help="shape id (default: the first shape)")
    ap.add_argument("--view", type=int, default=0, help="view index [0]")
    ap.add_argument("--points", type=int, default=2000, help="points drawn [2000]")
    ap.add_argument("--balance", default="label", help="'label' (a third each) or 'uniform'")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--scale", type=int, default=4, help="enlargement of the view [4]")
    ap.add_argument("--visible", action="store_true",
                    help="only points the surface does not hide (needs the depth map)")
    ap.add_argument("--writer", choices=("auto", "pillow", "numpy"), default="auto")
    a = ap.parse_args(argv)

    ds = gd.open(a.dataset)
    shape = ds.shape(a.shape) if a.shape else ds.shapes[0]
    v = ds.views(shape)
    rows = np.nonzero(v["view"] == a.view)[0]
    if len(rows) != 1 or "image" not in v:
        sys.exit(f"{a.dataset}: shape {shape.shape_id!r} has no RGBA view {a.view}")
    r = int(rows[0])
    balance = None if a.balance == "uniform" else a.balance
    pts = ds.sample(shape, a.points, balance=balance, seed=a.seed, fields=("xyz", "label"))
    uvz = project(pts["xyz"].astype(np.float64), v["K"][r], v["Rt"][r])
    keep = np.ones(len(uvz), dtype=bool)
    if a.visible:
        if "depth" not in v:
            sys.exit(f"{a.dataset}: --visible needs the depth map (--view-maps rgb,depth)")
        d = v["depth"][r]
        u, w = np.rint(uvz[:, 0]).astype(int), np.rint(uvz[:, 1]).astype(int)
        ok = (u >= 0) & (u < d.shape[1]) & (w >= 0) & (w < d.shape[0])
        seen = np.zeros(len(uvz))
        seen[ok] = d[w[ok], u[ok]]
        keep = (seen == 0) | (uvz[:, 2] <= seen + 0.01)
    pic, px = overlay(v["image"][r], uvz[keep, :2], pts["label"][keep], scale=a.scale)
    how = write_png(a.output, pic, a.writer)
    drawn = int((px[:, 0] >= 0).sum())
    print(f"{a.output}: {shape.shape_id} view {a.view}, {drawn} of {a.points} points in the "
          f"image ({pic.shape[1]}x{pic.shape[0]}, written with {how})")


if __name__ == "__main__":
    main()
