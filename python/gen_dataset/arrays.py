"""One shape's points held in memory as numpy arrays, and the fields taken or drawn from them.

A *field* is what ``Dataset.points`` / ``Dataset.sample`` return; each is made from columns of
the points table:

========== ==================== =========================================================
field      columns              value
========== ==================== =========================================================
``xyz``    i, j, k (or x, y, z)  (n, 3) float32 cube positions, from the lattice
``ijk``    i, j, k               (n, 3) uint16 lattice coordinates
``sdf``    sdf                   (n,) float32 signed distance; NaN on null rows unless filled
``label``  label                 (n,) uint8: 0 inside, 1 outside, 2 null
``level``  level                 (n,) uint8 depth of the finest leaf touching the corner
``surface`` surface              (n,) uint8 which of the 8 cells around it are surface cells
``mask``   label                 (n,) bool, True where ``sdf`` is defined (label != 2)
========== ==================== =========================================================
"""

from __future__ import annotations

from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

import numpy as np

from .sampling import Balance, label_weights, sample_indices
from .shapes import Shape

#: Every field, in the order they are returned.
FIELDS = ("xyz", "ijk", "sdf", "label", "level", "surface", "mask")
#: The columns each field is made from.
FIELD_COLUMNS = {
    "xyz": ("i", "j", "k"),
    "ijk": ("i", "j", "k"),
    "sdf": ("sdf",),
    "label": ("label",),
    "level": ("level",),
    "surface": ("surface",),
    "mask": ("label",),
}
NULL = 2


def check_fields(fields: Iterable[str]) -> Tuple[str, ...]:
    """The fields in canonical order; ``ValueError`` naming an unknown one."""
    fields = tuple(fields)
    for f in fields:
        if f not in FIELD_COLUMNS:
            raise ValueError(f"unknown field {f!r}: the fields are {', '.join(FIELDS)}")
    return tuple(f for f in FIELDS if f in fields)


def columns_for(fields: Sequence[str], stored_xyz: bool = False, labels: bool = False) -> List[str]:
    """Points-table columns needed for ``fields`` (``stored_xyz``: x, y, z for ``xyz``)."""
    cols: List[str] = []
    for f in fields:
        need = ("x", "y", "z") if f == "xyz" and stored_xyz else FIELD_COLUMNS[f]
        cols.extend(c for c in need if c not in cols)
    if labels and "label" not in cols:
        cols.append("label")
    return cols


def positions(i: np.ndarray, j: np.ndarray, k: np.ndarray, depth: int,
              cube: Tuple[Sequence[float], Sequence[float]]) -> np.ndarray:
    """Cube positions of lattice points, ``(n, 3)`` float32: ``min + (i, j, k) * side / 2^D``.

    Computed in float64 and rounded once, the way the generator writes ``x, y, z``.
    """
    lo, hi = cube
    axes = [np.asarray(i), np.asarray(j), np.asarray(k)]
    out = np.empty((axes[0].shape[0], 3), dtype=np.float32)
    for a, (c, low, up) in enumerate(zip(axes, lo, hi)):
        h = (float(up) - float(low)) / float(1 << depth)
        out[:, a] = c.astype(np.float64) * h + float(low)
    return out


class ShapeArrays:
    """The columns of one shape's rows, in memory, with its label pools once drawn from.

    ``columns`` maps column names to numpy arrays of the shape's rows (in row order).
    """

    def __init__(self, shape: Shape, columns: Dict[str, np.ndarray],
                 cube: Tuple[Sequence[float], Sequence[float]]):
        self.shape = shape
        self.columns = columns
        self.cube = cube
        self._pools: Optional[List[np.ndarray]] = None

    @property
    def rows(self) -> int:
        """Rows of the shape."""
        return self.shape.points

    @property
    def nbytes(self) -> int:
        """Bytes held: the columns and, once made, the label pools."""
        n = sum(a.nbytes for a in self.columns.values())
        return n + (sum(p.nbytes for p in self._pools) if self._pools is not None else 0)

    def pools(self) -> List[np.ndarray]:
        """Row numbers of each label, made once: balanced draws then skip the scan."""
        if self._pools is None:
            labels = self.columns["label"]
            self._pools = [np.nonzero(labels == v)[0] for v in range(3)]
        return self._pools

    def prepare(self, balance: Balance) -> "ShapeArrays":
        """Makes the label pools now if ``balance`` draws by label (so ``nbytes`` counts them)."""
        if label_weights(balance) is not None:
            self.pools()
        return self

    def take(self, idx: Optional[np.ndarray], fields: Sequence[str],
             sdf_fill: Optional[float] = None) -> Dict[str, np.ndarray]:
        """``fields`` of the rows ``idx`` (all rows when None); null ``sdf`` set to ``sdf_fill``."""
        c = self.columns
        pick = (lambda a: a) if idx is None else (lambda a: a[idx])
        out: Dict[str, np.ndarray] = {}
        label = pick(c["label"]) if "label" in c else None
        if "xyz" in fields or "ijk" in fields:
            if "xyz" in fields and "x" in c:
                out["xyz"] = np.stack([pick(c["x"]), pick(c["y"]), pick(c["z"])], axis=-1)
            i, j, k = pick(c["i"]), pick(c["j"]), pick(c["k"])
            if "xyz" in fields and "xyz" not in out:
                out["xyz"] = positions(i, j, k, self.shape.depth, self.cube)
            if "ijk" in fields:
                out["ijk"] = np.stack([i, j, k], axis=-1)
        if "sdf" in fields:
            sdf = pick(c["sdf"])
            if sdf_fill is not None:
                sdf = np.where(label == NULL, np.float32(sdf_fill), sdf).astype(np.float32)
            out["sdf"] = sdf
        for f in ("label", "level", "surface"):
            if f in fields:
                out[f] = label if f == "label" else pick(c[f])
        if "mask" in fields:
            out["mask"] = label != NULL
        return {f: out[f] for f in FIELDS if f in out}

    def draw(self, n: int, balance: Balance = None, seed: Any = 0,
             fields: Sequence[str] = ("xyz", "sdf", "label"),
             sdf_fill: Optional[float] = None) -> Dict[str, np.ndarray]:
        """``n`` rows drawn as :func:`gen_dataset.sampling.sample_indices` draws them.

        Returns ``fields`` of the drawn rows plus ``index`` (their row numbers).
        """
        pools = self.pools() if label_weights(balance) is not None else None
        idx = sample_indices(self.columns["label"], n, balance=balance, seed=seed, pools=pools)
        out = self.take(idx, fields, sdf_fill)
        out["index"] = idx
        return out
