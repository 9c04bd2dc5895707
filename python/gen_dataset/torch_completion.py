"""PyTorch side of point-cloud completion: a map-style dataset of :func:`completion_item`\\ s."""

from __future__ import annotations

from typing import Any, Dict, Optional, Union

import torch
from torch.utils.data import Dataset as TorchDataset

from .completion import completion_item
from .dataset import Dataset, PathLike


class PointCloudCompletion(TorchDataset):
    """Item ``i`` is shape ``i``: its ``cloud``-point surface cloud (and IF-Net's ``grid`` with
    ``voxels``), ``points`` query points of set ``queries`` and their targets, as tensors.

    ``xyz`` (points, 3) float32, ``label`` (points,) int64, ``sdf`` and ``udf`` (points,) float32,
    ``cloud`` (cloud, 3) float32, ``grid`` (voxels,)*3 float32 when asked for; ``occupancy``
    (points,) float32 for closed shapes and omitted for open ones (so default batching works on
    datasets of closed shapes; for mixed ones pass ``collate_fn=gen_dataset.torch.collate_samples``,
    which fills it with NaN and adds ``occupancy_valid``). ``shape_index`` is the global index
    (``shape.index``), also in a subset. The query rows depend only on ``(seed, epoch,
    shape.index)``, so a shape gets the same rows in a subset as in the whole dataset: call
    :meth:`set_epoch` before each epoch.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], cloud: Optional[int] = None,
                 queries: Optional[str] = None, points: Optional[int] = 50000, seed: int = 0,
                 voxels: Optional[int] = None):
        super().__init__()
        self.dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
        self.cloud, self.queries, self.points = cloud, queries, points
        self.seed, self.voxels, self.epoch = int(seed), voxels, 0

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch: its query rows."""
        self.epoch = int(epoch)

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, i: int) -> Dict[str, Any]:
        shape = self.dataset.shapes[i]
        item = completion_item(self.dataset, shape, cloud=self.cloud, queries=self.queries,
                               points=self.points, seed=[self.seed, self.epoch, shape.index],
                               voxels=self.voxels)
        out: Dict[str, Any] = {"shape_id": item["shape_id"], "shape_index": item["shape_index"]}
        for k in ("cloud", "xyz", "label", "sdf", "udf", "occupancy", "grid"):
            v = item.get(k)
            if v is not None:
                out[k] = torch.from_numpy(v if k != "grid" else v.astype("float32"))
        return out
