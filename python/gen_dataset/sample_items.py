"""Training items from the samples table (``--samples``), without torch: ``points`` query
points of one shape per item, drawn from chosen sets, with their targets (3PSDF's ``label``,
DeepSDF's ``sdf``, NDF's ``udf``, OccNet's and IF-Net's ``occupancy``), and
:func:`collate_samples`, which batches items and masks what a shape lacks.

:class:`SampleItems` (map-style) and :class:`SampleStream` (iterable, dealt over ranks x
workers) seed, shard, pad and count epochs exactly as :class:`~gen_dataset.loader.PointItems`
and :class:`~gen_dataset.loader.PointStream` do; ``gen_dataset.loader`` exports them.

An item's ``points`` points are split over the sets by their shares (largest remainder; a set
without rows passes its share on), drawn without replacement within a set while it has
enough rows, and shuffled together. Its keys, for ``fields`` (default ``xyz, label, sdf,
udf, occupancy``):

=================== ============== ==========================================================
key                 type           value
=================== ============== ==========================================================
``xyz``             (n, 3) float32 positions in the cube
``label``           (n,) uint8     3PSDF label: 0 inside, 1 outside, 2 null
``sdf``             (n,) float32   signed local distance; NaN for null unless ``sdf_fill``
``udf``             (n,) float32   unsigned distance to the whole mesh
``occupancy``       (n,) float32   1 inside, 0 outside; **NaN for every point of an open
                                   shape** (the table has none)
``occupancy_valid`` bool           with ``occupancy``: True for a closed shape
``sigma``           (n,) float32   the near-surface offset's standard deviation; NaN for
                                   points of the uniform and random sets
``set``             (n,) uint8     which set each point is from: an index into ``sets``
=================== ============== ==========================================================

plus ``shape_index`` (the global index), ``shape_id``, ``category`` and ``draw``. Every item
has the same keys and array shapes, so any batching that stacks works; the points depend
only on ``(seed, epoch, shape.index, draw)``.
"""

from __future__ import annotations

from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from .dataset import Dataset, DatasetError, PathLike
from .loader import CACHE_BYTES, ShapeCache, _Base, _MapItems, _Stream
from .sampling import _choose, split_counts
from .shapes import Shape
from .tables import resolve_set, sample_rows, sample_sets

#: Every field of a sample item, in the order they are returned.
SAMPLE_FIELDS = ("xyz", "label", "sdf", "udf", "occupancy", "sigma", "set")
#: Default fields of a sample item.
SAMPLE_ITEM_FIELDS = ("xyz", "label", "sdf", "udf", "occupancy")
#: The samples-table columns each field is made from.
_COLUMNS = {"xyz": ("x", "y", "z"), "label": ("label",), "sdf": ("sdf",), "udf": ("udf",),
            "occupancy": ("occupancy",), "sigma": ("sigma",), "set": ()}

Sets = Union[None, str, Sequence[str], Mapping[str, float]]


def check_sample_fields(fields: Sequence[str]) -> Tuple[str, ...]:
    """The fields in canonical order; ``ValueError`` naming an unknown one."""
    if isinstance(fields, str):
        fields = [fields]
    for f in fields:
        if f not in _COLUMNS:
            raise ValueError(f"unknown sample field {f!r}: the fields are "
                             f"{', '.join(SAMPLE_FIELDS)}")
    return tuple(f for f in SAMPLE_FIELDS if f in fields)


