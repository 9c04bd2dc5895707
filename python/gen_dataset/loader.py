"""Training loaders without torch: per-shape point draws, dealt over ranks and workers, by epoch.

``gen_dataset.torch`` wraps these as PyTorch datasets; JAX, TensorFlow or a plain loop can use
them directly. Its parts:

- :class:`ShapeCache`: a reader's decoded shapes (a DataLoader worker's), bounded in bytes,
  least recently used first out, so a shape read once serves many draws;
- :class:`EpochClock`: the epoch, in shared memory so that DataLoader workers (persistent or
  not) see ``set_epoch`` calls made in the main process, and a warning when a reader starts
  the same epoch twice without ``set_epoch``;
- :class:`PointItems` (map-style: ``len`` and ``[i]``, for ``DistributedSampler``) and
  :class:`PointStream` (iterable: :meth:`PointStream.items` of one reader of a rank);
- :class:`SampleItems` and :class:`SampleStream` (in :mod:`gen_dataset.sample_items`, exported
  here): the same over the samples table's query points and their targets, with
  :func:`collate_samples` to batch them.

An item is one draw of ``points`` points from one shape: the requested fields (numpy), plus
``shape_index`` (the global index), ``shape_id``, ``category`` (``shape.category_index``) and
``draw``. Its points depend only on ``(seed, epoch, shape.index, draw)``: not on the
rank, the worker, their numbers, the subset or the cache. A shape that ``even="pad"`` repeats
within an epoch yields other draws (numbered from ``draws`` on), never a copy of an item.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.context
import warnings
from collections import OrderedDict
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from .arrays import ShapeArrays, check_fields
from .dataset import Dataset, PathLike
from .sampling import Balance, label_weights
from .shapes import Shape
from .split import EVEN, copies, deal, distributed_rank

#: Default bound of a reader's cache: 512 MiB (the depth-9 demo sphere, 3.3 M rows, takes
#: 63 MB with its label pools: 19 bytes a row).
CACHE_BYTES = 512 << 20
#: Default fields of an item.
ITEM_FIELDS = ("xyz", "sdf", "label")


class RepeatedEpochWarning(UserWarning):
    """A reader started the same epoch again without ``set_epoch``: the same order and points."""


class ShapeCache:
    """One reader's decoded shapes (:class:`~gen_dataset.arrays.ShapeArrays`), bounded in bytes.

    A shape larger than the whole budget is read every time and never kept. Copies (pickled
    into a DataLoader worker) start empty: each worker has its own cache. ``read`` (a
    picklable callable taking a Shape and returning an object with ``shape`` and ``nbytes``)
    caches something else than the points rows, e.g. the samples table's rows.
    """

    def __init__(self, dataset: Dataset, max_bytes: int = CACHE_BYTES,
                 fields: Sequence[str] = ITEM_FIELDS, balance: Balance = None,
                 read: Optional[Callable[[Shape], Any]] = None):
        self.dataset = dataset
        self.max_bytes = int(max_bytes)
        self.fields = check_fields(fields)
        self.balance = balance
        self.read = read
        self._items: "OrderedDict[int, ShapeArrays]" = OrderedDict()
        #: Bytes held now.
        self.nbytes = 0
        #: Lookups served from memory, and reads.
        self.hits = 0
        self.misses = 0

    def get(self, position: int) -> ShapeArrays:
        """The arrays of the shape at ``position`` of the dataset's view."""
        shape = self.dataset.shapes[position]
        a = self._items.get(shape.index)
        if a is not None:
            self._items.move_to_end(shape.index)
            self.hits += 1
            return a
        self.misses += 1
        if self.read is not None:
            a = self.read(shape)
        else:
            a = self.dataset.arrays(shape, self.fields).prepare(self.balance)
        size = a.nbytes
        if size <= self.max_bytes:
            while self._items and self.nbytes + size > self.max_bytes:
                _, old = self._items.popitem(last=False)
                self.nbytes -= old.nbytes
            self._items[shape.index] = a
            self.nbytes += size
        return a

    def __len__(self) -> int:
        return len(self._items)

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        state.update(_items=OrderedDict(), nbytes=0, hits=0, misses=0)
        return state


