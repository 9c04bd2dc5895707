"""Opening datasets, the shapes table, and reading one shape by its row group."""

import io
import json
import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import gen_dataset as gd
from gen_dataset import dataset as gd_dataset


def same_rows(a, b):
    """Two tables hold the same columns and values (NaN equal to NaN)."""
    if a.column_names != b.column_names or a.num_rows != b.num_rows:
        return False
    for name in a.column_names:
        x, y = a.column(name), b.column(name)
        if name == "shape_id":
            if x.to_pylist() != y.to_pylist():
                return False
        elif not np.array_equal(x.to_numpy(), y.to_numpy(), equal_nan=x.type in FLOATS):
            return False
    return True


FLOATS = (pa.float32(), pa.float64())


def manifest(root):
    with open(root / "manifest.json") as f:
        return json.load(f)


def test_open_lists_every_shape_of_the_manifest_with_its_metadata(single):
    ds = gd.open(single)
    m = manifest(single)
    assert ds.manifest == m and not ds.partial
    assert ds.points_shards == [s["points"] for s in m["shards"]]
    assert sorted(s.shape_id for s in ds) == sorted(i for s in m["shards"] for i in s["shape_ids"])
    assert len(ds) == m["totals"]["shapes"] == 7
    for s in ds:
        assert s.source.split(":")[0] in ("demo", "procedural") and s.dataset == "demo"
        assert s.category is None or isinstance(s.category, str)
        assert s.depth == 5 and s.scale > 0 and len(s.offset) == 3
        assert sum(s.counts) == s.points > 0
        assert s.row["source_sha256"] and s.row["faces_kept"] > 0   # every column is there
    for key, label in (("inside", 0), ("outside", 1), ("null", 2)):
        assert sum(s.counts[label] for s in ds) == m["totals"][key]
    assert ds.shapes_table.num_rows == 7
    assert ds.metadata["gen_dataset.table"] == "shapes"
    assert ds.params["depth"] == 5 and ds.params["xyz"] is True
    assert ds.cube == ((-0.5, -0.5, -0.5), (0.5, 0.5, 0.5))
    assert ds.has_xyz()
    assert ds[ds.shapes[3].shape_id] is ds.shapes[3] and ds[3] is ds.shapes[3]
    with pytest.raises(KeyError, match="no shape 'nope'"):
        ds.shape("nope")
    assert ds.verify() == []


def test_multi_shard_dataset_has_one_shard_per_shape(multi):
    ds = gd.open(multi)
    assert len(ds.points_shards) == len(ds) == 7
    assert sorted({s.points_shard for s in ds}) == sorted(ds.points_shards)
    assert all(s.row_group == 0 for s in ds)
    assert ds.verify() == []


def test_without_manifest_the_shard_folders_give_the_same_shapes(multi, copy_of):
    root = copy_of(multi)
    os.remove(root / "manifest.json")
    with_m, without = gd.open(multi), gd.open(root)
    assert without.manifest is None and without.partial
    assert without.points_shards == sorted(with_m.points_shards)
    key = lambda s: (s.shape_id, s.points_shard, s.row_group, s.counts, s.scale, s.offset)
    assert sorted(map(key, without)) == sorted(map(key, with_m))
    assert without.verify() != []        # nothing to verify against, said so


def test_a_points_shard_without_its_shapes_file_is_not_committed(multi, copy_of):
    root = copy_of(multi)
    os.remove(root / "manifest.json")
    dropped = sorted(os.listdir(root / "shapes"))[2]
    os.remove(root / "shapes" / dropped)
    ds = gd.open(root)
    assert f"points/{dropped}" not in ds.points_shards
    assert len(ds) == 6 and all(s.points_shard != f"points/{dropped}" for s in ds)


def test_verify_names_a_damaged_shard(single, copy_of):
    root = copy_of(single)
    p = root / manifest(single)["shards"][0]["points"]
    data = bytearray(p.read_bytes())
    data[100] ^= 0xFF
    p.write_bytes(bytes(data))
    problems = gd.open(root).verify()
    assert len(problems) == 1 and str(p) in problems[0] and "SHA-256" in problems[0]