def resolve_sets(ds: Dataset, sets: Sets) -> Tuple[List[str], np.ndarray]:
    """The full names of the chosen sets and their shares of an item's points (summing to 1).

    ``sets``: None (every set of the dataset, equal shares), one name or kind, a sequence of
    them (equal shares), or a mapping name -> weight. A kind (``"near-surface"``) stands for
    the one set of that kind (see :func:`gen_dataset.tables.resolve_set`).
    """
    have = sample_sets(ds)
    if not have:
        raise DatasetError(f"{ds.root}: the dataset has no samples table (generate it with "
                           "--samples, e.g. --samples near-surface:100000:0.08/0.02/0.003)")
    if sets is None:
        names, weights = list(have), [1.0] * len(have)
    elif isinstance(sets, str):
        names, weights = [resolve_set(ds, sets)], [1.0]
    elif isinstance(sets, Mapping):
        names = [resolve_set(ds, k) for k in sets]
        weights = [float(v) for v in sets.values()]
    else:
        names = [resolve_set(ds, k) for k in sets]
        weights = [1.0] * len(names)
    if not names:
        raise ValueError(f"sets={sets!r}: choose at least one set of {have}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"sets={sets!r}: {dup} chosen twice")
    w = np.asarray(weights, dtype=np.float64)
    if not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(f"sets={sets!r}: the weights must be non-negative with a positive sum")
    return names, w / w.sum()


class SampleRows:
    """One shape's rows of the chosen sets, read once (what a reader's cache keeps)."""

    def __init__(self, shape: Shape, sets: List[Dict[str, Any]]):
        self.shape = shape
        self.sets = sets
        #: Rows of each set.
        self.rows = np.array([len(_first(s)) for s in sets], dtype=np.int64)
        #: True when the shape is closed (its rows have occupancy).
        self.closed = any(s.get("occupancy") is not None for s in sets)

    @property
    def nbytes(self) -> int:
        """Bytes held by the arrays."""
        return sum(a.nbytes for s in self.sets for a in s.values() if isinstance(a, np.ndarray))

    def draw(self, n: int, shares: np.ndarray, seed: Any, fields: Sequence[str],
             sdf_fill: Optional[float] = None) -> Dict[str, Any]:
        """``n`` points over the sets by ``shares``, shuffled (see the module for the keys)."""
        if self.rows.sum() == 0:
            raise DatasetError(f"shape {self.shape.shape_id!r} has no rows in the sets chosen")
        rng = np.random.default_rng(seed)
        counts = split_counts(int(n), shares, self.rows)
        picks = [_choose(rng, int(r), int(c)) for r, c in zip(self.rows, counts)]
        order = rng.permutation(int(n))
        out: Dict[str, Any] = {}
        for f in fields:
            out[f] = np.concatenate([self._column(f, k, p) for k, p in enumerate(picks)])[order]
        if "sdf" in out and sdf_fill is not None:
            out["sdf"] = np.where(np.isnan(out["sdf"]), np.float32(sdf_fill), out["sdf"])
        if "occupancy" in out:
            out["occupancy_valid"] = self.closed
        return out

    def _column(self, field: str, k: int, idx: np.ndarray) -> np.ndarray:
        """Field ``field`` of set ``k`` at rows ``idx``."""
        if field == "set":
            return np.full(idx.size, k, dtype=np.uint8)
        a = self.sets[k].get(field)
        if a is None:                                    # open shape; or not a near-surface set
            return np.full(idx.size, np.nan, dtype=np.float32)
        a = a[idx]
        return a.astype(np.float32) if field == "occupancy" else a


def _first(arrays: Dict[str, Any]) -> np.ndarray:
    """An array of a set's rows with one entry per row."""
    for a in arrays.values():
        if isinstance(a, np.ndarray):
            return a
    raise ValueError("a set read without any column")


class ReadSamples:
    """Reads one shape's rows of the chosen sets (picklable: a DataLoader worker's cache
    calls it)."""

    def __init__(self, dataset: Dataset, sets: Sequence[str], fields: Sequence[str]):
        self.dataset = dataset
        self.sets = list(sets)
        cols = [c for f in fields for c in _COLUMNS[f]]
        self.columns = list(dict.fromkeys(cols or ["label"]))   # one column, to count rows

    def __call__(self, shape: Shape) -> SampleRows:
        got = sample_rows(self.dataset, shape, self.sets, self.columns)
        return SampleRows(shape, [got[name] for name in self.sets])


class _SampleDraws(_Base):
    """Draws of query points from the samples table (see the module)."""

    name = "SampleItems"

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 2048,
                 sets: Sets = None, seed: int = 0, fields: Sequence[str] = SAMPLE_ITEM_FIELDS,
                 sdf_fill: Optional[float] = None, draws: int = 1,
                 cache_bytes: int = CACHE_BYTES):
        self._setup(dataset, seed, draws)
        if int(points) < 1:
            raise ValueError(f"points={points}: must be >= 1")
        self.points = int(points)
        #: The chosen sets' full names (an item's ``set`` indexes it) and their shares.
        self.sets, self.shares = resolve_sets(self.dataset, sets)
        self.fields = check_sample_fields(fields)
        self.sdf_fill = sdf_fill
        self.cache = ShapeCache(self.dataset, cache_bytes, (), None,
                                read=ReadSamples(self.dataset, self.sets, self.fields))

    def item(self, position: int, draw: int = 0, epoch: Optional[int] = None) -> Dict[str, Any]:
        """Draw ``draw`` of the shape at ``position`` of the view, in ``epoch`` (default: now)."""
        epoch = self.clock.epoch if epoch is None else int(epoch)
        rows = self.cache.get(position)
        s = rows.shape
        out = rows.draw(self.points, self.shares, [self.seed, epoch, s.index, draw],
                        self.fields, self.sdf_fill)
        out.update(shape_index=s.index, shape_id=s.shape_id, category=s.category_index,
                   draw=draw)
        return out


