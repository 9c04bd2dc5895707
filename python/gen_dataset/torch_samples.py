"""PyTorch side of the samples table's items (NDF, IF-Net, OccNet, DeepSDF): the datasets of
:mod:`gen_dataset.sample_items` as tensors, and a collate function that masks what a shape
lacks."""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Union

import torch

from .dataset import Dataset, PathLike
from .loader import CACHE_BYTES
from .sample_items import SAMPLE_ITEM_FIELDS, SampleItems, SampleStream, Sets
from .sample_items import collate_samples as collate_arrays
from .torch_items import ItemsMap, StreamDataset, to_torch


class ShapeSamples(StreamDataset):
    """Iterates over a dataset's shapes once per epoch (``draws`` items each): ``points``
    query points of the samples table's ``sets`` with their targets, dealt over ranks x
    DataLoader workers exactly as :class:`~gen_dataset.torch.ShapePoints` deals its items
    (``shuffle``, ``partition``, ``even``, ``rank``, ``world_size``, ``window``; a shape
    ``even="pad"`` repeats yields other draws).

    Items (tensors; :mod:`gen_dataset.sample_items` lists the fields): ``xyz`` (points, 3)
    float32, ``label`` int64, ``sdf``, ``udf``, ``occupancy`` (points,) float32 (NaN for open
    shapes) and ``occupancy_valid`` (bool), on request ``sigma`` and ``set``, plus
    ``shape_index`` (global), ``shape_id``, ``category`` and ``draw``. Every item has the same
    keys, so the default batching works; :func:`collate_samples` does the same and also
    batches items that lack a key. Call :meth:`set_epoch` before each epoch.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 2048,
                 sets: Sets = None, seed: int = 0, shuffle: bool = True,
                 partition: str = "auto", even: Optional[str] = "pad",
                 rank: Optional[int] = None, world_size: Optional[int] = None,
                 fields: Sequence[str] = SAMPLE_ITEM_FIELDS, sdf_fill: Optional[float] = None,
                 draws: int = 1, window: int = 8, cache_bytes: int = CACHE_BYTES):
        super().__init__()
        self.stream = SampleStream(dataset, points, sets, seed, shuffle, partition, even,
                                   rank, world_size, fields, sdf_fill, draws, window,
                                   cache_bytes)
        self.stream.name = type(self).__name__

    sets = property(lambda self: self.stream.sets, doc="The chosen sets (``set`` indexes it).")


class ShapeSamplesMap(ItemsMap):
    """Map-style: ``len(data)`` = shapes x ``draws``; ``data[i]`` is draw ``i // n`` of shape
    ``i % n`` in the epoch last set (:class:`gen_dataset.loader.SampleItems`), as tensors.
    For ``DistributedSampler`` (or :class:`~gen_dataset.torch.ShapeSampler`, whose
    ``set_epoch`` sets this dataset's epoch too)."""

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 2048,
                 sets: Sets = None, seed: int = 0, fields: Sequence[str] = SAMPLE_ITEM_FIELDS,
                 sdf_fill: Optional[float] = None, draws: int = 1,
                 cache_bytes: int = CACHE_BYTES):
        super().__init__()
        self.items = SampleItems(dataset, points, sets, seed, fields, sdf_fill, draws,
                                 cache_bytes)

    sets = property(lambda self: self.items.sets, doc="The chosen sets (``set`` indexes it).")


def collate_samples(items: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """A ``collate_fn``: :func:`gen_dataset.loader.collate_samples` on tensor items, giving
    tensors (``label`` int64; a key some items lack filled with NaN, with ``KEY_valid``)."""
    arrays = [{k: v.numpy() if isinstance(v, torch.Tensor) else v for k, v in it.items()}
              for it in items]
    return to_torch(collate_arrays(arrays))