#: Readers (DataLoader workers of one rank) whose repeated epochs an EpochClock tells apart.
CLOCK_SLOTS = 256


class EpochClock:
    """The current epoch, shared with the copies of a dataset in DataLoader workers.

    It lives in shared memory made when the dataset is built, so workers started from it
    (forked, or spawned: the DataLoader pickles the dataset while starting them) read the
    epoch the main process last set, also with ``persistent_workers=True``. Each reader
    records the ``set_epoch`` generation it last started; starting again in the same
    generation warns (:class:`RepeatedEpochWarning`). A copy pickled any other way (saved to
    a file, deep-copied) gets its own clock with the same values.
    """

    def __init__(self, epoch: int = 0):
        self._shared = multiprocessing.RawArray("q", 2 + CLOCK_SLOTS)
        self._shared[0] = int(epoch)
        for n in range(2, 2 + CLOCK_SLOTS):
            self._shared[n] = -1

    @property
    def epoch(self) -> int:
        """The epoch last set."""
        return int(self._shared[0])

    @property
    def generation(self) -> int:
        """How many times ``set_epoch`` was called."""
        return int(self._shared[1])

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch (in every worker too)."""
        self._shared[0] = int(epoch)
        self._shared[1] += 1

    def begin(self, reader: int = 0, what: str = "dataset") -> int:
        """A reader starts a pass: returns the epoch, warning when it repeats its last one."""
        gen = self.generation
        if 0 <= reader < CLOCK_SLOTS:
            slot = 2 + reader
            if self._shared[slot] == gen:
                warnings.warn(
                    f"{what}: epoch {self.epoch} started again without set_epoch(), so it "
                    "repeats the same shapes in the same order with the same points; call "
                    "set_epoch(epoch) before each epoch", RepeatedEpochWarning, stacklevel=3)
            self._shared[slot] = gen
        return self.epoch

    def __getstate__(self) -> Dict[str, Any]:
        if multiprocessing.context.get_spawning_popen() is not None:
            return {"shared": self._shared}               # a worker being started: share it
        return {"values": list(self._shared)}

    def __setstate__(self, state: Dict[str, Any]) -> None:
        if "shared" in state:
            self._shared = state["shared"]
        else:
            self._shared = multiprocessing.RawArray("q", len(state["values"]))
            self._shared[:] = state["values"]


class _Base:
    """What every item source shares: the dataset view, the seed, draws per shape, the epoch.

    A subclass draws one item with :meth:`item`; :class:`_MapItems` and :class:`_Stream` deal
    the items out (map-style, or over ranks x workers)."""

    name = "items"

    def _setup(self, dataset: Union[Dataset, PathLike], seed: int, draws: int) -> None:
        self.dataset = dataset if isinstance(dataset, Dataset) else Dataset(dataset)
        self.seed = int(seed)
        if int(draws) < 1:
            raise ValueError(f"draws={draws}: must be >= 1")
        self.draws = int(draws)
        self.clock = EpochClock()

    def set_epoch(self, epoch: int) -> None:
        """Selects the epoch: its order and its points (seen by the DataLoader's workers too)."""
        self.clock.set_epoch(epoch)

    @property
    def epoch(self) -> int:
        """The epoch last set."""
        return self.clock.epoch

    def item(self, position: int, draw: int = 0, epoch: Optional[int] = None) -> Dict[str, Any]:
        """Draw ``draw`` of the shape at ``position`` of the view, in ``epoch`` (default: now)."""
        raise NotImplementedError


class _Items(_Base):
    """Draws of points from the points table (the octree's labelled corners)."""

    name = "PointItems"

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 16384,
                 balance: Balance = "label", seed: int = 0, fields: Sequence[str] = ITEM_FIELDS,
                 sdf_fill: Optional[float] = None, draws: int = 1,
                 cache_bytes: int = CACHE_BYTES):
        self._setup(dataset, seed, draws)
        self.points = int(points)
        label_weights(balance)                            # ValueError for a bad one, now
        self.balance = balance
        self.fields = check_fields(fields)
        self.sdf_fill = sdf_fill
        self.cache = ShapeCache(self.dataset, cache_bytes, self.fields, balance)

    def item(self, position: int, draw: int = 0, epoch: Optional[int] = None) -> Dict[str, Any]:
        """Draw ``draw`` of the shape at ``position`` of the view, in ``epoch`` (default: now)."""
        epoch = self.clock.epoch if epoch is None else int(epoch)
        arrays = self.cache.get(position)
        s = arrays.shape
        out: Dict[str, Any] = arrays.draw(self.points, self.balance,
                                          [self.seed, epoch, s.index, draw], self.fields,
                                          self.sdf_fill)
        del out["index"]
        out.update(shape_index=s.index, shape_id=s.shape_id, category=s.category_index,
                   draw=draw)
        return out


