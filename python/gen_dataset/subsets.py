"""Choosing subsets of a dataset's shapes: ids, categories, split files, fractions.

Split files (``read_split``):

- ShapeNet's official split CSV (a header with ``synsetId``, ``modelId`` and ``split``, e.g.
  ``id,synsetId,subSynsetId,modelId,split``): the rows of one split name. Synsets are
  written without their leading zero there; the ids are ``SYNSET/MODEL`` with the synset
  padded to 8 digits, the way the ShapeNet layout names shapes.
- occupancy_networks-style ``.lst`` files: one id per line (``#`` comments and blank lines
  skipped). A line ``SYNSET/MODEL`` (any id with a ``/``) is a full shape id. A bare
  ``MODEL`` line of a file in a folder named like a synset (8 digits, as in
  ``data/ShapeNet/02691156/train.lst``) means ``02691156/MODEL``; otherwise it matches a
  shape whose id is ``MODEL`` or ends in ``/MODEL``.
- a folder and a name: every ``FOLDER/*/NAME.lst`` (and ``FOLDER/NAME.lst``), i.e. the
  occupancy_networks layout of one split over all categories.

Ids of a split file that the dataset does not have (shapes that failed, or categories that
were not generated) are skipped; a split file none of whose ids are in the dataset is an
error.
"""

from __future__ import annotations

import csv
import glob
import hashlib
import os
from typing import Any, Collection, Dict, FrozenSet, Iterable, List, Optional, Sequence, Set, Tuple, Union

from .errors import DatasetError
from .shapes import Shape, Shapes

PathLike = Union[str, "os.PathLike[str]"]


class Split:
    """The shape ids of one split, read from a split file (see the module)."""

    def __init__(self, source: str, name: Optional[str], full: Collection[str],
                 bare: Collection[str] = ()):
        #: The file (or folder) it was read from, for messages.
        self.source = source
        #: The split's name (``train``, ``val``, ``test`` ...), when the file has several.
        self.name = name
        #: Full shape ids.
        self.full: FrozenSet[str] = frozenset(full)
        #: Bare model ids (no synset known): they match an id or its last ``/`` part.
        self.bare: FrozenSet[str] = frozenset(bare)

    def __len__(self) -> int:
        return len(self.full) + len(self.bare)

    def __repr__(self) -> str:
        name = f", {self.name!r}" if self.name else ""
        return f"Split({self.source!r}{name}: {len(self)} ids)"

    def matches(self, shape_id: str) -> bool:
        """True when the shape with this id belongs to the split."""
        if shape_id in self.full:
            return True
        if not self.bare:
            return False
        return shape_id in self.bare or shape_id.rsplit("/", 1)[-1] in self.bare


def _synset_of(folder: str) -> Optional[str]:
    name = os.path.basename(os.path.normpath(folder))
    return name if len(name) == 8 and name.isdigit() else None


def _read_lst(path: str) -> Tuple[Set[str], Set[str]]:
    try:
        with open(path, "r", encoding="utf-8") as f:
            lines = [ln.strip() for ln in f]
    except (OSError, UnicodeDecodeError) as e:
        raise DatasetError(f"{path}: not a readable split file: {e}") from e
    synset = _synset_of(os.path.dirname(os.path.abspath(path)))
    full: Set[str] = set()
    bare: Set[str] = set()
    for ln in lines:
        if not ln or ln.startswith("#"):
            continue
        if "/" in ln:
            full.add(ln)
        elif synset is not None:
            full.add(f"{synset}/{ln}")
        else:
            bare.add(ln)
    return full, bare


