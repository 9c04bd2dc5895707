"""Splits a dataset's shapes among readers (distributed ranks x DataLoader workers), per epoch."""

from __future__ import annotations

import os
from typing import Dict, List, Sequence, Tuple

import numpy as np

from .dataset import Shape


def shards_of(shapes: Sequence[Shape]) -> List[Tuple[str, List[int]]]:
    """Shape indices grouped by points shard, in first-seen order, row groups ascending."""
    groups: Dict[str, List[int]] = {}
    for n, s in enumerate(shapes):
        groups.setdefault(s.points_shard, []).append(n)
    return [(shard, sorted(ix, key=lambda n: shapes[n].row_group)) for shard, ix in groups.items()]


def resolve_split(split: str, n_shards: int, readers: int) -> str:
    """``"shard"`` or ``"shape"`` for ``split`` (``"auto"``: shards when there are enough)."""
    if split == "auto":
        return "shard" if n_shards >= readers else "shape"
    if split not in ("shard", "shape"):
        raise ValueError(f"split={split!r}: use 'auto', 'shard' or 'shape'")
    return split


def assign(shapes: Sequence[Shape], reader: int, readers: int, seed: int = 0, epoch: int = 0,
           shuffle: bool = True, split: str = "auto") -> List[int]:
    """Indices (into ``shapes``) that reader ``reader`` of ``readers`` yields in one epoch.

    Every shape goes to exactly one reader. With ``split="shard"`` whole points shards are
    dealt out (shard order shuffled by ``(seed, epoch)``), so a reader opens only its own
    files; ``"shape"`` deals out single shapes (used by ``"auto"`` when there are fewer shards
    than readers, so no reader idles). With ``shuffle`` the reader's shapes are shuffled by
    ``(seed, epoch, reader)``; without it they come in shard and row-group order.
    """
    if not 0 <= reader < readers:
        raise ValueError(f"reader {reader} is not in 0..{readers}")
    groups = shards_of(shapes)
    how = resolve_split(split, len(groups), readers)
    rng = np.random.default_rng([seed, epoch])
    order = rng.permutation(len(groups)) if shuffle else np.arange(len(groups))
    if how == "shard":
        mine = [n for g in order[reader::readers] for n in groups[g][1]]
    else:
        flat = [n for g in order for n in groups[g][1]]
        if shuffle:
            flat = [flat[n] for n in rng.permutation(len(flat))]
        mine = flat[reader::readers]
    if shuffle:
        r = np.random.default_rng([seed, epoch, reader])
        mine = [mine[n] for n in r.permutation(len(mine))]
    return mine


def distributed_rank() -> Tuple[int, int]:
    """(rank, world size) from an initialised ``torch.distributed``, else RANK / WORLD_SIZE."""
    try:
        import torch.distributed as dist

        if dist.is_available() and dist.is_initialized():
            return dist.get_rank(), dist.get_world_size()
    except ImportError:
        pass
    return int(os.environ.get("RANK", "0")), int(os.environ.get("WORLD_SIZE", "1"))
