"""The per-shape tables ``surface/`` and ``samples/`` (``--surface-points``, ``--samples``).

A shape's rows of each table are row group ``shape.row_group`` of the file with the same name
as its points shard, in the table's folder. See ``schemas/README.md`` for the columns.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any, Dict, List, Optional, Sequence, Union

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from .errors import DatasetError
from .shapes import Shape

if TYPE_CHECKING:  # annotations only: gen_dataset.dataset imports this module
    from .dataset import Dataset

#: The kinds of query point sets.
SAMPLE_KINDS = ("uniform", "random", "near-surface")


def table_file(ds: Dataset, shape: Shape, table: str) -> str:
    """The ``table`` shard (absolute path) holding ``shape``'s rows."""
    name = shape.points_shard.split("/")[-1]
    return ds.path(f"{table}/{name}")


def surface_sets(ds: Dataset) -> List[int]:
    """The surface point cloud sizes the dataset was generated with (``--surface-points``)."""
    return [int(n) for n in ds.params.get("surface_points", [])]


def sample_sets(ds: Dataset) -> List[str]:
    """The names of the query point sets the dataset was generated with (``--samples``)."""
    return [str(s) for s in ds.params.get("samples", [])]


def _row_group(ds: Dataset, shape: Shape, table: str, columns: Optional[List[str]] = None) -> pa.Table:
    rel = f"{table}/{shape.points_shard.split('/')[-1]}"
    path = ds.path(rel)
    if not os.path.exists(path):
        raise DatasetError(
            f"{path}: no {table} shard for shape {shape.shape_id!r} (was the dataset generated "
            f"with {dict(surface='--surface-points', views='--views').get(table, '--samples')}?)"
        )
    # The dataset keeps the file open with its footer parsed: reading many shapes of one
    # shard parses the footer once (reopening it per shape was quadratic in shapes per shard).
    f = ds._open(rel, table)
    if shape.row_group >= f.num_row_groups:
        raise DatasetError(
            f"{path}: shape {shape.shape_id!r} is in row group {shape.row_group}, the file "
            f"has {f.num_row_groups}"
        )
    try:
        t = f.read_row_group(shape.row_group, columns=columns)
    except (OSError, pa.ArrowException) as e:
        raise DatasetError(f"{path}: not a readable {table} shard: {e}") from e
    if "shape_id" in t.column_names:
        ids = t.column("shape_id").unique().to_pylist()
        if t.num_rows and ids != [shape.shape_id]:
            raise DatasetError(
                f"{path}: row group {shape.row_group} holds {ids[:3]}, not {shape.shape_id!r}"
            )
    return t


def surface(ds: Dataset, shape: Union[int, str, Shape], set: Optional[int] = None) -> Dict[str, np.ndarray]:
    """One surface point cloud of a shape: ``xyz`` (n, 3) float32 in the cube, ``normal``
    (n, 3) float32 (the unit normal of the face each point lies on), ``face`` (n,) uint32.

    ``set`` is the cloud's size (one of :func:`surface_sets`); it may be left out when the
    dataset has one set only.
    """
    s = ds.shape(shape)
    sets = surface_sets(ds)
    if set is None:
        if len(sets) != 1:
            raise ValueError(f"{ds.root}: give the set, one of {sets}")
        set = sets[0]
    if int(set) not in sets:
        raise KeyError(f"{ds.root}: no surface set {set} (the sets are {sets})")
    t = _row_group(ds, s, "surface")
    t = t.filter(pc.equal(t.column("set"), pa.scalar(int(set), pa.uint32())))
    col = lambda c: t.column(c).to_numpy()  # noqa: E731
    return {
        "xyz": np.stack([col("x"), col("y"), col("z")], axis=-1).astype(np.float32),
        "normal": np.stack([col("nx"), col("ny"), col("nz")], axis=-1).astype(np.float32),
        "face": col("face"),
    }


def resolve_set(ds: Dataset, kind: Optional[str]) -> str:
    """The set named ``kind``: a set's full name (``near-surface:100000:0.08/0.02/0.003:1/49/50``)
    or its kind (``uniform``, ``random``, ``near-surface``) when one set has that kind."""
    sets = sample_sets(ds)
    if kind is None:
        if len(sets) != 1:
            raise ValueError(f"{ds.root}: give the set, one of {sets}")
        return sets[0]
    if kind in sets:
        return kind
    same = [s for s in sets if s.split(":")[0] == kind]
    if len(same) == 1:
        return same[0]
    if not same:
        raise KeyError(f"{ds.root}: no sample set {kind!r} (the sets are {sets})")
    raise ValueError(f"{ds.root}: {len(same)} sets of kind {kind!r}: name one of {same}")


def samples(ds: Dataset, shape: Union[int, str, Shape], kind: Optional[str] = None) -> Dict[str, Any]:
    """One query point set of a shape, as numpy arrays.

    ``xyz`` (n, 3) float32; ``label`` (n,) uint8 (0 inside, 1 outside, 2 null, the 3PSDF
    label); ``sdf`` (n,) float32 (signed local distance, NaN for null); ``udf`` (n,) float32
    (unsigned distance to the mesh, NDF's target); ``occupancy`` (n,) uint8 (1 inside) for a
    closed shape, None for an open one; ``sigma`` (n,) float32 for near-surface sets (the
    offset's standard deviation), None otherwise; ``set`` the set's full name.
    """
    name = resolve_set(ds, kind)
    return sample_rows(ds, shape, [name])[name]


#: The columns of the samples table that :func:`sample_rows` reads besides ``set``.
SAMPLE_COLUMNS = ("x", "y", "z", "label", "sdf", "udf", "occupancy", "sigma")


def sample_rows(ds: Dataset, shape: Union[int, str, Shape], sets: Sequence[str],
                columns: Sequence[str] = SAMPLE_COLUMNS) -> Dict[str, Dict[str, Any]]:
    """Several query point sets of a shape from one read of its row group: for each full set
    name of ``sets`` (:func:`resolve_set` gives them), the arrays :func:`samples` returns,
    of the ``columns`` read (``xyz`` needs x, y and z)."""
    s = ds.shape(shape)
    cols = list(dict.fromkeys(["set", *columns]))
    t = _row_group(ds, s, "samples", cols + ["shape_id"])
    names = t.column("set").cast(pa.string())
    out: Dict[str, Dict[str, Any]] = {}
    for name in sets:
        part = t.filter(pc.equal(names, pa.scalar(name)))
        out[name] = _set_arrays(part, name)
    return out


def _set_arrays(t: pa.Table, name: str) -> Dict[str, Any]:
    """The numpy arrays of one set's rows (only of the columns ``t`` has)."""
    have = set(t.column_names)
    col = lambda c: t.column(c).to_numpy(zero_copy_only=False)  # noqa: E731
    out: Dict[str, Any] = {"set": name}
    if {"x", "y", "z"} <= have:
        out["xyz"] = np.stack([col("x"), col("y"), col("z")], axis=-1).astype(np.float32)
    for c, dtype in (("label", np.uint8), ("sdf", np.float32), ("udf", np.float32)):
        if c in have:
            out[c] = col(c).astype(dtype)
    for c, dtype in (("occupancy", np.uint8), ("sigma", np.float32)):
        if c in have:
            a = t.column(c)
            out[c] = None if a.null_count == len(a) else col(c).astype(dtype)
    return out
