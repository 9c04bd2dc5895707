"""Tensors from the torch-free items: :func:`to_torch` and :class:`ItemsMap`, the map-style
base of the PyTorch datasets (needs ``torch``)."""

from __future__ import annotations

from typing import Any, Dict, Iterator

import numpy as np
import torch
from torch.utils.data import Dataset as TorchDataset
from torch.utils.data import IterableDataset, get_worker_info


def to_torch(item: Dict[str, Any]) -> Dict[str, Any]:
    """An item of :mod:`gen_dataset.loader` with its arrays as tensors (``label`` int64)."""
    out: Dict[str, Any] = {}
    for k, v in item.items():
        if not isinstance(v, np.ndarray):
            out[k] = v
        elif k == "label":
            out[k] = torch.from_numpy(v.astype(np.int64))
        elif v.dtype == np.uint16:
            out[k] = torch.from_numpy(v.astype(np.int32))
        else:
            out[k] = torch.from_numpy(v)
    return out


class ItemsMap(TorchDataset):
    """A map-style dataset over a torch-free item source ``self.items`` (its ``dataset``,
    ``epoch``, ``set_epoch``, length and items), yielding the items as tensors."""

    items: Any

    dataset = property(lambda self: self.items.dataset, doc="The dataset view it reads.")
    epoch = property(lambda self: self.items.epoch, doc="The epoch last set.")

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch of the points drawn (in every worker)."""
        self.items.set_epoch(epoch)

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, i: int) -> Dict[str, Any]:
        return to_torch(self.items[i])


class StreamDataset(IterableDataset):
    """The iterable base of the PyTorch datasets over a torch-free stream ``self.stream``
    (:class:`gen_dataset.loader.PointStream`, :class:`gen_dataset.sample_items.SampleStream`):
    its dataset, rank, epoch and steps, and its items as tensors, dealt to this DataLoader
    worker."""

    stream: Any

    dataset = property(lambda self: self.stream.dataset, doc="The dataset view it reads.")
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
