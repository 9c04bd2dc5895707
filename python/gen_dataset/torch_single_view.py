"""PyTorch side of single-view reconstruction: a map-style dataset of
:class:`gen_dataset.single_view.ViewItems`."""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

from .dataset import Dataset, PathLike
from .loader import CACHE_BYTES, ITEM_FIELDS
from .sampling import Balance
from .single_view import VIEW_CACHE_BYTES, ViewItems
from .torch_items import ItemsMap


class SingleView(ItemsMap):
    """One item per ``(shape, view)`` of a dataset made with ``--views``: item ``i`` is view
    ``i % V`` of shape ``i // V`` (``V`` views per shape), as tensors.

    ``image`` (4, H, W) float32 in [0, 1] (RGBA; with ``background`` RGB over it, 3
    channels), ``K`` (3, 3) and ``Rt`` (3, 4) float32 (OpenCV, world-to-camera, in the labels'
    frame), ``points`` query points drawn from the shape's labels as
    :class:`~gen_dataset.torch.ShapePointsMap` draws them (``xyz`` (points, 3) float32,
    ``sdf`` float32, ``label`` int64, other ``fields``) with ``index`` (their rows), ``uv``
    (points, 2) and ``z`` with ``pixels=True``, ``depth`` / ``normal`` maps when in ``maps``,
    and ``shape_index``, ``shape_id``, ``category``, ``view``. Points depend only on ``(seed,
    epoch, shape.index, view)``: call :meth:`set_epoch` each epoch (the epoch is shared with
    the workers, also persistent ones). See :mod:`gen_dataset.single_view`.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 2048,
                 balance: Balance = "label", seed: int = 0, fields: Sequence[str] = ITEM_FIELDS,
                 sdf_fill: Optional[float] = None, maps: Sequence[str] = ("image",),
                 background: Any = None, pixels: bool = False,
                 cache_bytes: int = CACHE_BYTES, view_cache_bytes: int = VIEW_CACHE_BYTES):
        super().__init__()
        self.items = ViewItems(dataset, points, balance, seed, fields, sdf_fill, maps,
                               background, pixels, cache_bytes, view_cache_bytes)
