"""Opens a gen-dataset output folder: its shards, its shapes (a view that subsets narrow), and
one shape's rows (one row group of one shard, read alone)."""

from __future__ import annotations

import copy
import glob
import hashlib
import json
import os
from typing import Any, Dict, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .arrays import FIELDS, ShapeArrays, check_fields, columns_for, positions
from .errors import DatasetError
from .shapes import Key, Shape, Shapes

#: Label values of the points table.
INSIDE, OUTSIDE, NULL = 0, 1, 2
#: Label names, indexed by label value.
LABEL_NAMES = ("inside", "outside", "null")

#: Schema version this reader understands (major version must match).
SCHEMA_MAJOR = "1"

#: The cube every shape is mapped into, unless the shard metadata says otherwise.
DEFAULT_CUBE = ((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))

PathLike = Union[str, "os.PathLike[str]"]


def _kv(md: pq.FileMetaData) -> Dict[str, str]:
    raw = md.metadata or {}
    return {k.decode(): v.decode() for k, v in raw.items()}



def _shard_pairs(root: str) -> Tuple[Optional[Dict[str, Any]], List[Tuple[str, str]]]:
    """The manifest (if any) and the (points, shapes) shard pairs of a dataset folder."""
    mpath = os.path.join(root, "manifest.json")
    if os.path.exists(mpath):
        try:
            with open(mpath, "r", encoding="utf-8") as f:
                manifest = json.load(f)
            return manifest, [(s["points"], s["shapes"]) for s in manifest["shards"]]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise DatasetError(f"{mpath}: not a readable manifest: {e}") from e
    pairs = []
    for shapes in sorted(glob.glob(os.path.join(root, "shapes", "part-*.parquet"))):
        name = os.path.basename(shapes)
        pairs.append((f"points/{name}", f"shapes/{name}"))
    if not pairs:
        raise DatasetError(
            f"{root}: no manifest.json and no shard in shapes/ (is this a gen-dataset output "
            "folder?)")
    return None, pairs


