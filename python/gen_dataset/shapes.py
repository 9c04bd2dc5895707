"""The shapes of a dataset: one ``Shape`` per shapes-table row, and ``Shapes``, an immutable view.

Every shape has a **global index**: its position in the full dataset's shapes sorted by
``shape_id`` (code-point order). It does not depend on how the dataset was sharded or how
many ranks wrote it, and a subset keeps it, so it can key a latent table
(``nn.Embedding(len(ds.full), d)``) that stays valid for every view of the dataset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple, Union, overload

import numpy as np


@dataclass(frozen=True)
class Shape:
    """One row of the shapes table: where a shape's points are and how it was normalised.

    ``p_cube = scale * p_source + offset``; its rows are row group ``row_group`` of
    ``points_shard`` (relative to the dataset root). ``index`` is the global index (see the
    module), ``category_index`` the position of ``category`` in ``Dataset.categories``
    (-1 when the shape has no category).
    """

    shape_id: str
    source: str
    dataset: str
    category: Optional[str]
    points_shard: str
    row_group: int
    depth: int
    scale: float
    offset: Tuple[float, float, float]
    points: int
    inside: int
    outside: int
    null: int
    #: Global index: position in the full dataset's shapes sorted by id.
    index: int = -1
    #: Position of ``category`` in the sorted category names of the full dataset; -1 if none.
    category_index: int = -1
    #: Every column of the shapes-table row (timings, cleaning counters, hash, warnings ...).
    row: Dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def counts(self) -> Tuple[int, int, int]:
        """Rows per label: (inside, outside, null)."""
        return (self.inside, self.outside, self.null)

    @property
    def transform(self) -> np.ndarray:
        """The 4x4 matrix (float64) taking homogeneous source points to the cube."""
        m = np.eye(4)
        m[:3, :3] *= self.scale
        m[:3, 3] = self.offset
        return m

    @property
    def inverse_transform(self) -> np.ndarray:
        """The 4x4 matrix (float64) taking homogeneous cube points back to the source frame."""
        m = np.eye(4)
        m[:3, :3] /= self.scale
        m[:3, 3] = -np.asarray(self.offset, dtype=np.float64) / self.scale
        return m

    def to_cube(self, p: np.ndarray) -> np.ndarray:
        """Maps source-frame positions (``(..., 3)``) into the cube (float64)."""
        p = np.asarray(p, dtype=np.float64)
        return p * self.scale + np.asarray(self.offset, dtype=np.float64)

    def to_source(self, p: np.ndarray) -> np.ndarray:
        """Maps cube positions (``(..., 3)``) back to the source mesh frame (float64)."""
        p = np.asarray(p, dtype=np.float64)
        return (p - np.asarray(self.offset, dtype=np.float64)) / self.scale

    def sdf_to_source(self, sdf: np.ndarray) -> np.ndarray:
        """Converts signed distances from cube units to source units (float64)."""
        return np.asarray(sdf, dtype=np.float64) / self.scale


Key = Union[int, str, Shape]


class Shapes(Sequence[Shape]):
    """An immutable, ordered view of some of a dataset's shapes.

    ``shapes[i]`` is the i-th shape of the view (``0 <= i < len(shapes)``, negatives count
    from the end, a slice gives a view); ``shapes["id"]`` looks a shape up by id; and
    ``shapes.by_index(g)`` by global index. ``"id" in shapes`` and ``shape in shapes`` test
    membership. Nothing can be assigned, so no lookup goes stale.
    """

    __slots__ = ("_all", "_by_id", "_idx", "_where")

    def __init__(self, all_shapes: Tuple[Shape, ...], by_id: Dict[str, int],
                 indices: Sequence[int]):
        self._all = all_shapes
        self._by_id = by_id
        self._idx: Tuple[int, ...] = tuple(int(g) for g in indices)
        self._where: Optional[Dict[int, int]] = None

    @classmethod
    def full(cls, all_shapes: Sequence[Shape]) -> "Shapes":
        """The view of every shape; ``all_shapes[g].index`` must be ``g``."""
        all_shapes = tuple(all_shapes)
        return cls(all_shapes, {s.shape_id: s.index for s in all_shapes}, range(len(all_shapes)))

    def view(self, indices: Iterable[int]) -> "Shapes":
        """Another view of the same dataset: the shapes with these global indices, in order."""
        return Shapes(self._all, self._by_id, list(indices))

    # -- sequence ----------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._idx)

    def __iter__(self) -> Iterator[Shape]:
        return (self._all[g] for g in self._idx)

    @overload
    def __getitem__(self, key: Union[int, str]) -> Shape: ...

    @overload
    def __getitem__(self, key: slice) -> "Shapes": ...

    def __getitem__(self, key):
        if isinstance(key, slice):
            return self.view(self._idx[key])
        if isinstance(key, Shape):
            return self._all[self._global(key)]
        if isinstance(key, str):
            return self._all[self._global(key)]
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            n = len(self._idx)
            if not -n <= key < n:
                raise IndexError(f"shape position {key} is not in 0..{n} (this view has {n})")
            return self._all[self._idx[key]]
        raise TypeError(f"shapes[{key!r}]: use a position (int), an id (str) or a Shape")

    def __contains__(self, key: object) -> bool:
        if isinstance(key, Shape):
            g = self._by_id.get(key.shape_id)
            return g is not None and self._all[g] == key and g in self._positions()
        if isinstance(key, str):
            g = self._by_id.get(key)
            return g is not None and g in self._positions()
        raise TypeError(
            f"{key!r} in shapes: test an id (str) or a Shape; for a global index use "
            "shapes.has_index(g)")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Shapes):
            return NotImplemented
        return self._all is other._all and self._idx == other._idx

    def __hash__(self) -> int:
        return hash((id(self._all), self._idx))

    def __repr__(self) -> str:
        head = ", ".join(repr(s.shape_id) for s in list(self)[:4])
        more = ", ..." if len(self) > 4 else ""
        return f"Shapes({len(self)} of {len(self._all)}: [{head}{more}])"

    # -- lookups -----------------------------------------------------------------------------

    def _positions(self) -> Dict[int, int]:
        if self._where is None:
            self._where = {g: p for p, g in enumerate(self._idx)}
        return self._where

    def _global(self, key: Union[str, Shape]) -> int:
        sid = key.shape_id if isinstance(key, Shape) else key
        g = self._by_id.get(sid)
        if g is None:
            raise KeyError(f"no shape {sid!r} in the dataset")
        if g not in self._positions():
            raise KeyError(f"shape {sid!r} is in the dataset but not in this subset")
        return g

    def index_of(self, shape_id: str) -> int:
        """Global index of a shape of the full dataset (``KeyError`` for an unknown id)."""
        try:
            return self._by_id[shape_id]
        except KeyError:
            raise KeyError(f"no shape {shape_id!r} in the dataset") from None

    def has_index(self, g: int) -> bool:
        """True when the shape with global index ``g`` is in this view."""
        return int(g) in self._positions()

    def by_index(self, g: int) -> Shape:
        """The shape with global index ``g`` (``KeyError`` when it is not in this view)."""
        if not self.has_index(g):
            raise KeyError(f"no shape with global index {g} in this view")
        return self._all[int(g)]

    def position(self, key: Key) -> int:
        """Position of a shape (id, Shape, or position) in this view."""
        if isinstance(key, (int, np.integer)) and not isinstance(key, bool):
            self[key]                                   # IndexError when out of range
            return int(key) % len(self)
        return self._positions()[self._global(key)]

    def get(self, shape_id: str, default: Any = None) -> Any:
        """The shape with this id, or ``default`` when it is not in this view."""
        return self[shape_id] if shape_id in self else default

    @property
    def indices(self) -> np.ndarray:
        """Global indices of the view's shapes, in view order (a copy, int64)."""
        return np.asarray(self._idx, dtype=np.int64)

    @property
    def ids(self) -> List[str]:
        """Ids of the view's shapes, in view order."""
        return [self._all[g].shape_id for g in self._idx]

    @property
    def total(self) -> int:
        """Shapes of the full dataset (one more than the largest global index)."""
        return len(self._all)
