"""PyTorch side: an iterable dataset of per-shape point samples (needs ``torch``).

Each item is one shape: ``n`` points drawn with :func:`gen_dataset.sampling.sample`, as
``xyz`` (n, 3) float32, ``sdf`` (n,) float32 (NaN for null points), ``label`` (n,) int64,
plus ``shape_id`` and ``shape_index``. A ``DataLoader`` with ``batch_size=B`` stacks them into
(B, n, 3) batches: N points per shape per step, as 3PSDF trains.
"""

from __future__ import annotations

from typing import Any, Dict, Iterator, Optional, Union

import torch
from torch.utils.data import IterableDataset, get_worker_info

from .dataset import Dataset, PathLike
from .sampling import Balance
from .split import assign, distributed_rank


class ShapePoints(IterableDataset):
    """Iterates over a dataset's shapes once per epoch, yielding ``points`` samples of each.

    Shapes are dealt out over ``world_size`` ranks x DataLoader workers without overlap (whole
    shards when there are at least as many shards as readers, single shapes otherwise; see
    :func:`gen_dataset.split.assign`). ``rank`` / ``world_size`` default to the initialised
    ``torch.distributed`` group, else the RANK / WORLD_SIZE environment variables.

    Call :meth:`set_epoch` before each epoch (as with ``DistributedSampler``): the shape
    order and the drawn points depend only on ``(seed, epoch, shape)``, never on the number
    of workers. With ``persistent_workers=True`` the workers keep the epoch they started
    with, so leave it off or build a new loader per epoch.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 16384,
                 balance: Balance = "label", seed: int = 0, shuffle: bool = True,
                 split: str = "auto", rank: Optional[int] = None,
                 world_size: Optional[int] = None, xyz: bool = False):
        super().__init__()
        self.dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
        self.points = int(points)
        self.balance = balance
        self.seed = int(seed)
        self.shuffle = shuffle
        self.split = split
        self.xyz = xyz
        if (rank is None) != (world_size is None):
            raise ValueError("give both rank and world_size, or neither")
        self.rank, self.world_size = (rank, world_size) if rank is not None else distributed_rank()
        if not 0 <= self.rank < self.world_size:
            raise ValueError(f"rank {self.rank} is not in 0..{self.world_size}")
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch: its shape order and its samples."""
        self.epoch = int(epoch)

    def indices(self, worker: int = 0, num_workers: int = 1) -> list:
        """Indices of the shapes one worker of this rank yields this epoch."""
        return assign(self.dataset.shapes, self.rank * num_workers + worker,
                      self.world_size * num_workers, seed=self.seed, epoch=self.epoch,
                      shuffle=self.shuffle, split=self.split)

    def __iter__(self) -> Iterator[Dict[str, Any]]:
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        for n in self.indices(worker, workers):
            shape = self.dataset.shapes[n]
            s = self.dataset.sample(shape, self.points, balance=self.balance,
                                    seed=[self.seed, self.epoch, n], xyz=self.xyz)
            yield {
                "xyz": torch.from_numpy(s["xyz"]),
                "sdf": torch.from_numpy(s["sdf"]),
                "label": torch.from_numpy(s["label"].astype("int64")),
                "shape_id": shape.shape_id,
                "shape_index": n,
            }


# Point-cloud completion (surface clouds, query samples): a map-style dataset.
from .torch_completion import PointCloudCompletion  # noqa: E402,F401