class Dataset:
    """A gen-dataset output folder, opened for reading; or a subset of one (:meth:`subset`).

    Shards are listed from ``manifest.json`` when it exists, else from the committed shard
    pairs in ``shapes/`` (a points shard without its shapes file is not committed and is
    ignored). Nothing but the shapes tables and footers is read when opening.

    ``ds.shapes`` is an immutable :class:`~gen_dataset.shapes.Shapes` view, sorted by id in
    the full dataset; every shape keeps its global ``index`` and ``category_index`` in every
    subset (see :mod:`gen_dataset.shapes`). ``len(ds)``, ``ds[i]``, ``ds["id"]``,
    ``"id" in ds`` and iteration are those of ``ds.shapes``.
    """

    def __init__(self, root: PathLike, sources: Optional[PathLike] = None):
        self.root = os.fspath(root)
        #: Where the source meshes are now when they moved (``sources=DIR``), or None.
        self.sources: Optional[str] = None if sources is None else os.fspath(sources)
        if not os.path.isdir(self.root):
            raise DatasetError(f"{self.root}: not a directory")
        self.manifest, pairs = _shard_pairs(self.root)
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
        table = pa.concat_tables(tables, promote_options="default") if tables else pa.table({})
        rows = table.to_pylist()
        order = sorted(range(len(rows)), key=lambda n: rows[n]["shape_id"])
        for a, b in zip(order, order[1:]):
            if rows[a]["shape_id"] == rows[b]["shape_id"]:
                raise DatasetError(f"{self.root}: shape id {rows[a]['shape_id']!r} appears twice")
        self._table: pa.Table = table.take(order) if rows else table
        self._categories = tuple(sorted({r["category"] for r in rows
                                         if r.get("category") is not None}))
        cat = {c: n for n, c in enumerate(self._categories)}
        everything = Shapes.full(self._shape(rows[n], g, cat) for g, n in enumerate(order))
        self._all: Shapes = everything
        self._view: Shapes = everything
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
    def _shape(r: Dict[str, Any], index: int, categories: Dict[str, int]) -> Shape:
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
            index=index,
            category_index=categories.get(r.get("category"), -1),
            row=r,
        )

    # -- shapes and subsets ---------------------------------------------------------------

    @property
    def shapes(self) -> Shapes:
        """The shapes of this dataset (or subset), an immutable view."""
        return self._view

    @shapes.setter
    def shapes(self, value: Any) -> None:
        raise AttributeError("ds.shapes cannot be assigned (lookups would go stale): "
                             "use ds.subset(ids=...) for a consistent view")

    @property
    def shapes_table(self) -> pa.Table:
        """This view's rows of the shapes table as one ``pyarrow.Table``, in ``shapes`` order."""
        if self._view is self._all:
            return self._table
        return self._table.take(pa.array(self._view.indices))

    @property
    def full(self) -> "Dataset":
        """The whole dataset this view is part of (itself when it is whole)."""
        return self._with_view(self._all)

    @property
    def is_subset(self) -> bool:
        """True for a view of only some of the dataset's shapes."""
        return len(self._view) != len(self._all)

    @property
    def categories(self) -> Tuple[str, ...]:
        """Category names of the full dataset, sorted: ``shape.category_index`` indexes it."""
        return self._categories

    def _with_view(self, view: Shapes) -> "Dataset":
        if view is self._view:
            return self
        other = copy.copy(self)           # shares the shapes, metadata and open files
        other._view = view
        return other

    def subset(self, ids: Any = None, categories: Any = None, split: Any = None,
               fraction: Optional[float] = None, seed: Any = 0,
               exclude: Any = None) -> "Dataset":
        """A view of the shapes of this view that pass every filter given.

        - ``ids``: shape ids, global indices or Shapes (each must be in this view);
        - ``categories``: names or category numbers (``ds.categories``);
        - ``split``: a split file: ``"train.lst"``, ``("all.csv", "train")`` (ShapeNet's
          split CSV), ``("data/ShapeNet", "train")`` (occupancy_networks' ``*/train.lst``) or
          a :class:`~gen_dataset.subsets.Split` (see :mod:`gen_dataset.subsets`);
        - ``exclude``: ids, Shapes, a Split or another view to leave out;
        - ``fraction`` (with ``seed``): that share of what is left, chosen by a hash of the id
          and the seed, so the same ids and seed give the same shapes however the dataset
          was sharded; ``subset(exclude=part)`` is the rest.

        Shapes keep their order, global index and category number.
        """
        from .subsets import select

        keep = select(self._view, self._categories, ids=ids, categories=categories,
                      split=split, fraction=fraction, seed=seed, exclude=exclude)
        return self._with_view(self._all.view(keep))

    def __len__(self) -> int:
        return len(self._view)

    def __iter__(self) -> Iterator[Shape]:
        return iter(self._view)

    def __getitem__(self, key: Union[int, str, Shape, slice]) -> Any:
        if isinstance(key, slice):
            return self._view[key]
        return self.shape(key)

    def __contains__(self, key: object) -> bool:
        return key in self._view

    def __repr__(self) -> str:
        part = f"{len(self._view)} of {len(self._all)}" if self.is_subset else f"{len(self._view)}"
        return f"Dataset({self.root!r}: {part} shapes in {len(self.points_shards)} shards)"

    def shape(self, key: Key) -> Shape:
        """A shape of this view by position, by id, or itself (checked to be in the view)."""
        try:
            return self._view[key]
        except KeyError as e:
            raise KeyError(f"{self.root}: {e.args[0]}") from None

    def shapes_in(self, points_shard: str) -> List[Shape]:
        """The shapes of this view in one points shard, in row-group order."""
        return sorted((s for s in self._view if s.points_shard == points_shard),
                      key=lambda s: s.row_group)

    def path(self, rel: str) -> str:
        """Absolute path of a file named relative to the dataset root."""
        return os.path.join(self.root, *rel.split("/"))

    # -- reading row groups ---------------------------------------------------------------

    def _open(self, rel: str, table: str = "points") -> pq.ParquetFile:
        """The shard ``rel`` with its footer parsed, kept open for the next reads (up to 8)."""
        f = self._files.get(rel)
        if f is None:
            path = self.path(rel)
            try:
                f = pq.ParquetFile(path)
            except (OSError, pa.ArrowException) as e:
                raise DatasetError(f"{path}: not a readable {table} shard: {e}") from e
            if len(self._files) >= 8:
                self._files.pop(next(iter(self._files)))
            self._files[rel] = f
        return f

    def columns_of(self, rel: str) -> List[str]:
        """Column names of a shard (relative path)."""
        return list(self._open(rel).schema_arrow.names)

    def read_group(self, rel: str, row_group: int, shape: Shape,
                   columns: Optional[Sequence[str]] = None, rows: Optional[int] = None,
                   table: str = "points") -> pa.Table:
        """Row group ``row_group`` of the shard ``rel``: one shape's rows of a table.

        The one place a shape's rows are read (any table whose rows carry ``shape_id``). A
        column the file lacks is a :class:`DatasetError` naming the file and the column; the
        rows are checked to be ``shape``'s (and ``rows`` of them, when given).
        """
        f = self._open(rel, table)
        path = self.path(rel)
        if row_group >= f.num_row_groups:
            raise DatasetError(f"{path}: shape {shape.shape_id!r} is in row group {row_group}, "
                               f"the file has {f.num_row_groups}")
        if columns is not None:
            have = f.schema_arrow.names
            unknown = [c for c in columns if c not in have]
            if unknown:
                raise DatasetError(
                    f"{path}: no column {', '.join(map(repr, unknown))} in this {table} shard "
                    f"(its columns: {', '.join(have)})")
        cols = None if columns is None else list(dict.fromkeys(list(columns) + ["shape_id"]))
        try:
            t = f.read_row_group(row_group, columns=cols)
        except (OSError, pa.ArrowException) as e:
            raise DatasetError(f"{path}: row group {row_group} unreadable: {e}") from e
        ids = t.column("shape_id").unique().to_pylist()
        want = shape.points if rows is None and table == "points" else rows
        if (want is not None and t.num_rows != want) or (t.num_rows and ids != [shape.shape_id]):
            raise DatasetError(
                f"{path}: row group {row_group} holds {t.num_rows} rows of {ids[:3]}, the "
                f"shapes table says {want} rows of {shape.shape_id!r}")
        if columns is not None and "shape_id" not in columns:
            t = t.drop_columns(["shape_id"])
        return t

    def read(self, shape: Key, columns: Optional[Sequence[str]] = None) -> pa.Table:
        """One shape's points rows: its row group of its shard, and nothing else of the file.

        ``columns`` selects columns (all by default); an unknown one is a
        :class:`DatasetError` naming the file and the column. The rows are checked to belong
        to the shape, so a shapes table that does not match its points shard is an error.
        """
        s = self.shape(shape)
        return self.read_group(s.points_shard, s.row_group, s, columns, rows=s.points)

    def has_xyz(self) -> bool:
        """True when the points shards carry the optional x, y, z columns."""
        if not self.points_shards:
            return False
        return "x" in self.columns_of(self.points_shards[0])

    def positions(self, i: np.ndarray, j: np.ndarray, k: np.ndarray, depth: int) -> np.ndarray:
        """Cube positions of lattice points, ``(n, 3)`` float32: ``min + (i, j, k) * side / 2^D``.

        Computed in float64 and rounded once, the same way the generator writes ``x, y, z``.
        """
        return positions(i, j, k, depth, self.cube)

    # -- points ---------------------------------------------------------------------------

    def default_fields(self, shape: Key) -> Tuple[str, ...]:
        """Every field but ``mask`` (``surface`` only when the shard has the column)."""
        have = self.columns_of(self.shape(shape).points_shard)
        return tuple(f for f in FIELDS if f != "mask" and (f != "surface" or "surface" in have))

    def arrays(self, shape: Key, fields: Optional[Sequence[str]] = None,
               xyz: bool = False) -> ShapeArrays:
        """The columns ``fields`` need of one shape's rows, read once, as :class:`ShapeArrays`
        (draw from them many times, e.g. ``ds.arrays(s).draw(n, seed=e)``).

        ``xyz=True`` reads the stored x, y, z columns when the dataset has them; positions
        computed from the lattice are bit-for-bit the same.
        """
        s = self.shape(shape)
        fields = self.default_fields(s) if fields is None else check_fields(fields)
        stored = xyz and "x" in self.columns_of(s.points_shard)
        cols = columns_for(fields, stored_xyz=stored, labels=True)
        t = self.read(s, columns=cols)
        return ShapeArrays(s, {c: t.column(c).to_numpy() for c in cols}, self.cube)

    def points(self, shape: Key, xyz: bool = False, fields: Optional[Sequence[str]] = None,
               sdf_fill: Optional[float] = None) -> Dict[str, np.ndarray]:
        """One shape's rows as numpy arrays, one per field (see :mod:`gen_dataset.arrays`).

        By default ``xyz`` (n, 3) float32, ``ijk`` (n, 3) uint16, ``sdf`` float32, ``label``,
        ``level`` and ``surface`` uint8; ``fields`` picks (and ``"mask"`` adds the bool
        ``label != 2``). ``sdf`` is NaN on null rows unless ``sdf_fill`` gives a value. Only
        the columns the fields need are read.
        """
        s = self.shape(shape)
        fields = self.default_fields(s) if fields is None else check_fields(fields)
        return self.arrays(s, fields, xyz=xyz).take(None, fields, sdf_fill)

    def sample(self, shape: Key, n: int, balance: Any = None, seed: Any = 0, xyz: bool = False,
               fields: Optional[Sequence[str]] = None,
               sdf_fill: Optional[float] = None) -> Dict[str, np.ndarray]:
        """``n`` points of one shape, drawn as :func:`gen_dataset.sampling.sample` does.

        Returns the fields of :meth:`points` for the drawn rows, plus ``index`` (their row
        numbers within the shape). ``balance=None`` is uniform over the shape's rows, i.e.
        over octree corners (dense near the surface), not over the volume.
        """
        s = self.shape(shape)
        fields = self.default_fields(s) if fields is None else check_fields(fields)
        return self.arrays(s, fields, xyz=xyz).draw(n, balance, seed, fields, sdf_fill)

    # -- per-shape tables (surface/, samples/: see gen_dataset.tables) ----------------------

    def surface(self, shape: Union[int, str, Shape], set: Optional[int] = None) -> Dict[str, np.ndarray]:
        """One surface point cloud of a shape (``--surface-points``): see :func:`gen_dataset.tables.surface`."""
        from .tables import surface

        return surface(self, shape, set)

    def samples(self, shape: Union[int, str, Shape], kind: Optional[str] = None) -> Dict[str, Any]:
        """One query point set of a shape (``--samples``): see :func:`gen_dataset.tables.samples`."""
        from .tables import samples

        return samples(self, shape, kind)

    def views(self, shape: Union[int, str, Shape], decode: bool = True,
              maps: Optional[Sequence[str]] = None) -> Dict[str, Any]:
        """A shape's rendered views and cameras (``--views``), of the maps ``maps`` (default
        all): see :func:`gen_dataset.views.views`."""
        from .views import views

        return views(self, shape, decode, maps)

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

    # -- sources --------------------------------------------------------------------------

    def source_root(self, shape: Key) -> Optional[str]:
        """The absolute folder the run that wrote ``shape`` started in
        (``gen_dataset.source_root`` of its points shard): relative sources are relative to
        it. None for datasets written before it was recorded."""
        s = self.shape(shape)
        return _kv(self._open(s.points_shard).metadata).get("gen_dataset.source_root")

    def source_path(self, shape: Key) -> str:
        """Where ``shape``'s source file is now, as ``gen-dataset eval`` finds it: under
        ``sources`` (the recorded path, then each of its tails), the path itself when
        absolute, else under :meth:`source_root`, else from the current folder. ``demo:`` and
        ``procedural:`` sources are returned as they are (``load_mesh`` takes them); so are
        several files (``;``) and 3D-FRONT rooms (``#``). A :class:`DatasetError` lists the
        paths tried when none exists."""
        s = self.shape(shape)
        src = s.source
        if src.startswith(("demo:", "procedural:")) or ";" in src or "#" in src:
            return src
        tried = []
        parts = [p for p in src.replace("\\", "/").split("/") if p not in ("", ".", "..")]
        if self.sources is not None:
            tried += [os.path.join(self.sources, *parts[n:]) for n in range(len(parts))]
        if os.path.isabs(src):
            tried.append(src)
        else:
            root = self.source_root(s)
            if root is not None:
                tried.append(os.path.join(root, src))
            tried.append(src)
        for t in tried:
            if os.path.exists(t):
                return os.path.abspath(t)
        raise DatasetError(f"shape {s.shape_id!r}: source {src} not found (tried "
                           f"{', '.join(tried)}); open the dataset with sources=DIR when the "
                           "meshes moved")

    # -- pickling (DataLoader workers) ------------------------------------------------------

    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        state["_files"] = {}
        return state


def open_dataset(root: PathLike, sources: Optional[PathLike] = None) -> Dataset:
    """Opens a dataset folder (see :class:`Dataset`); ``sources``: where the source meshes
    are now when they moved since the run (see :meth:`Dataset.source_path`)."""
    return Dataset(root, sources=sources)
