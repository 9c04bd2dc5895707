"""PyTorch side of the samples table's items (NDF, IF-Net, OccNet, DeepSDF): the datasets of
:mod:`gen_dataset.sample_items` as tensors, and a collate function that masks what a shape
lacks."""

from __future__ import annotations

from typing import Any, Dict, Iterator, Optional, Sequence, Union

import torch
from torch.utils.data import IterableDataset, get_worker_info

from .dataset import Dataset, PathLike
from .loader import CACHE_BYTES
from .sample_items import SAMPLE_ITEM_FIELDS, SampleItems, SampleStream, Sets
from .sample_items import collate_samples as collate_arrays
from .torch_items import ItemsMap, to_torch


class ShapeSamples(IterableDataset):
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

    dataset = property(lambda self: self.stream.dataset, doc="The dataset view it reads.")
    sets = property(lambda self: self.stream.sets, doc="The chosen sets (``set`` indexes it).")
    rank = property(lambda self: self.stream.rank, doc="This process's rank.")
    world_size = property(lambda self: self.stream.world_size, doc="The number of ranks.")
    epoch = property(lambda self: self.stream.epoch, doc="The epoch last set.")

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch: its shape order and its points (in every worker)."""
        self.stream.set_epoch(epoch)

    def indices(self, worker: int = 0, num_workers: int = 1) -> list:
        """Positions (in the dataset view) of the shapes one worker of this rank reads."""
        return self.stream.shapes_of(worker, num_workers)

    def steps(self, batch_size: int, num_workers: int = 0, drop_last: bool = False) -> int:
        """Batches per epoch of this rank's ``DataLoader(batch_size, num_workers)``."""
        return self.stream.steps(batch_size, max(1, num_workers), drop_last)

    def __iter__(self) -> Iterator[Dict[str, Any]]:
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        for item in self.stream.items(worker, workers):
            yield to_torch(item)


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