class _MapItems:
    """Map-style access to an item source: ``len`` is shapes x ``draws``; item ``i`` is draw
    ``i // n`` of shape ``i % n`` (``n`` shapes in the view)."""

    dataset: Dataset
    draws: int
    item: Any

    def __len__(self) -> int:
        return len(self.dataset) * self.draws

    def __getitem__(self, i: int) -> Dict[str, Any]:
        n = len(self.dataset)
        if not 0 <= i < n * self.draws:
            raise IndexError(f"item {i} is not in 0..{n * self.draws}")
        return self.item(i % n, i // n)


class PointItems(_MapItems, _Items):
    """Map-style: ``len(items)`` is shapes x ``draws``; ``items[i]`` is draw ``i // n`` of
    shape ``i % n`` (``n`` shapes in the view), in the epoch last set.

    For ``DistributedSampler`` (which deals the indices over ranks, shuffles them with its
    own ``set_epoch``, and pads) and any other sampler. Call :meth:`set_epoch` too each
    epoch, or every epoch draws the same points for an index. The cache helps when a
    worker's shapes fit in ``cache_bytes`` (random access otherwise reads a shape per item).
    """


class _Stream:
    """Iterable access to an item source: its shapes dealt over ``world_size x workers``
    readers per epoch (see :class:`PointStream`)."""

    dataset: Dataset
    draws: int
    seed: int
    clock: EpochClock
    name: str
    item: Any

    def _deal_setup(self, shuffle: bool, partition: str, even: Optional[str],
                    rank: Optional[int], world_size: Optional[int], window: int) -> None:
        if even not in EVEN:
            raise ValueError(f"even={even!r}: use 'pad', 'drop' or None")
        self.shuffle = shuffle
        self.partition = partition
        self.even = even
        if int(window) < 1:
            raise ValueError(f"window={window}: must be >= 1")
        self.window = int(window)
        if (rank is None) != (world_size is None):
            raise ValueError("give both rank and world_size, or neither")
        self.rank, self.world_size = (rank, world_size) if rank is not None else distributed_rank()
        if not 0 <= self.rank < self.world_size:
            raise ValueError(f"rank {self.rank} is not in 0..{self.world_size}")

    def _mine(self, worker: int, workers: int, epoch: int) -> List[Tuple[int, int]]:
        """(position, copy) of one worker's shapes: ``copy`` counts the earlier entries of the
        same shape in the whole deal (repeats that ``even="pad"`` added)."""
        parts = deal(self.dataset.shapes, self.world_size * workers, seed=self.seed,
                     epoch=epoch, shuffle=self.shuffle, partition=self.partition,
                     even=self.even)
        reader = self.rank * workers + worker
        return list(zip(parts[reader], copies(parts)[reader]))

    def shapes_of(self, worker: int = 0, workers: int = 1,
                  epoch: Optional[int] = None) -> List[int]:
        """Positions of the shapes one worker of this rank reads in ``epoch`` (default: now)."""
        epoch = self.clock.epoch if epoch is None else int(epoch)
        return [p for p, _ in self._mine(worker, workers, epoch)]

    def schedule(self, worker: int = 0, workers: int = 1,
                 epoch: Optional[int] = None) -> List[Tuple[int, int]]:
        """(position, draw) of every item one worker yields in ``epoch``, in order.

        A shape's ``c``-th repeat in the deal (``even="pad"``) yields draws ``c * draws`` to
        ``c * draws + draws - 1``: other points than its first entry's, so no item of an
        epoch is the copy of another."""
        epoch = self.clock.epoch if epoch is None else int(epoch)
        mine = self._mine(worker, workers, epoch)
        out: List[Tuple[int, int]] = []
        reader = self.rank * workers + worker
        groups = -(-len(mine) // self.window)              # near-equal groups of <= window
        bounds = [len(mine) * g // groups for g in range(groups + 1)] if groups else [0]
        for g, (start, end) in enumerate(zip(bounds, bounds[1:])):
            group = mine[start:end]
            for d in range(self.draws):
                if self.shuffle and d:
                    rng = np.random.default_rng([self.seed, epoch, reader, g, d])
                    group = [group[n] for n in rng.permutation(len(group))]
                if out and len(group) > 1 and group[0][0] == out[-1][0]:
                    group = group[1:] + group[:1]          # not the same shape twice in a row
                out.extend((p, c * self.draws + d) for p, c in group)
        return out

    def items(self, worker: int = 0, workers: int = 1) -> Iterator[Dict[str, Any]]:
        """One epoch of one worker's items (the epoch last set; warns when it repeats)."""
        epoch = self.clock.begin(worker, self.name)
        for position, draw in self.schedule(worker, workers, epoch):
            yield self.item(position, draw, epoch)

    def steps(self, batch_size: int, workers: int = 1, drop_last: bool = False) -> int:
        """Batches this rank's DataLoader yields per epoch (each worker batches its own items,
        so a worker's last batch is short unless its count is a multiple of ``batch_size``)."""
        counts = [len(self.schedule(w, workers)) for w in range(workers)]
        return sum(c // batch_size if drop_last else -(-c // batch_size) for c in counts)


class PointStream(_Stream, _Items):
    """Iterable: a rank's readers (DataLoader workers) each yield their own items per epoch.

    Shapes are dealt out with :func:`gen_dataset.split.deal` over ``world_size x workers``
    readers; ``even`` (default ``"pad"``) gives every reader, so every rank, the same number
    of items; a shape it repeats yields other draws (draw numbers from ``draws`` on), not
    copies. A reader yields ``draws`` draws of each of its shapes: it reads ``window``
    shapes, then yields their draws round by round (the shapes shuffled in each round), so
    each shape is read once per epoch if ``window`` of them fit in the cache, and
    consecutive items are different shapes.
    """

    name = "PointStream"

    def __init__(self, dataset: Union[Dataset, PathLike], points: int = 16384,
                 balance: Balance = "label", seed: int = 0, shuffle: bool = True,
                 partition: str = "auto", even: Optional[str] = "pad",
                 rank: Optional[int] = None, world_size: Optional[int] = None,
                 fields: Sequence[str] = ITEM_FIELDS, sdf_fill: Optional[float] = None,
                 draws: int = 1, window: int = 8, cache_bytes: int = CACHE_BYTES):
        super().__init__(dataset, points, balance, seed, fields, sdf_fill, draws, cache_bytes)
        self._deal_setup(shuffle, partition, even, rank, world_size, window)


#: Names of :mod:`gen_dataset.sample_items` this module exports too (the samples table's
#: items: the same dealing and seeding, other rows), imported when first asked for.
SAMPLE_EXPORTS = ("SampleItems", "SampleStream", "collate_samples", "SAMPLE_FIELDS",
                  "SAMPLE_ITEM_FIELDS")


def __getattr__(name: str) -> Any:
    if name in SAMPLE_EXPORTS:
        from . import sample_items

        return getattr(sample_items, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
