"""The per-shape table ``views/`` (``--views``): rendered images, depth, normals and cameras.

Cameras are in the OpenCV convention (x right, y down, z forward) in the normalised frame of
the labels: a point ``X`` is seen at pixel ``(u, v)`` with ``z * (u, v, 1) = K (R X + t)``,
pixel centres at integers. Decoding the PNG maps needs Pillow. See ``schemas/README.md``.
"""

from __future__ import annotations

import io
from typing import TYPE_CHECKING, Any, Dict, Optional, Sequence, Union

import numpy as np

from .errors import DatasetError
from .shapes import Shape
from .tables import _row_group

if TYPE_CHECKING:  # annotations only: gen_dataset.dataset imports this module
    from .dataset import Dataset

#: The maps a view may store, by column.
MAPS = ("image", "depth", "normal")

#: Depth PNG units per normalised unit (0: nothing seen).
DEPTH_SCALE = 10000.0


def _png(data: bytes) -> np.ndarray:
    try:
        from PIL import Image
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("decoding views needs Pillow (pip install pillow)") from e
    with Image.open(io.BytesIO(data)) as im:
        return np.array(im)


def views(ds: Dataset, shape: Union[int, str, Shape], decode: bool = True,
          maps: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """A shape's views: ``K`` (n, 3, 3) and ``Rt`` (n, 3, 4) float64 (world-to-camera,
    OpenCV), ``view`` (n,) and, for each map the dataset stores, ``image`` (n, H, W, 4) uint8
    RGBA (alpha: silhouette), ``depth`` (n, H, W) float32 along the optical axis in
    normalised units (0 where nothing is seen), ``normal`` (n, H, W, 3) float32 unit normals
    in the labels' frame (0 where nothing is seen). ``decode=False`` gives the PNG bytes
    instead (``image_png``, ``depth_png``, ``normal_png``). ``maps`` (any of ``image``,
    ``depth``, ``normal``; default all) are the only map columns read from the shard.
    """
    wanted = MAPS if maps is None else tuple(maps)
    for m in wanted:
        if m not in MAPS:
            raise ValueError(f"unknown map {m!r}: the maps are {', '.join(MAPS)}")
    s = ds.shape(shape)
    if not ds.params.get("views"):
        raise DatasetError(f"{ds.root}: the dataset has no views (generate with --views N)")
    t = _row_group(ds, s, "views", ["shape_id", "view", "k", "rt", *wanted])
    n = t.num_rows
    out: Dict[str, Any] = {
        "view": t.column("view").to_numpy(),
        "K": np.asarray(t.column("k").combine_chunks().flatten().to_numpy()).reshape(n, 3, 3),
        "Rt": np.asarray(t.column("rt").combine_chunks().flatten().to_numpy()).reshape(n, 3, 4),
    }
    for col in wanted:
        data = t.column(col).to_pylist()
        if not data or data[0] is None:
            continue
        if not decode:
            out[f"{col}_png"] = data
            continue
        arr = np.stack([_png(d) for d in data])
        if col == "depth":
            arr = arr.astype(np.float32) / np.float32(DEPTH_SCALE)
        elif col == "normal":
            seen = arr.any(axis=-1, keepdims=True)
            arr = np.where(seen, arr.astype(np.float32) / 127.5 - 1.0, 0.0).astype(np.float32)
        out[col] = arr
    return out


def project(points: np.ndarray, K: np.ndarray, Rt: np.ndarray) -> np.ndarray:
    """Pixel coordinates ``(u, v)`` and depth ``z`` of points (m, 3) of the normalised frame in
    one camera: (m, 3) as ``u, v, z`` (pixel centres at integers; round to index the image)."""
    cam = points @ Rt[:, :3].T + Rt[:, 3]
    uvw = cam @ K.T
    return np.concatenate([uvw[:, :2] / uvw[:, 2:3], cam[:, 2:3]], axis=1)


def unproject(depth: np.ndarray, K: np.ndarray, Rt: np.ndarray) -> np.ndarray:
    """The points (m, 3) of the normalised frame seen at the pixels of a depth map with depth."""
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(np.float64)
    cam = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
    return (cam - Rt[:, 3]) @ Rt[:, :3]
