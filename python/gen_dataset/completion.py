"""Items for point-cloud completion (3PSDF's second task, IF-Net's encoder, NDF's settings).

An item is one shape: an input surface point cloud (optionally voxelised the way IF-Net
takes it), query points from one sample set, and their targets: the 3PSDF ``label`` (the
3-way classification 3PSDF trains), ``sdf``, ``udf`` (NDF) and ``occupancy`` (IF-Net,
OccNet; None for open shapes). numpy only; :mod:`gen_dataset.torch` wraps it for PyTorch.
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Union

import numpy as np

from .dataset import Dataset, Shape
from .tables import samples, surface
from .voxel import voxelize


def completion_item(ds: Dataset, shape: Union[int, str, Shape], cloud: Optional[int] = None,
                    queries: Optional[str] = None, points: Optional[int] = None, seed: Any = 0,
                    voxels: Optional[int] = None) -> Dict[str, Any]:
    """One completion item of ``shape``.

    ``cloud`` picks the surface set (its size, e.g. 3000); ``queries`` the sample set (a name
    or kind, e.g. ``"near-surface"``); ``points`` draws that many query rows (uniformly, without
    replacement while there are enough; all rows when None) with ``numpy.random.default_rng(seed)``.
    ``voxels`` (128 or 256) adds ``grid``: the cloud voxelised as IF-Net's input.

    Keys: ``cloud`` (n, 3) float32, ``xyz`` (m, 3) float32, ``label`` (m,) int64, ``sdf``,
    ``udf`` (m,) float32, ``occupancy`` (m,) float32 or None, ``grid`` (r, r, r) uint8 when asked
    for, ``shape_id``, ``shape_index`` (the global index, ``shape.index``, in a subset too).
    """
    s = ds.shape(shape)
    c = surface(ds, s, cloud)
    q = samples(ds, s, queries)
    n = len(q["label"])
    if points is None:
        idx = np.arange(n)
    else:
        rng = np.random.default_rng(seed)
        idx = rng.choice(n, size=int(points), replace=int(points) > n) if n else np.zeros(0, np.int64)
    item: Dict[str, Any] = {
        "cloud": c["xyz"],
        "xyz": q["xyz"][idx],
        "label": q["label"][idx].astype(np.int64),
        "sdf": q["sdf"][idx],
        "udf": q["udf"][idx],
        "occupancy": None if q["occupancy"] is None else q["occupancy"][idx].astype(np.float32),
        "shape_id": s.shape_id,
        "shape_index": s.index,
    }
    if voxels is not None:
        item["grid"] = voxelize(c["xyz"], res=int(voxels))
    return item
