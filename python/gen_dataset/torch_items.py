"""Tensors from the torch-free items: :func:`to_torch` and :class:`ItemsMap`, the map-style
base of the PyTorch datasets (needs ``torch``)."""

from __future__ import annotations

from typing import Any, Dict

import numpy as np
import torch
from torch.utils.data import Dataset as TorchDataset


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