def test_bad_folders_and_files_are_errors_naming_them(tmp_path, single, copy_of):
    with pytest.raises(gd.DatasetError, match="not a directory"):
        gd.open(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(gd.DatasetError, match="no manifest.json and no shard"):
        gd.open(tmp_path / "empty")
    root = copy_of(single)
    (root / "manifest.json").write_text("{ not json")
    with pytest.raises(gd.DatasetError, match="manifest.json: not a readable manifest"):
        gd.open(root)
    os.remove(root / "manifest.json")
    shapes = sorted((root / "shapes").iterdir())[0]
    shapes.write_bytes(shapes.read_bytes()[:50])
    with pytest.raises(gd.DatasetError, match=f"{shapes}: not a readable shapes shard"):
        gd.open(root)


def test_a_truncated_points_shard_is_an_error_naming_it(single, copy_of):
    root = copy_of(single)
    ds = gd.open(root)
    p = root / ds.points_shards[0]
    p.write_bytes(p.read_bytes()[:-20])
    with pytest.raises(gd.DatasetError, match=f"{p}: not a readable points shard"):
        ds.read(0)


def test_row_group_read_returns_exactly_that_shapes_rows(single):
    ds = gd.open(single)
    whole = pq.read_table(ds.path(ds.points_shards[0]))
    ids = np.asarray(whole.column("shape_id").to_pylist())
    assert pq.ParquetFile(ds.path(ds.points_shards[0])).num_row_groups == len(ds) > 1
    for s in ds:
        t = ds.read(s)
        assert t.num_rows == s.points
        assert t.column("shape_id").unique().to_pylist() == [s.shape_id]
        assert np.bincount(t.column("label").to_numpy(), minlength=3).tolist() == list(s.counts)
        mine = whole.filter(ids == s.shape_id)      # the shape's rows found the slow way
        assert same_rows(t, mine)
        part = ds.read(s, columns=["label"])
        assert part.column_names == ["label"]


class RecordingFile(io.FileIO):
    """A file that records every byte range read from it."""

    def __init__(self, path):
        super().__init__(path, "rb")
        self.reads = []

    def read(self, size=-1):
        at = self.tell()
        data = super().read(size)
        self.reads.append((at, at + len(data)))
        return data

    def readinto(self, b):
        at = self.tell()
        n = super().readinto(b)
        self.reads.append((at, at + (n or 0)))
        return n


def test_row_group_read_reads_no_byte_of_the_other_shapes(single, monkeypatch):
    files = []
    real = pq.ParquetFile

    def recording(path, *a, **kw):
        files.append(RecordingFile(path))
        return real(files[-1], *a, **kw)

    monkeypatch.setattr(gd_dataset.pq, "ParquetFile", recording)
    ds = gd.open(single)
    target = ds.shapes[len(ds) // 2]
    md = pq.read_metadata(ds.path(target.points_shard))
    ranges = []
    for rg in range(md.num_row_groups):
        g = md.row_group(rg)
        for c in range(g.num_columns):
            col = g.column(c)
            start = col.dictionary_page_offset if col.has_dictionary_page else col.data_page_offset
            ranges.append((rg, start, start + col.total_compressed_size))
    ds._open(target.points_shard)                   # the footer, read once per file
    f = files[-1]
    f.reads.clear()
    t = ds.read(target)
    assert t.num_rows == target.points
    assert f.reads, "the row group was not read through the recorded file"
    mine = [(a, b) for rg, a, b in ranges if rg == target.row_group]
    lo, hi = min(a for a, _ in mine), max(b for _, b in mine)   # the row group's byte span
    assert hi - lo == sum(b - a for a, b in mine)               # its column chunks, contiguous
    others = [(a, b) for rg, a, b in ranges if rg != target.row_group]
    for a, b in f.reads:
        assert lo <= a and b <= hi, f"read {a}..{b} outside the row group's {lo}..{hi}"
        assert not any(a < y and x < b for x, y in others)
    assert sum(b - a for a, b in f.reads) == hi - lo           # each byte of it read once


def test_to_source_maps_the_cube_back_onto_the_recorded_box(tmp_path):
    from conftest import generate

    root = generate(tmp_path / "box", "--depth", "4", "--box", "-3,-1,-2,1,2,2")
    ds = gd.open(root)
    norm = json.loads(ds.metadata["gen_dataset.normalisation"])["box"]
    lo, hi = np.array(norm["min"], dtype=float), np.array(norm["max"], dtype=float)
    side = (hi - lo).max()                       # a non-cubic box is padded to a cube
    centre = (lo + hi) / 2
    for s in ds:
        pts = ds.points(s)
        src = s.to_source(pts["xyz"])
        expected = centre - side / 2 + pts["ijk"] * (side / 16)
        assert np.allclose(src, expected, rtol=0, atol=1e-6 * side), s.shape_id
        signed = pts["label"] != gd.NULL
        assert np.allclose(s.sdf_to_source(pts["sdf"][signed]), pts["sdf"][signed] * side)


def test_the_package_under_test_is_the_pip_installed_copy():
    site = os.environ.get("GEN_DATASET_SITE")
    if not site:
        pytest.skip("GEN_DATASET_SITE not set: testing whatever gen_dataset is importable")
    assert os.path.realpath(gd.__file__).startswith(os.path.realpath(site)), gd.__file__
