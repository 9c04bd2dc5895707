"""ds.subset(ids=, categories=, split=, fraction=, seed=, exclude=): consistent views, and
split files (ShapeNet's split CSV, occupancy_networks-style .lst files)."""

import pytest

import gen_dataset as gd

CHAIR = "03001627/e6a27ced53cf9d5a6823331d2d47471f"
CAR = "02958343/6dc915d2efaf5edd205c875d905de4c4"
CABINET = "02933112/f30570f134f9c9c6aa45633aeb6c7a34"


def ids(ds):
    return [s.shape_id for s in ds]


def test_subset_by_ids_indices_and_shapes_keeps_order_and_indices(single):
    ds = gd.open(single)
    sub = ds.subset(ids=["torus", "sphere", "hemisphere.obj"])
    assert ids(sub) == ["hemisphere.obj", "sphere", "torus"]       # dataset order, not ours
    assert [s.index for s in sub] == [ds[i].index for i in ids(sub)]
    assert ids(ds.subset(ids=[0, 6])) == [ds[0].shape_id, ds[6].shape_id]
    assert ids(ds.subset(ids=sub.shapes)) == ids(sub) == ids(ds.subset(ids=sub))
    assert ids(sub.subset(ids=["torus"])) == ["torus"]              # a subset of a subset
    with pytest.raises(KeyError, match="'nope' not in this dataset view"):
        ds.subset(ids=["torus", "nope"])
    with pytest.raises(KeyError, match="'spot.obj' not in this dataset view"):
        sub.subset(ids=["spot.obj"])


def test_subset_by_category_name_or_number(single):
    ds = gd.open(single)
    for n, name in enumerate(ds.categories):
        by_name = ds.subset(categories=name)
        assert ids(by_name) == [s.shape_id for s in ds if s.category == name]
        assert ids(ds.subset(categories=[n])) == ids(by_name)
    both = ds.subset(categories=list(ds.categories[:2]))
    assert len(both) == sum(1 for s in ds if s.category in ds.categories[:2])
    with pytest.raises(KeyError, match="no category 'chair'; the dataset has"):
        ds.subset(categories=["chair"])


def test_fraction_is_seeded_nested_and_does_not_depend_on_sharding(single, multi):
    a, b = gd.open(single), gd.open(multi)
    half = a.subset(fraction=0.5, seed=3)
    assert len(half) == 4                                         # round(3.5) up
    assert ids(half) == ids(b.subset(fraction=0.5, seed=3))       # same ids, other shards
    assert ids(half) == ids(a.subset(fraction=0.5, seed=3))       # deterministic
    small = a.subset(fraction=0.3, seed=3)
    assert len(small) == 2 and set(ids(small)) <= set(ids(half))  # nested
    seeds = {tuple(ids(a.subset(fraction=0.5, seed=s))) for s in range(6)}
    assert len(seeds) > 1                                         # the seed matters
    rest = a.subset(exclude=half)
    assert not set(ids(rest)) & set(ids(half)) and len(rest) + len(half) == 7
    with pytest.raises(ValueError, match="fraction=0"):
        a.subset(fraction=0)


def write_csv(path, rows):
    path.write_text("id,synsetId,subSynsetId,modelId,split\n" + "".join(
        f"{n},{syn.lstrip('0')},{syn.lstrip('0')},{model},{split}\n"
        for n, (syn, model, split) in enumerate(rows)))
    return path


def test_shapenet_split_csv(shapenet, tmp_path):
    ds = gd.open(shapenet)
    rows = [(*CHAIR.split("/"), "train"), (*CAR.split("/"), "test"),
            (*CABINET.split("/"), "val"), ("02691156", "notgenerated", "train")]
    csv = write_csv(tmp_path / "all.csv", rows)
    assert ids(ds.subset(split=(csv, "train"))) == [CHAIR]       # the missing one is skipped
    assert ids(ds.subset(split=(str(csv), "test"))) == [CAR]
    sp = gd.read_split(csv, "val")
    assert sp.matches(CABINET) and not sp.matches(CAR) and len(sp) == 1
    assert ids(ds.subset(split=sp)) == [CABINET]
    train, val, test = (ds.subset(split=(csv, n)) for n in ("train", "val", "test"))
    assert sorted(ids(train) + ids(val) + ids(test)) == ids(ds)   # the splits partition it
    with pytest.raises(gd.DatasetError, match=f"{csv}: no split 'tset'; its splits are"):
        ds.subset(split=(csv, "tset"))
    with pytest.raises(gd.DatasetError, match=f"{csv}: a split CSV with splits"):
        ds.subset(split=csv)
    with pytest.raises(gd.DatasetError, match="a split name needs its file"):
        ds.subset(split="train")
    bad = tmp_path / "bad.csv"
    bad.write_text("id,synsetId,split\n1,3001627,train\n")
    with pytest.raises(gd.DatasetError, match=f"{bad}: the split CSV has no modelId column"):
        ds.subset(split=(bad, "train"))


def test_occupancy_networks_lst_files(shapenet, tmp_path):
    ds = gd.open(shapenet)
    root = tmp_path / "ShapeNet"
    for full, split in ((CHAIR, "train"), (CAR, "train"), (CABINET, "test")):
        syn, model = full.split("/")
        (root / syn).mkdir(parents=True, exist_ok=True)
        with open(root / syn / f"{split}.lst", "a") as f:
            f.write(f"{model}\n")
    (root / "03001627" / "test.lst").write_text("# none of the chairs\n\n")
    # one category's file: bare model ids, the synset from the folder name
    assert ids(ds.subset(split=root / "03001627" / "train.lst")) == [CHAIR]
    # the folder of one split over every category
    assert ids(ds.subset(split=(root, "train"))) == [CAR, CHAIR]
    assert ids(ds.subset(split=(root, "test"))) == [CABINET]
    # full ids anywhere, bare ids outside a synset folder match the last part of an id
    other = tmp_path / "lists"
    other.mkdir()
    (other / "mixed.lst").write_text(f"{CAR}\n{CABINET.split('/')[1]}\n")
    assert ids(ds.subset(split=other / "mixed.lst")) == [CABINET, CAR]
    (other / "foreign.lst").write_text("02691156/aaaa\nbbbb\n")
    with pytest.raises(gd.DatasetError, match="foreign.lst: none of its 2 ids is a shape"):
        ds.subset(split=other / "foreign.lst")
    with pytest.raises(gd.DatasetError, match="no val.lst in it"):
        ds.subset(split=(root, "val"))
    with pytest.raises(gd.DatasetError, match="a list of ids is one split"):
        ds.subset(split=(other / "mixed.lst", "train"))


def test_filters_combine(shapenet, tmp_path):
    ds = gd.open(shapenet)
    csv = write_csv(tmp_path / "all.csv", [(*CHAIR.split("/"), "train"),
                                           (*CAR.split("/"), "train"),
                                           (*CABINET.split("/"), "test")])
    train = ds.subset(split=(csv, "train"))
    assert ids(train.subset(categories="car")) == [CAR]
    assert ids(ds.subset(split=(csv, "train"), categories=["chair", "cabinet"])) == [CHAIR]
    assert ids(ds.subset(split=(csv, "train"), exclude=[CAR])) == [CHAIR]
    assert len(ds.subset(split=(csv, "train"), fraction=0.5, seed=1)) == 1
