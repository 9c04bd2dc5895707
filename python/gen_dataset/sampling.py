"""Draws n training points from one shape's rows: uniformly or balanced over the labels."""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Union

import numpy as np

Balance = Union[None, str, Sequence[float]]


def label_weights(balance: Balance) -> Optional[np.ndarray]:
    """Normalised per-label weights (inside, outside, null) for ``balance``, or None (uniform).

    ``None`` / ``"uniform"``: every row equally likely (the labels in the shape's proportions;
    uniform over octree corners, not over the volume);
    ``"label"`` / ``"labels"``: a third of the points from each label; three numbers: those
    shares of inside, outside and null.
    """
    if balance is None or (isinstance(balance, str) and balance == "uniform"):
        return None
    if isinstance(balance, str):
        if balance in ("label", "labels"):
            return np.full(3, 1.0 / 3.0)
        raise ValueError(f"balance={balance!r}: use None, 'uniform', 'label' or three weights")
    w = np.asarray(balance, dtype=np.float64)
    if w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(w < 0) or w.sum() <= 0:
        raise ValueError(
            f"balance={balance!r}: three non-negative weights (inside, outside, null) are needed"
        )
    return w / w.sum()


def split_counts(n: int, weights: np.ndarray, available: np.ndarray) -> np.ndarray:
    """How many of ``n`` points each label gets: ``n * weights`` rounded by largest remainder.

    Labels without rows get nothing and their share goes to the others in proportion.
    """
    w = np.where(available > 0, weights, 0.0)
    if w.sum() <= 0:
        # the requested labels are all absent: fall back to the labels that exist
        w = (available > 0).astype(np.float64)
    w = w / w.sum()
    exact = n * w
    counts = np.floor(exact).astype(np.int64)
    rest = n - int(counts.sum())
    if rest:
        order = np.argsort(-(exact - counts), kind="stable")
        counts[order[:rest]] += 1
    return counts


def _choose(rng: np.random.Generator, pool: int, size: int) -> np.ndarray:
    """``size`` indices into ``range(pool)``: without replacement when possible."""
    if size <= pool:
        return rng.choice(pool, size=size, replace=False)
    # more points wanted than rows: every row once, the remainder drawn again
    extra = rng.choice(pool, size=size - pool, replace=True)
    return np.concatenate([rng.permutation(pool), extra])


def sample_indices(labels: np.ndarray, n: int, balance: Balance = None, seed: Any = 0,
                   pools: Optional[Sequence[np.ndarray]] = None) -> np.ndarray:
    """Row indices of ``n`` sampled points (shuffled), given the rows' labels.

    ``balance=None`` draws uniformly over the rows, i.e. over the octree's leaf corners, not
    over the volume: corners are dense near the surface (finest cells) and sparse in large
    empty leaves, so a uniform draw is already concentrated near the surface. Rows are
    drawn without replacement while a label (or the shape, for uniform sampling) has
    enough of them; only past that are rows repeated. ``seed`` is anything
    :func:`numpy.random.default_rng` takes (an int, a sequence of ints, a Generator).
    ``pools`` (the row numbers of each label, ascending, as ``np.flatnonzero(labels == v)``)
    skips scanning the labels; the result is the same.
    """
    if n < 0:
        raise ValueError(f"n={n}: must be >= 0")
    labels = np.asarray(labels)
    if labels.size == 0:
        if n == 0:
            return np.zeros(0, dtype=np.int64)
        raise ValueError("the shape has no rows to sample from")
    rng = np.random.default_rng(seed)
    w = label_weights(balance)
    if w is None:
        idx = _choose(rng, labels.size, n)
    else:
        if pools is None:
            pools = [np.flatnonzero(labels == v) for v in range(3)]
        counts = split_counts(n, w, np.array([p.size for p in pools]))
        parts = [pools[v][_choose(rng, pools[v].size, int(c))] for v, c in enumerate(counts) if c]
        idx = np.concatenate(parts) if parts else np.zeros(0, dtype=np.int64)
    return rng.permutation(idx).astype(np.int64)


def sample(points: Dict[str, np.ndarray], n: int, balance: Balance = None, seed: Any = 0) -> Dict[str, np.ndarray]:
    """``n`` points drawn from one shape's arrays (as returned by ``Dataset.points``).

    Returns the same keys, each indexed by the drawn rows, plus ``index`` (the row numbers
    within the shape).
    """
    idx = sample_indices(points["label"], n, balance=balance, seed=seed)
    out = {k: v[idx] for k, v in points.items()}
    out["index"] = idx
    return out
