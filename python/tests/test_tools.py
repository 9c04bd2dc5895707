"""Common tools read the shards as they are: DuckDB, polars, pyarrow.dataset, HF datasets."""

import json

import numpy as np
import pyarrow.compute as pc
import pyarrow.dataset as pads
import pytest

import gen_dataset as gd
from conftest import REPO


def totals(ds):
    """Per-label totals of the shapes table."""
    return [sum(s.counts[label] for s in ds) for label in range(3)]


def test_duckdb_per_label_counts_over_all_shards_equal_the_shapes_table(multi):
    duckdb = pytest.importorskip("duckdb")
    ds = gd.open(multi)
    con = duckdb.connect()
    rows = con.execute(
        f"SELECT label, count(*) FROM read_parquet('{multi}/points/*.parquet') "
        "GROUP BY label ORDER BY label").fetchall()
    counted = [0, 0, 0]
    for label, n in rows:
        counted[label] = n
    shapes = con.execute(
        f"SELECT sum(inside), sum(outside), sum(\"null\"), count(*) "
        f"FROM read_parquet('{multi}/shapes/*.parquet')").fetchone()
    assert counted == totals(ds) == [int(v) for v in shapes[:3]]
    assert shapes[3] == len(ds) == 7
    m = ds.manifest["totals"]
    assert counted == [m["inside"], m["outside"], m["null"]]
    # per shape too, and null rows are exactly the NaN distances
    per_shape = dict(con.execute(
        f"SELECT shape_id, count(*) FILTER (WHERE isnan(sdf)) "
        f"FROM read_parquet('{multi}/points/*.parquet') GROUP BY shape_id").fetchall())
    assert per_shape == {s.shape_id: s.null for s in ds}


# Arrow types as schemas/*.json spell them, and the polars type each must read as.
POLARS_TYPES = {
    "UInt8": "UInt8", "UInt16": "UInt16", "UInt32": "UInt32", "UInt64": "UInt64",
    "Float32": "Float32", "Float64": "Float64", "Utf8": "String",
    "Dictionary(Int32, Utf8)": "Categorical",
}


@pytest.mark.parametrize("table", ["points", "shapes"])
def test_polars_reads_every_column_with_the_expected_type(multi, table):
    pl = pytest.importorskip("polars")
    schema = json.loads((REPO / "schemas" / f"{table}.json").read_text())
    df = pl.read_parquet(f"{multi}/{table}/*.parquet")
    assert df.columns == [c["name"] for c in schema["columns"]]
    for c in schema["columns"]:
        want = getattr(pl, POLARS_TYPES[c["arrow_type"]])
        assert df.schema[c["name"]] == want, (c["name"], df.schema[c["name"]], want)
    ds = gd.open(multi)
    if table == "points":
        assert df.height == sum(s.points for s in ds)
        counts = df.group_by("label").len().sort("label")
        assert counts["len"].to_list() == totals(ds)
    else:
        assert sorted(df["shape_id"].to_list()) == sorted(s.shape_id for s in ds)
    lazy = pl.scan_parquet(f"{multi}/points/*.parquet").filter(pl.col("label") == 2)
    assert lazy.select(pl.len()).collect().item() == totals(ds)[2]


def test_pyarrow_dataset_reads_the_folder_and_filters_one_shape(multi):
    ds = gd.open(multi)
    points = pads.dataset(str(multi / "points"), format="parquet")
    assert points.count_rows() == sum(s.points for s in ds)
    s = ds.shapes[4]
    t = points.to_table(filter=pc.field("shape_id") == s.shape_id)
    assert t.num_rows == s.points
    mine = ds.read(s)
    for c in ("i", "j", "k", "label", "x", "y", "z"):
        assert np.array_equal(t.column(c).to_numpy(), mine.column(c).to_numpy())
    assert np.array_equal(t.column("sdf").to_numpy(), mine.column("sdf").to_numpy(), equal_nan=True)
    shapes = pads.dataset(str(multi / "shapes"), format="parquet").to_table()
    assert pc.sum(shapes.column("points")).as_py() == points.count_rows()


def test_hugging_face_datasets_loads_the_shards(multi, tmp_path, monkeypatch):
    datasets = pytest.importorskip(
        "datasets", reason="Hugging Face datasets is not installed in this environment")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    ds = gd.open(multi)
    hf = datasets.load_dataset("parquet", data_files=f"{multi}/points/*.parquet", split="train",
                               cache_dir=str(tmp_path / "hf"))
    assert hf.num_rows == sum(s.points for s in ds)
    # Every column of the points schema, in order (the dataset was written with --xyz).
    schema = json.loads((REPO / "schemas" / "points.json").read_text())
    assert list(hf.features) == [c["name"] for c in schema["columns"]]
    labels = np.asarray(hf.with_format("numpy")["label"])
    assert np.bincount(labels, minlength=3).tolist() == totals(ds)
    first = hf[0]
    assert first["shape_id"] in {s.shape_id for s in ds}


