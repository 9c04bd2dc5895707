"""Items for single-view reconstruction (3PSDF's third task; DISN-style trainers): one
rendered view of a shape with its camera, and query points drawn from the shape's labels.

An item is one ``(shape, view)`` pair of a dataset made with ``--views``:

- ``image`` (C, H, W) float32 in [0, 1]: RGBA (alpha = silhouette), or RGB composited over
  ``background``; ``K`` (3, 3) and ``Rt`` (3, 4) float32, the view's intrinsics and
  world-to-camera ``[R|t]`` (OpenCV, in the labels' frame: ``z (u, v, 1) = K (R X + t)``);
  optionally ``depth`` (H, W) float32 and ``normal`` (3, H, W) float32 maps;
- ``points`` query points drawn from the shape's labelled corners exactly as the point
  loaders draw them (:meth:`gen_dataset.arrays.ShapeArrays.draw`, ``balance``, ``fields``,
  ``sdf_fill``), seeded from ``(seed, epoch, shape.index, view)``, with ``index`` (their row
  numbers in the shape's points rows);
- with ``pixels=True``, ``uv`` (points, 2) float32: where each query point projects in the
  image (pixel centres at integers, so ``2 * uv / (W - 1) - 1`` is ``grid_sample``'s
  coordinate with ``align_corners=True``) and ``z`` (points,) its depth along the optical
  axis;
- ``shape_index`` (global), ``shape_id``, ``category`` (``shape.category_index``), ``view``.

numpy only; :class:`gen_dataset.torch.SingleView` wraps it for PyTorch.
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from .arrays import check_fields
from .dataset import Dataset, DatasetError, PathLike
from .loader import CACHE_BYTES, ITEM_FIELDS, EpochClock, ShapeCache
from .sampling import Balance, label_weights
from .views import DEPTH_SCALE, MAPS, _png, project

#: Default bound of the cache of encoded views (PNG bytes) per reader: 64 MiB.
VIEW_CACHE_BYTES = 64 << 20


def _background(background: Any) -> Optional[np.ndarray]:
    if background is None:
        return None
    b = np.asarray(background, dtype=np.float32).reshape(-1)
    if b.size == 1:
        b = np.repeat(b, 3)
    if b.size != 3 or not np.all((b >= 0) & (b <= 1)):
        raise ValueError(f"background={background!r}: one grey level or RGB, each in [0, 1]")
    return b


def image_chw(rgba: np.ndarray, background: Optional[np.ndarray] = None) -> np.ndarray:
    """An (H, W, 4) uint8 RGBA image as (C, H, W) float32 in [0, 1]: RGBA, or RGB composited
    over ``background`` (3 values) with the alpha channel."""
    x = rgba.astype(np.float32) / np.float32(255.0)
    if background is not None:
        a = x[..., 3:4]
        x = x[..., :3] * a + background * (np.float32(1.0) - a)
    return np.ascontiguousarray(x.transpose(2, 0, 1))


class ViewCache:
    """A reader's shapes' encoded views (PNG bytes and cameras) of the maps ``maps`` only
    (the other map columns are not read), bounded in bytes, least recently used first out;
    copies (pickled into a worker) start empty."""

    def __init__(self, dataset: Dataset, max_bytes: int = VIEW_CACHE_BYTES,
                 maps: Sequence[str] = MAPS):
        self.dataset = dataset
        self.max_bytes = int(max_bytes)
        self.maps = tuple(maps)
        self._items: "OrderedDict[int, Tuple[Dict[str, Any], int]]" = OrderedDict()
        self.nbytes = 0

    def get(self, position: int) -> Dict[str, Any]:
        """The undecoded views of the shape at ``position`` of the view (``ds.views(s,
        decode=False)``)."""
        shape = self.dataset.shapes[position]
        hit = self._items.get(shape.index)
        if hit is not None:
            self._items.move_to_end(shape.index)
            return hit[0]
        v = self.dataset.views(shape, decode=False, maps=self.maps)
        size = sum(len(b) for k in self.maps for b in v.get(f"{k}_png", ()) if b is not None)
        if size <= self.max_bytes:
            while self._items and self.nbytes + size > self.max_bytes:
                _, (_, old) = self._items.popitem(last=False)
                self.nbytes -= old
            self._items[shape.index] = (v, size)
            self.nbytes += size
        return v

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_items=OrderedDict(), nbytes=0)
        return state


class ViewItems:
    """Map-style single-view items: ``len(items)`` is shapes x views per shape; item ``i`` is
    view ``i % V`` of the shape at position ``i // V`` of the dataset view (``V`` views per
    shape, as the dataset was generated), in the epoch last set.

    ``points`` query points per item (``balance``, ``fields`` and ``sdf_fill`` as in
    :class:`gen_dataset.loader.PointItems`); ``maps`` the maps decoded (any of ``image``,
    ``depth``, ``normal``; each must be stored); ``background`` None keeps RGBA (4 channels),
    a grey level or RGB triple composites RGB over it (3 channels, e.g. 1.0: white, as
    3D-R2N2 shows its renderings); ``pixels`` adds ``uv`` and ``z``. Points depend only on
    ``(seed, epoch, shape.index, view)``: call :meth:`set_epoch` each epoch for fresh ones.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 2048,
                 balance: Balance = "label", seed: int = 0, fields: Sequence[str] = ITEM_FIELDS,
                 sdf_fill: Optional[float] = None, maps: Sequence[str] = ("image",),
                 background: Any = None, pixels: bool = False,
                 cache_bytes: int = CACHE_BYTES, view_cache_bytes: int = VIEW_CACHE_BYTES):
        self.dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
        vp = self.dataset.params.get("views")
        if not vp:
            raise DatasetError(f"{self.dataset.root}: the dataset has no views "
                               "(generate with --views N)")
        self.views_per_shape = int(vp["count"])
        self.maps = tuple(maps)
        stored = {"image": "rgb", "depth": "depth", "normal": "normal"}
        for m in self.maps:
            if m not in stored:
                raise ValueError(f"unknown map {m!r}: the maps are {', '.join(MAPS)}")
            if not vp.get("maps", {}).get(stored[m]):
                raise DatasetError(f"{self.dataset.root}: the views have no {m} map "
                                   f"(generate with --view-maps including {stored[m]})")
        self.points = int(points)
        if self.points < 1:
            raise ValueError(f"points={points}: must be >= 1")
        label_weights(balance)                            # ValueError for a bad one, now
        self.balance, self.seed, self.sdf_fill = balance, int(seed), sdf_fill
        self.background = _background(background)
        self.pixels = bool(pixels)
        self.fields = check_fields(fields)
        cached = self.fields + (("xyz",) if pixels and "xyz" not in self.fields else ())
        self.cache = ShapeCache(self.dataset, cache_bytes, cached, balance)
        self.view_cache = ViewCache(self.dataset, view_cache_bytes, self.maps)
        self.clock = EpochClock()

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch of the points drawn (seen by DataLoader workers too)."""
        self.clock.set_epoch(epoch)

    @property
    def epoch(self) -> int:
        """The epoch last set."""
        return self.clock.epoch

    def __len__(self) -> int:
        return len(self.dataset) * self.views_per_shape

    def __getitem__(self, i: int) -> Dict[str, Any]:
        n = len(self)
        if not 0 <= i < n:
            raise IndexError(f"item {i} is not in 0..{n}")
        return self.item(i // self.views_per_shape, i % self.views_per_shape)

    def _row(self, position: int, view: int) -> Tuple[Dict[str, Any], int]:
        """The shape's undecoded views and the row of ``view`` in them."""
        v = self.view_cache.get(position)
        row = np.nonzero(v["view"] == view)[0]
        if len(row) != 1:
            s = self.dataset.shapes[position]
            raise DatasetError(f"{self.dataset.root}: shape {s.shape_id!r} has no view {view} "
                               f"(views {v['view'].tolist()})")
        return v, int(row[0])

    def camera(self, position: int, view: int) -> Tuple[np.ndarray, np.ndarray]:
        """``K`` (3, 3) and ``Rt`` (3, 4) float64 of a view of the shape at ``position``."""
        v, r = self._row(position, view)
        return v["K"][r], v["Rt"][r]

    def item(self, position: int, view: int, epoch: Optional[int] = None) -> Dict[str, Any]:
        """View ``view`` of the shape at ``position`` with its query points, in ``epoch``
        (default: the epoch last set)."""
        epoch = self.clock.epoch if epoch is None else int(epoch)
        v, r = self._row(position, view)
        K, Rt = v["K"][r], v["Rt"][r]
        arrays = self.cache.get(position)
        s = arrays.shape
        fields = self.fields + (("xyz",) if self.pixels and "xyz" not in self.fields else ())
        out: Dict[str, Any] = arrays.draw(self.points, self.balance,
                                          [self.seed, epoch, s.index, view], fields,
                                          self.sdf_fill)
        if "image" in self.maps:
            out["image"] = image_chw(_png(v["image_png"][r]), self.background)
        if "depth" in self.maps:
            out["depth"] = _png(v["depth_png"][r]).astype(np.float32) / np.float32(DEPTH_SCALE)
        if "normal" in self.maps:
            nm = _png(v["normal_png"][r])
            seen = nm.any(axis=-1, keepdims=True)
            nm = np.where(seen, nm.astype(np.float32) / 127.5 - 1.0, 0.0).astype(np.float32)
            out["normal"] = np.ascontiguousarray(nm.transpose(2, 0, 1))
        out["K"] = K.astype(np.float32)
        out["Rt"] = Rt.astype(np.float32)
        if self.pixels:
            uvz = project(out["xyz"].astype(np.float64), K, Rt)
            out["uv"] = uvz[:, :2].astype(np.float32)
            out["z"] = uvz[:, 2].astype(np.float32)
            if "xyz" not in self.fields:
                del out["xyz"]
        out.update(shape_index=s.index, shape_id=s.shape_id, category=s.category_index,
                   view=int(view))
        return out
