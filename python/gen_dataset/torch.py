"""PyTorch datasets of per-shape point draws (needs ``torch``); the logic is in
:mod:`gen_dataset.loader`, which needs no torch.

An item is one shape: ``points`` points drawn with :func:`gen_dataset.sampling.sample`, as
``xyz`` (n, 3) float32, ``sdf`` (n,) float32 (NaN for null points unless ``sdf_fill``),
``label`` (n,) int64, any other requested field (``ijk`` int32, ``level``/``surface`` uint8,
``mask`` bool), plus ``shape_index`` (the global index), ``shape_id``, ``category`` (an
int, ``shape.category_index``) and ``draw``. A ``DataLoader`` with ``batch_size=B`` stacks them
into (B, n, 3) batches: N points per shape per step, as 3PSDF trains.

- :class:`ShapePoints` (iterable): shapes dealt over ranks x workers, the same number of items
  for every reader (``even``), a shared epoch (``persistent_workers=True`` works), a warning
  when an epoch repeats without ``set_epoch``, several draws per read (``draws``).
- :class:`ShapePointsMap` (map-style, ``len`` and ``[i]``): for ``DistributedSampler``,
  Lightning, or any sampler; :class:`ShapeSampler` is a ``DistributedSampler`` whose
  ``set_epoch`` also sets the dataset's.
- :class:`ShapeSamples` (iterable) and :class:`ShapeSamplesMap` (map-style): query points of
  the samples table with their targets, dealt and seeded as the two above, and
  :func:`collate_samples`, which batches them and masks what a shape lacks.
- :class:`PointCloudCompletion` (point-cloud completion) and :class:`SingleView` (single-view
  reconstruction: a rendered view, its camera and query points) are map-style too.
"""

from __future__ import annotations

from typing import Any, Optional, Sequence, Union

from torch.utils.data import DistributedSampler

from .dataset import Dataset, PathLike
from .loader import CACHE_BYTES, ITEM_FIELDS, PointItems, PointStream
from .sampling import Balance
from .torch_items import ItemsMap, StreamDataset


class ShapePoints(StreamDataset):
    """Iterates over a dataset's shapes once per epoch (``draws`` items each), as
    :class:`gen_dataset.loader.PointStream` does.

    Shapes are dealt out over ``world_size`` ranks x DataLoader workers without overlap (whole
    shards when there are at least as many shards as readers, single shapes otherwise;
    ``partition`` forces one). ``even="pad"`` (default) gives every reader the same number of
    items by repeating a few shapes (a repeat yields the shape's next draws, numbered from
    ``draws`` on, not a copy), ``"drop"`` leaves the extra shapes out, ``None`` yields
    each exactly once with unequal counts. ``rank`` / ``world_size`` default to the
    initialised ``torch.distributed`` group, else RANK / WORLD_SIZE.

    Call :meth:`set_epoch` before each epoch: the epoch is shared with the workers (also
    persistent ones), and starting an epoch again without it warns. Points depend only on
    ``(seed, epoch, shape.index, draw)``, never on the number of workers.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 16384,
                 balance: Balance = "label", seed: int = 0, shuffle: bool = True,
                 partition: str = "auto", even: Optional[str] = "pad",
                 rank: Optional[int] = None, world_size: Optional[int] = None,
                 fields: Sequence[str] = ITEM_FIELDS, sdf_fill: Optional[float] = None,
                 draws: int = 1, window: int = 8, cache_bytes: int = CACHE_BYTES):
        super().__init__()
        self.stream = PointStream(dataset, points, balance, seed, shuffle, partition, even,
                                  rank, world_size, fields, sdf_fill, draws, window, cache_bytes)
        self.stream.name = type(self).__name__



class ShapePointsMap(ItemsMap):
    """Map-style: ``len(data)`` = shapes x ``draws``; ``data[i]`` is draw ``i // n`` of shape
    ``i % n`` in the epoch last set (:class:`gen_dataset.loader.PointItems`).

    Use it with ``DistributedSampler`` (or :class:`ShapeSampler`, whose ``set_epoch`` sets
    this dataset's epoch too); with a plain sampler call :meth:`set_epoch` each epoch.
    """

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 16384,
                 balance: Balance = "label", seed: int = 0, fields: Sequence[str] = ITEM_FIELDS,
                 sdf_fill: Optional[float] = None, draws: int = 1,
                 cache_bytes: int = CACHE_BYTES):
        self.items = PointItems(dataset, points, balance, seed, fields, sdf_fill, draws,
                                cache_bytes)


class ShapeSampler(DistributedSampler):
    """A ``DistributedSampler`` over a :class:`ShapePointsMap` (or any dataset with
    ``set_epoch``: :class:`ShapeSamplesMap`, :class:`SingleView`,
    :class:`PointCloudCompletion`) whose ``set_epoch`` also sets the dataset's epoch
    (Lightning and most loops call only the sampler's)."""

    def __init__(self, dataset: ShapePointsMap, **kwargs: Any):
        super().__init__(dataset, **kwargs)
        self.points_dataset = dataset

    def set_epoch(self, epoch: int) -> None:
        super().set_epoch(epoch)
        self.points_dataset.set_epoch(epoch)


# Point-cloud completion (surface clouds, query samples): a map-style dataset.
from .torch_completion import PointCloudCompletion  # noqa: E402,F401
# The samples table's query points and their targets (NDF, IF-Net, OccNet, DeepSDF).
from .torch_samples import ShapeSamples, ShapeSamplesMap, collate_samples  # noqa: E402,F401
# Single-view reconstruction (rendered views, cameras, query points): a map-style dataset.
from .torch_single_view import SingleView  # noqa: E402,F401