class SampleItems(_MapItems, _SampleDraws):
    """Map-style: ``len(items)`` is shapes x ``draws``; ``items[i]`` is draw ``i // n`` of
    shape ``i % n`` (``n`` shapes in the view), in the epoch last set.

    ``points`` query points from the ``sets`` chosen (None: all; a name or kind; several;
    or ``{name: weight}``), with ``fields`` (see the module). For ``DistributedSampler`` and
    any other sampler, as :class:`~gen_dataset.loader.PointItems`: call :meth:`set_epoch`
    each epoch.
    """


class SampleStream(_Stream, _SampleDraws):
    """Iterable: the items of :class:`SampleItems` dealt over ``world_size x workers``
    readers per epoch exactly as :class:`~gen_dataset.loader.PointStream` deals its own
    (``shuffle``, ``partition``, ``even``, ``rank``, ``world_size``, ``draws``, ``window``)."""

    name = "SampleStream"

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 2048,
                 sets: Sets = None, seed: int = 0, shuffle: bool = True,
                 partition: str = "auto", even: Optional[str] = "pad",
                 rank: Optional[int] = None, world_size: Optional[int] = None,
                 fields: Sequence[str] = SAMPLE_ITEM_FIELDS, sdf_fill: Optional[float] = None,
                 draws: int = 1, window: int = 8, cache_bytes: int = CACHE_BYTES):
        super().__init__(dataset, points, sets, seed, fields, sdf_fill, draws, cache_bytes)
        self._deal_setup(shuffle, partition, even, rank, world_size, window)


def collate_samples(items: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Stacks items into a batch (numpy), masking what some shapes lack.

    Arrays are stacked (``(B, n, ...)``), numbers and bools become ``(B,)`` arrays, anything
    else (``shape_id``) a list. A key some items lack or hold as None (``occupancy`` of an
    open shape in :func:`gen_dataset.completion_item` items, which
    :class:`gen_dataset.torch.PointCloudCompletion` leaves out) is filled with NaN for those
    items (as float32) and gets a ``KEY_valid`` (B,) bool mask, unless the items carry one.
    A key no item holds is None in the batch, its mask all False. Sample items always hold
    ``occupancy`` (NaN for open shapes) and ``occupancy_valid``, so this only stacks them.
    """
    if not items:
        raise ValueError("collate_samples: no items")
    keys = list(dict.fromkeys(k for it in items for k in it))
    out: Dict[str, Any] = {}
    for k in keys:
        values = [it.get(k) for it in items]
        present = [v for v in values if v is not None]
        if len(present) < len(values):
            out[k] = _fill_missing(k, values, present)
            out.setdefault(f"{k}_valid", np.array([v is not None for v in values]))
        elif all(isinstance(v, np.ndarray) for v in values):
            out[k] = _stack(k, values)
        elif all(isinstance(v, (bool, int, float, np.generic)) for v in values):
            out[k] = np.asarray(values)
        else:
            out[k] = list(values)
    return out


def _stack(key: str, values: List[np.ndarray]) -> np.ndarray:
    shapes = {v.shape for v in values}
    if len(shapes) > 1:
        raise ValueError(f"collate_samples: {key!r} has different shapes in one batch: "
                         f"{sorted(shapes)}")
    return np.stack(values)


def _fill_missing(key: str, values: List[Any], present: List[Any]) -> Any:
    """NaN (float32) where an item lacks ``key``; None when no item has it."""
    if not present:
        return None
    if not all(isinstance(v, np.ndarray) for v in present):
        raise ValueError(f"collate_samples: {key!r} is missing in some items and not an array")
    like = present[0]
    filled = [v.astype(np.float32) if v is not None else np.full(like.shape, np.nan, np.float32)
              for v in values]
    return _stack(key, filled)