def _read_csv(path: str, name: Optional[str]) -> Split:
    try:
        with open(path, "r", encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise DatasetError(f"{path}: not a readable split CSV: {e}") from e
    header = [c.strip() for c in rows[0]]
    for col in ("synsetId", "modelId"):
        if col not in header:
            raise DatasetError(f"{path}: the split CSV has no {col} column (header {header})")
    syn, model = header.index("synsetId"), header.index("modelId")
    sp = header.index("split") if "split" in header else None
    names = sorted({r[sp].strip() for r in rows[1:] if sp is not None and len(r) > sp})
    if name is None and sp is not None:
        raise DatasetError(f"{path}: a split CSV with splits {names}: name one, e.g. "
                           f"subset(split=({path!r}, {(names or ['train'])[0]!r}))")
    if name is not None and sp is None:
        raise DatasetError(f"{path}: has no split column, so it has no split {name!r}")
    if name is not None and name not in names:
        raise DatasetError(f"{path}: no split {name!r}; its splits are {names}")
    ids = set()
    for n, r in enumerate(rows[1:], start=2):
        if not any(c.strip() for c in r):
            continue
        if len(r) <= max(syn, model, sp or 0):
            raise DatasetError(f"{path}: line {n}: {len(r)} columns, the header has {len(header)}")
        if sp is None or r[sp].strip() == name:
            ids.add(f"{r[syn].strip().zfill(8)}/{r[model].strip()}")
    return Split(path, name, ids)


def _is_csv(path: str) -> bool:
    if path.lower().endswith(".csv"):
        return True
    try:
        with open(path, "r", encoding="utf-8") as f:
            return "modelId" in f.readline()
    except (OSError, UnicodeDecodeError):
        return False


def read_split(path: PathLike, name: Optional[str] = None) -> Split:
    """Reads a split file: a ShapeNet split CSV (``name`` picks the split), a ``.lst`` file, or
    a folder of ``*/NAME.lst`` files (see the module). Errors name the file."""
    path = os.fspath(path)
    if os.path.isdir(path):
        if name is None:
            raise DatasetError(f"{path}: a folder of split files: name the split, e.g. "
                               f"({path!r}, 'train') for its */train.lst")
        files = sorted(glob.glob(os.path.join(path, "*", f"{name}.lst")))
        files += [p for p in [os.path.join(path, f"{name}.lst")] if os.path.isfile(p)]
        if not files:
            raise DatasetError(f"{path}: no {name}.lst in it or in its sub-folders")
        full: Set[str] = set()
        bare: Set[str] = set()
        for f in files:
            a, b = _read_lst(f)
            full |= a
            bare |= b
        return Split(path, name, full, bare)
    if not os.path.isfile(path):
        raise DatasetError(f"{path}: no such split file")
    if _is_csv(path):
        return _read_csv(path, name)
    if name is not None:
        raise DatasetError(f"{path}: a list of ids is one split; give its path alone, not "
                           f"({path!r}, {name!r})")
    full, bare = _read_lst(path)
    return Split(path, None, full, bare)


def as_split(split: Any) -> Split:
    """A :class:`Split` from what ``subset(split=...)`` takes: a Split, a path, (path, name)."""
    if isinstance(split, Split):
        return split
    if isinstance(split, tuple) and len(split) == 2:
        return read_split(split[0], split[1])
    if isinstance(split, (str, os.PathLike)):
        if isinstance(split, str) and not os.path.exists(split) and "/" not in split \
                and not split.endswith((".lst", ".txt", ".csv")):
            raise DatasetError(
                f"split={split!r}: no such file; a split name needs its file: "
                f"split=('all.csv', {split!r}) or split='path/to/{split}.lst'")
        return read_split(split)
    raise TypeError(f"split={split!r}: use a path, (path, name) or gen_dataset.read_split(...)")


def fraction_rank(shape_id: str, seed: Any) -> bytes:
    """The key shapes are ranked by for ``fraction``: SHA-256 of ``seed`` and the id."""
    return hashlib.sha256(f"{seed}\x00{shape_id}".encode("utf-8")).digest()


def _globals(shapes: Shapes, keys: Iterable[Any], what: str) -> Set[int]:
    out: Set[int] = set()
    missing: List[str] = []
    for k in keys:
        if isinstance(k, bool):
            raise TypeError(f"{what}: {k!r} is not a shape id, index or Shape")
        if isinstance(k, (str, Shape)):
            sid = k.shape_id if isinstance(k, Shape) else k
            if sid in shapes:
                out.add(shapes[sid].index)
            else:
                missing.append(repr(sid))
        elif isinstance(k, int) or hasattr(k, "__index__"):
            g = int(k)
            if shapes.has_index(g):
                out.add(g)
            else:
                missing.append(f"index {g}")
        else:
            raise TypeError(f"{what}: {k!r} is not a shape id, index or Shape")
    if missing:
        more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        raise KeyError(f"{what}: {', '.join(missing[:5])}{more} not in this dataset view")
    return out


def _category_set(shapes: Shapes, categories: Any, names: Sequence[str]) -> Set[Optional[str]]:
    if isinstance(categories, (str, int)):
        categories = [categories]
    want: Set[Optional[str]] = set()
    for c in categories:
        if c is None:
            want.add(None)
        elif isinstance(c, int) and not isinstance(c, bool):
            if not 0 <= c < len(names):
                raise KeyError(f"categories: no category {c} (there are {len(names)}: {list(names)})")
            want.add(names[c])
        elif isinstance(c, str):
            if c not in names:
                raise KeyError(f"categories: no category {c!r}; the dataset has {list(names)}")
            want.add(c)
        else:
            raise TypeError(f"categories: {c!r} is not a category name or number")
    return want


def select(shapes: Shapes, names: Sequence[str], ids: Any = None, categories: Any = None,
           split: Any = None, fraction: Optional[float] = None, seed: Any = 0,
           exclude: Any = None) -> List[int]:
    """Global indices (in view order) of the shapes of ``shapes`` that pass every filter.

    ``names`` are the dataset's category names. ``ids`` / ``exclude``: ids, global indices,
    Shapes, a view (``Shapes`` or ``Dataset``) or a ``Split``; ``categories``: names or
    category numbers; ``split``: see :func:`as_split`; ``fraction``: that share of what is
    left (rounded to the nearest count), the shapes whose ``fraction_rank`` is lowest, so the
    choice depends only on the ids and the seed (not on shard order), and a smaller
    fraction with the same seed is a subset of a larger one.
    """
    keep = [s.index for s in shapes]
    if ids is not None:
        if isinstance(ids, str):
            ids = [ids]
        if isinstance(ids, Split):
            wanted = {s.index for s in shapes if ids.matches(s.shape_id)}
        else:
            wanted = _globals(shapes, _iter_keys(ids), "ids")
        keep = [g for g in keep if g in wanted]
    if categories is not None:
        want = _category_set(shapes, categories, names)
        keep = [g for g in keep if shapes.by_index(g).category in want]
    if split is not None:
        sp = as_split(split)
        matched = [g for g in keep if sp.matches(shapes.by_index(g).shape_id)]
        if not any(sp.matches(s.shape_id) for s in shapes):
            raise DatasetError(f"{sp.source}: none of its {len(sp)} ids"
                               f"{' of split ' + repr(sp.name) if sp.name else ''} is a shape "
                               f"of this dataset view (its ids look like {shapes.ids[:2]})")
        keep = matched
    if exclude is not None:
        if isinstance(exclude, Split):
            drop = {s.index for s in shapes if exclude.matches(s.shape_id)}
        else:
            drop = _exclude_indices(shapes, exclude)
        keep = [g for g in keep if g not in drop]
    if fraction is not None:
        if not (0.0 < float(fraction) <= 1.0):
            raise ValueError(f"fraction={fraction!r}: must be in (0, 1]")
        count = int(float(fraction) * len(keep) + 0.5)
        ranked = sorted(keep, key=lambda g: fraction_rank(shapes.by_index(g).shape_id, seed))
        chosen = set(ranked[:count])
        keep = [g for g in keep if g in chosen]
    return keep


def _iter_keys(ids: Any) -> Iterable[Any]:
    if isinstance(ids, Shapes):
        return list(ids)
    if hasattr(ids, "shapes") and isinstance(getattr(ids, "shapes"), Shapes):
        return list(ids.shapes)
    return ids


def _exclude_indices(shapes: Shapes, exclude: Any) -> Set[int]:
    """Global indices to leave out; ids must be of the dataset, but need not be in the view."""
    if isinstance(exclude, str):
        exclude = [exclude]
    out: Set[int] = set()
    for k in _iter_keys(exclude):
        if isinstance(k, Shape):
            out.add(k.index)
        elif isinstance(k, str):
            out.add(shapes.index_of(k))
        elif isinstance(k, bool) or not hasattr(k, "__index__"):
            raise TypeError(f"exclude: {k!r} is not a shape id, index or Shape")
        else:
            out.add(int(k))
    return out
