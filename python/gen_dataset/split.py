"""Deals a dataset's shapes out to readers (distributed ranks x DataLoader workers), per epoch.

Reader ``rank * num_workers + worker`` of ``world_size * num_workers`` gets the positions
(into the shapes view) :func:`deal` gives it. Every reader computes the same deal from
``(seed, epoch)`` alone, so the readers agree without talking to each other.

Equal counts (``even``): a DDP loop needs every rank to take the same number of steps, or the
ranks that finish early wait forever in the next all-reduce. ``even="pad"`` gives every
reader the same number of shapes by repeating some (as ``DistributedSampler`` does with
``drop_last=False``: fewer than ``readers`` repeats with single shapes); ``even="drop"`` leaves
the extra shapes out this epoch (a different few each epoch when shuffled); ``even=None``
keeps each shape exactly once and lets the counts differ.
"""

from __future__ import annotations

import heapq
import os
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from .shapes import Shape

#: The values of ``even``.
EVEN = ("pad", "drop", None)


def shards_of(shapes: Sequence[Shape]) -> List[Tuple[str, List[int]]]:
    """Shape positions grouped by points shard, in first-seen order, row groups ascending."""
    groups: Dict[str, List[int]] = {}
    for n, s in enumerate(shapes):
        groups.setdefault(s.points_shard, []).append(n)
    return [(shard, sorted(ix, key=lambda n: shapes[n].row_group)) for shard, ix in groups.items()]


def resolve_partition(partition: str, n_shards: int, readers: int) -> str:
    """``"shard"`` or ``"shape"`` for ``partition`` (``"auto"``: shards when there are enough)."""
    if partition == "auto":
        return "shard" if n_shards >= readers else "shape"
    if partition not in ("shard", "shape"):
        raise ValueError(f"partition={partition!r}: use 'auto', 'shard' or 'shape'")
    return partition


def _check(readers: int, even: Optional[str]) -> None:
    if readers < 1:
        raise ValueError(f"readers={readers}: must be >= 1")
    if even not in EVEN:
        raise ValueError(f"even={even!r}: use 'pad', 'drop' or None")


def _by_shard(groups: List[Tuple[str, List[int]]], order: np.ndarray,
              readers: int) -> List[List[int]]:
    """Whole shards to readers: largest first to the reader with the fewest shapes."""
    parts: List[List[int]] = [[] for _ in range(readers)]
    heap = [(0, r) for r in range(readers)]
    for g in sorted(order, key=lambda g: -len(groups[g][1])):   # stable: ties keep the shuffle
        load, r = heapq.heappop(heap)
        parts[r].extend(groups[g][1])
        heapq.heappush(heap, (load + len(groups[g][1]), r))
    return parts


def _fill(items: List[int], size: int) -> List[int]:
    """``items`` cycled to ``size`` entries."""
    if not items or len(items) >= size:
        return items[:size]
    reps = -(-size // len(items))
    return (items * reps)[:size]


def deal(shapes: Sequence[Shape], readers: int, seed: int = 0, epoch: int = 0,
         shuffle: bool = True, partition: str = "auto",
         even: Optional[str] = None) -> List[List[int]]:
    """Positions (into ``shapes``) that each of ``readers`` readers yields in one epoch.

    With ``partition="shard"`` whole points shards are dealt out (order shuffled by
    ``(seed, epoch)``, largest first to the reader with the fewest shapes), so a reader opens
    only its own files; ``"shape"`` deals out single shapes (``"auto"`` picks it when there
    are fewer shards than readers, so that no reader idles). With ``shuffle`` each reader's
    shapes are shuffled by ``(seed, epoch, reader)``; without, they come in shard and
    row-group order. ``even`` makes the counts equal (see the module): ``"pad"`` repeats a
    reader's own first shapes (``"shape"``: the epoch's first shapes, as
    ``DistributedSampler`` does), ``"drop"`` cuts every reader to the smallest count.
    """
    _check(readers, even)
    groups = shards_of(shapes)
    how = resolve_partition(partition, len(groups), readers)
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(len(groups)) if shuffle else np.arange(len(groups))
    if how == "shard":
        if even is not None and len(groups) < readers:
            raise ValueError(f"partition='shard' with {len(groups)} shards for {readers} readers "
                             "leaves readers without a shard: use partition='shape' or 'auto'")
        parts = _by_shard(groups, order, readers)
    else:
        flat = [n for g in order for n in groups[g][1]]
        if shuffle:
            flat = [flat[n] for n in rng.permutation(len(flat))]
        if even == "drop":
            flat = flat[: len(flat) - len(flat) % readers]
        elif even == "pad":
            flat = _fill(flat, -(-len(flat) // readers) * readers)
        parts = [flat[r::readers] for r in range(readers)]
    if shuffle:
        for r in range(readers):
            perm = np.random.default_rng([seed, epoch, r]).permutation(len(parts[r]))
            parts[r] = [parts[r][n] for n in perm]
    if how == "shard" and even is not None:
        size = (max if even == "pad" else min)(len(p) for p in parts)
        parts = [_fill(p, size) for p in parts]
    return parts


def copies(parts: Sequence[Sequence[int]]) -> List[List[int]]:
    """For each entry of :func:`deal`'s ``parts``: how many times its shape came before it,
    counting reader by reader in order (0 for every shape's first entry, 1 for the first
    repeat ``even="pad"`` adds, ...). Every reader computes the same numbers."""
    seen: Dict[int, int] = {}
    out: List[List[int]] = []
    for part in parts:
        row = []
        for n in part:
            row.append(seen.get(n, 0))
            seen[n] = row[-1] + 1
        out.append(row)
    return out


def assign(shapes: Sequence[Shape], reader: int, readers: int, seed: int = 0, epoch: int = 0,
           shuffle: bool = True, partition: str = "auto", even: Optional[str] = None) -> List[int]:
    """Positions (into ``shapes``) that reader ``reader`` of ``readers`` yields in one epoch:
    its part of :func:`deal` (``even=None`` by default here: each shape exactly once)."""
    if not 0 <= reader < readers:
        raise ValueError(f"reader {reader} is not in 0..{readers}")
    return deal(shapes, readers, seed, epoch, shuffle, partition, even)[reader]


def distributed_rank() -> Tuple[int, int]:
    """(rank, world size) from an initialised ``torch.distributed``, else RANK / WORLD_SIZE."""
    try:
        import torch.distributed as dist

        if dist.is_available() and dist.is_initialized():
            return dist.get_rank(), dist.get_world_size()
    except ImportError:
        pass
    return int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