def test_hugging_face_load_dataset_reads_the_folder_by_its_card(multi, tmp_path, monkeypatch):
    # regression (issue 20): load_dataset(OUT) mixed the points and shapes tables (CastError)
    datasets = pytest.importorskip(
        "datasets", reason="Hugging Face datasets is not installed in this environment")
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    ds = gd.open(multi)
    assert (multi / "README.md").is_file()
    points = datasets.load_dataset(str(multi), split="train", cache_dir=str(tmp_path / "hf"))
    schema = json.loads((REPO / "schemas" / "points.json").read_text())
    assert list(points.features) == [c["name"] for c in schema["columns"]]
    assert points.num_rows == sum(s.points for s in ds)
    labels = np.asarray(points.with_format("numpy")["label"])
    assert np.bincount(labels, minlength=3).tolist() == totals(ds)
    shapes = datasets.load_dataset(str(multi), "shapes", split="train",
                                   cache_dir=str(tmp_path / "hf"))
    schema = json.loads((REPO / "schemas" / "shapes.json").read_text())
    assert list(shapes.features) == [c["name"] for c in schema["columns"]]
    assert sorted(shapes["shape_id"]) == sorted(s.shape_id for s in ds)
    assert sum(shapes["points"]) == points.num_rows


def test_hugging_face_label_is_a_class_and_every_table_is_a_config(tmp_path, monkeypatch):
    # issue 40: `label` was a plain uint8; surface/samples/views had no config
    datasets = pytest.importorskip(
        "datasets", reason="Hugging Face datasets is not installed in this environment")
    pytest.importorskip("PIL", reason="views need Pillow")
    from conftest import generate

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_DATASETS_OFFLINE", "1")
    out = generate(tmp_path / "all", "--depth", "4", "--surface-points", "30",
                   "--samples", "uniform:4", "--views", "1", "--view-size", "16")
    cache = str(tmp_path / "hf")
    points = datasets.load_dataset(str(out), split="train", cache_dir=cache)
    label = points.features["label"]
    assert isinstance(label, datasets.ClassLabel)
    assert label.names == ["inside", "outside", "null"]
    assert label.int2str(2) == "null"
    ds = gd.open(out)
    counts = np.bincount(np.asarray(points.with_format("numpy")["label"]), minlength=3)
    assert counts.tolist() == totals(ds)
    samples = datasets.load_dataset(str(out), "samples", split="train", cache_dir=cache)
    assert isinstance(samples.features["label"], datasets.ClassLabel)
    assert samples.num_rows == len(ds) * 4 ** 3
    surface = datasets.load_dataset(str(out), "surface", split="train", cache_dir=cache)
    assert surface.num_rows == len(ds) * 30
    views = datasets.load_dataset(str(out), "views", split="train", cache_dir=cache)
    assert views.num_rows == len(ds)


def test_the_readers_documented_paths_read_the_points_table(multi):
    # issue 40: the root also holds README.md and manifest.json, so each reader is given
    # the table's folder (or a glob), as the card and README.md say
    import pandas as pd
    import pyarrow.parquet as pq

    ds = gd.open(multi)
    n = sum(s.points for s in ds)
    assert len(pd.read_parquet(multi / "points")) == n
    assert pq.read_table(multi / "points").num_rows == n
    assert pads.dataset(multi / "points").count_rows() == n
    pl = pytest.importorskip("polars")
    assert pl.scan_parquet(f"{multi}/points/*.parquet").select(pl.len()).collect().item() == n
    assert pl.read_parquet(f"{multi}/points/*.parquet").height == n
    duckdb = pytest.importorskip("duckdb")
    got = duckdb.sql(f"SELECT count(*) FROM read_parquet('{multi}/points/*.parquet')").fetchall()
    assert got[0][0] == n


def test_gen_dataset_metadata_is_in_the_parquet_footer(multi):
    # where the gen_dataset.* keys live, as schemas/README.md says: the file footer's
    # key-value metadata (pyarrow: read_metadata(f).metadata), not the Arrow schema's
    import pyarrow.parquet as pq

    f = sorted((multi / "points").glob("*.parquet"))[0]
    footer = pq.read_metadata(f).metadata
    assert footer[b"gen_dataset.table"] == b"points"
    assert int(footer[b"gen_dataset.depth"]) == ds_depth(multi)


def ds_depth(root):
    return gd.open(root).shapes[0].depth
