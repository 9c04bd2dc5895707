"""Opens a gen-dataset output folder: its shards, its shapes table, one shape's rows."""

from __future__ import annotations

import glob
import hashlib
import json
import os
from dataclasses import dataclass, field
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

#: Label values of the points table.
INSIDE, OUTSIDE, NULL = 0, 1, 2
#: Label names, indexed by label value.
LABEL_NAMES = ("inside", "outside", "null")

#: Schema version this reader understands (major version must match).
SCHEMA_MAJOR = "1"

#: The cube every shape is mapped into, unless the shard metadata says otherwise.
DEFAULT_CUBE = ((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))

PathLike = Union[str, "os.PathLike[str]"]


class DatasetError(Exception):
    """A dataset folder, shard or shape that cannot be read; the message names the file."""


@dataclass(frozen=True)
class Shape:
    """One row of the shapes table: where a shape's points are and how it was normalised.

    ``p_cube = scale * p_source + offset``; its rows are row group ``row_group`` of
    ``points_shard`` (relative to the dataset root).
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
    #: Every column of the shapes-table row (timings, cleaning counters, hash, warnings ...).
    row: Dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    @property
    def counts(self) -> Tuple[int, int, int]:
        """Rows per label: (inside, outside, null)."""
        return (self.inside, self.outside, self.null)

    def to_source(self, p: np.ndarray) -> np.ndarray:
        """Maps cube positions (``(..., 3)``) back to the source mesh frame (float64)."""
        p = np.asarray(p, dtype=np.float64)
        return (p - np.asarray(self.offset, dtype=np.float64)) / self.scale

    def sdf_to_source(self, sdf: np.ndarray) -> np.ndarray:
        """Converts signed distances from cube units to source units (float64)."""
        return np.asarray(sdf, dtype=np.float64) / self.scale


def _kv(md: pq.FileMetaData) -> Dict[str, str]:
    raw = md.metadata or {}
    return {k.decode(): v.decode() for k, v in raw.items()}


class Dataset:
    """A gen-dataset output folder, opened for reading.

    Shards are listed from ``manifest.json`` when it exists, else from the committed shard
    pairs in ``shapes/`` (a points shard without its shapes file is not committed and is
    ignored). Nothing but the shapes tables and footers is read when opening.
    """

    def __init__(self, root: PathLike):
        self.root = os.fspath(root)
        if not os.path.isdir(self.root):
            raise DatasetError(f"{self.root}: not a directory")
        self.manifest: Optional[Dict[str, Any]] = None
        mpath = os.path.join(self.root, "manifest.json")
        if os.path.exists(mpath):
            try:
                with open(mpath, "r", encoding="utf-8") as f:
                    self.manifest = json.load(f)
                pairs = [(s["points"], s["shapes"]) for s in self.manifest["shards"]]
            except (OSError, ValueError, KeyError, TypeError) as e:
                raise DatasetError(f"{mpath}: not a readable manifest: {e}") from e
        else:
            pairs = []
            for shapes in sorted(glob.glob(os.path.join(self.root, "shapes", "part-*.parquet"))):
                name = os.path.basename(shapes)
                pairs.append((f"points/{name}", f"shapes/{name}"))
            if not pairs:
                raise DatasetError(
                    f"{self.root}: no manifest.json and no shard in shapes/ (is this a "
                    "gen-dataset output folder?)"
                )
        #: Points shards, relative to the root, in dataset order.
        self.points_shards: List[str] = [p for p, _ in pairs]
        #: Shapes shards, relative to the root, in the same order.
        self.shapes_shards: List[str] = [s for _, s in pairs]
        self._meta: Dict[str, str] = {}
        tables = []
        for rel in self.shapes_shards:
            path = self.path(rel)
            try:
                pf = pq.ParquetFile(path)
                tables.append(pf.read())
            except (OSError, pa.ArrowException) as e:
                raise DatasetError(f"{path}: not a readable shapes shard: {e}") from e
            if not self._meta:
                self._meta = _kv(pf.metadata)
        self._check_version()
        if tables:
            self.shapes_table: pa.Table = pa.concat_tables(tables, promote_options="default")
        else:
            self.shapes_table = pa.table({})
        self.shapes: List[Shape] = [self._shape(r) for r in self.shapes_table.to_pylist()]
        self._by_id: Dict[str, int] = {}
        for n, s in enumerate(self.shapes):
            if s.shape_id in self._by_id:
                raise DatasetError(f"{self.root}: shape id {s.shape_id!r} appears twice")
            self._by_id[s.shape_id] = n
        self._files: Dict[str, pq.ParquetFile] = {}

    # -- metadata -------------------------------------------------------------------------

    def _check_version(self) -> None:
        v = self._meta.get("gen_dataset.schema_version")
        if v is not None and v.split(".")[0] != SCHEMA_MAJOR:
            raise DatasetError(
                f"{self.root}: schema version {v}, this reader understands {SCHEMA_MAJOR}.x"
            )

    @property
    def metadata(self) -> Dict[str, str]:
        """Key-value metadata of the first shard (``gen_dataset.*`` keys)."""
        return dict(self._meta)

    @property
    def params(self) -> Dict[str, Any]:
        """The row-affecting parameters the dataset was generated with."""
        if self.manifest is not None and "params" in self.manifest:
            return self.manifest["params"]
        return json.loads(self._meta.get("gen_dataset.params", "{}"))

    @property
    def cube(self) -> Tuple[Tuple[float, ...], Tuple[float, ...]]:
        """(min, max) corners of the cube lattice positions live in."""
        raw = self._meta.get("gen_dataset.cube")
        if raw is None:
            return DEFAULT_CUBE
        c = json.loads(raw)
        return (tuple(float(v) for v in c["min"]), tuple(float(v) for v in c["max"]))

    @property
    def partial(self) -> bool:
        """True when the manifest says some ranks had not completed (or there is none)."""
        return self.manifest is None or bool(self.manifest.get("partial", False))

    @staticmethod
    def _shape(r: Dict[str, Any]) -> Shape:
        return Shape(
            shape_id=r["shape_id"],
            source=r["source"],
            dataset=r["dataset"],
            category=r.get("category"),
            points_shard=r["points_shard"],
            row_group=int(r["row_group"]),
            depth=int(r["depth"]),
            scale=float(r["scale"]),
            offset=(float(r["offset_x"]), float(r["offset_y"]), float(r["offset_z"])),
            points=int(r["points"]),
            inside=int(r["inside"]),
            outside=int(r["outside"]),
            null=int(r["null"]),
            row=r,
        )

    # -- shapes ---------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self.shapes)

    def __iter__(self) -> Iterator[Shape]:
        return iter(self.shapes)

    def __getitem__(self, key: Union[int, str]) -> Shape:
        return self.shape(key)

    def __repr__(self) -> str:
        return (
            f"Dataset({self.root!r}: {len(self.shapes)} shapes in "
            f"{len(self.points_shards)} shards)"
        )

    def shape(self, key: Union[int, str, Shape]) -> Shape:
        """A shape by index in :attr:`shapes`, by id, or itself."""
        if isinstance(key, Shape):
            return key
        if isinstance(key, str):
            try:
                return self.shapes[self._by_id[key]]
            except KeyError:
                raise KeyError(f"{self.root}: no shape {key!r}") from None
        return self.shapes[key]

    def shapes_in(self, points_shard: str) -> List[Shape]:
        """The shapes of one points shard, in row-group order."""
        return sorted(
            (s for s in self.shapes if s.points_shard == points_shard), key=lambda s: s.row_group
        )

    def path(self, rel: str) -> str:
        """Absolute path of a file named relative to the dataset root."""
        return os.path.join(self.root, *rel.split("/"))

    # -- points ---------------------------------------------------------------------------

    def _open(self, rel: str) -> pq.ParquetFile:
        f = self._files.get(rel)
        if f is None:
            path = self.path(rel)
            try:
                f = pq.ParquetFile(path)
            except (OSError, pa.ArrowException) as e:
                raise DatasetError(f"{path}: not a readable points shard: {e}") from e
            if len(self._files) >= 4:
                self._files.pop(next(iter(self._files)))
            self._files[rel] = f
        return f

    def read(self, shape: Union[int, str, Shape], columns: Optional[Sequence[str]] = None) -> pa.Table:
        """One shape's rows: its row group of its points shard, and nothing else of the file.

        ``columns`` selects columns (all by default). The rows are checked to belong to the
        shape, so a shapes table that does not match its points shard is an error.
        """
        s = self.shape(shape)
        f = self._open(s.points_shard)
        path = self.path(s.points_shard)
        if s.row_group >= f.num_row_groups:
            raise DatasetError(
                f"{path}: shape {s.shape_id!r} is in row group {s.row_group}, the file has "
                f"{f.num_row_groups}"
            )
        cols = None if columns is None else list(dict.fromkeys(list(columns) + ["shape_id"]))
        try:
            t = f.read_row_group(s.row_group, columns=cols)
        except (OSError, pa.ArrowException) as e:
            raise DatasetError(f"{path}: row group {s.row_group} unreadable: {e}") from e
        ids = t.column("shape_id").unique()
        if t.num_rows != s.points or (t.num_rows and ids.to_pylist() != [s.shape_id]):
            raise DatasetError(
                f"{path}: row group {s.row_group} holds {t.num_rows} rows of "
                f"{ids.to_pylist()[:3]}, the shapes table says {s.points} rows of {s.shape_id!r}"
            )
        if columns is not None and "shape_id" not in columns:
            t = t.drop_columns(["shape_id"])
        return t

    def has_xyz(self) -> bool:
        """True when the points shards carry the optional x, y, z columns."""
        if not self.points_shards:
            return False
        return "x" in self._open(self.points_shards[0]).schema_arrow.names

    def positions(self, i: np.ndarray, j: np.ndarray, k: np.ndarray, depth: int) -> np.ndarray:
        """Cube positions of lattice points, ``(n, 3)`` float32: ``min + (i, j, k) * side / 2^D``.

        Computed in float64 and rounded once, the same way the generator writes ``x, y, z``.
        """
        lo, hi = self.cube
        axes = [np.asarray(i), np.asarray(j), np.asarray(k)]
        out = np.empty((axes[0].shape[0], 3), dtype=np.float32)
        for a, (c, l, u) in enumerate(zip(axes, lo, hi)):
            h = (float(u) - float(l)) / float(1 << depth)
            out[:, a] = c.astype(np.float64) * h + float(l)
        return out

    def _columns(self, s: Shape, xyz: bool) -> Dict[str, np.ndarray]:
        cols = ["i", "j", "k", "label", "sdf"] + (["x", "y", "z"] if xyz else [])
        t = self.read(s, columns=cols)
        return {c: t.column(c).to_numpy() for c in cols}

    def _arrays(self, s: Shape, c: Dict[str, np.ndarray], idx: Optional[np.ndarray],
                xyz: bool) -> Dict[str, np.ndarray]:
        pick = (lambda a: a) if idx is None else (lambda a: a[idx])
        i, j, k = pick(c["i"]), pick(c["j"]), pick(c["k"])
        if xyz:
            p = np.stack([pick(c["x"]), pick(c["y"]), pick(c["z"])], axis=-1)
        else:
            p = self.positions(i, j, k, s.depth)
        return {
            "xyz": np.ascontiguousarray(p, dtype=np.float32),
            "sdf": pick(c["sdf"]),
            "label": pick(c["label"]),
            "ijk": np.stack([i, j, k], axis=-1),
        }

    def points(self, shape: Union[int, str, Shape], xyz: bool = False) -> Dict[str, np.ndarray]:
        """One shape's rows as numpy arrays: ``xyz`` (n, 3) float32, ``sdf``, ``label``, ``ijk``.

        Positions come from the lattice (``xyz=False``) or from the stored x, y, z columns
        (``xyz=True``; the dataset must have been generated with ``--xyz``).
        """
        s = self.shape(shape)
        return self._arrays(s, self._columns(s, xyz), None, xyz)

    def sample(self, shape: Union[int, str, Shape], n: int, balance: Any = None, seed: Any = 0,
               xyz: bool = False) -> Dict[str, np.ndarray]:
        """``n`` points of one shape, drawn as :func:`gen_dataset.sampling.sample` does.

        Returns the keys of :meth:`points` for the drawn rows, plus ``index`` (their row
        numbers within the shape). Positions are computed for the drawn rows only.
        """
        from .sampling import sample_indices

        s = self.shape(shape)
        c = self._columns(s, xyz)
        idx = sample_indices(c["label"], n, balance=balance, seed=seed)
        out = self._arrays(s, c, idx, xyz)
        out["index"] = idx
        return out

    # -- per-shape tables (surface/, samples/: see gen_dataset.tables) ----------------------

    def surface(self, shape: Union[int, str, Shape], set: Optional[int] = None) -> Dict[str, np.ndarray]:
        """One surface point cloud of a shape (``--surface-points``): see :func:`gen_dataset.tables.surface`."""
        from .tables import surface

        return surface(self, shape, set)

    def samples(self, shape: Union[int, str, Shape], kind: Optional[str] = None) -> Dict[str, Any]:
        """One query point set of a shape (``--samples``): see :func:`gen_dataset.tables.samples`."""
        from .tables import samples

        return samples(self, shape, kind)

    # -- integrity ------------------------------------------------------------------------

    def verify(self) -> List[str]:
        """Checks every shard against the manifest's sizes and SHA-256; returns the problems."""
        if self.manifest is None:
            return [f"{self.root}: no manifest.json to verify against"]
        problems = []
        for s in self.manifest["shards"]:
            files = [(s[k], s[f"{k}_bytes"], s[f"{k}_sha256"]) for k in ("points", "shapes")]
            files += [(t["file"], t["bytes"], t["sha256"]) for t in s.get("tables", [])]
            for rel, want_size, want_sha in files:
                path = self.path(rel)
                h = hashlib.sha256()
                try:
                    with open(path, "rb") as f:
                        for block in iter(lambda: f.read(1 << 20), b""):
                            h.update(block)
                    size = os.path.getsize(path)
                except OSError as e:
                    problems.append(f"{path}: {e}")
                    continue
                if size != want_size:
                    problems.append(f"{path}: {size} bytes, the manifest says {want_size}")
                elif h.hexdigest() != want_sha:
                    problems.append(f"{path}: SHA-256 differs from the manifest")
        return problems

    # -- pickling (DataLoader workers) ------------------------------------------------------

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        state["_files"] = {}
        return state


def open_dataset(root: PathLike) -> Dataset:
    """Opens a dataset folder (see :class:`Dataset`)."""
    return Dataset(root)
