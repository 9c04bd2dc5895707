"""Reads gen-dataset output (3PSDF labels in sharded Parquet) for training::

    import gen_dataset as gd
    ds = gd.open("dataset")                        # manifest.json, else the shard folders
    ds.shapes[0].shape_id, ds.shapes[0].counts     # the shapes table, one Shape per row
    train = ds.subset(split=("all.csv", "train"))  # a view: shapes keep their global index
    batch = ds.sample(0, 16384, balance="label", seed=0)
    batch["xyz"].shape, batch["xyz"].dtype         # (16384, 3) float32 in the cube

``gen_dataset.loader`` holds the torch-free training loaders (sharding over ranks and
workers, epochs, a per-worker cache); ``gen_dataset.torch`` wraps them as PyTorch datasets.
``ds.surface`` / ``ds.samples`` read the per-shape tables, ``voxelize`` makes IF-Net input
grids and ``gen_dataset.torch.PointCloudCompletion`` yields point-cloud completion items;
``gen_dataset.loader.SampleItems`` / ``SampleStream`` (torch: ``gen_dataset.torch.ShapeSamples``)
yield query points of chosen sample sets with their targets, ``collate_samples`` batches them;
``ds.views`` reads rendered views and cameras, and ``gen_dataset.single_view`` (torch:
``gen_dataset.torch.SingleView``) yields single-view items (a view, its camera, query points).
``label(vertices, faces, depth)`` labels a mesh in memory with the generator's Rust code
(the optional native module; see ``gen_dataset.inmemory``). ``reconstruct(ds, shape,
labels)`` meshes predicted labels and ``evaluate(ds, shape, vertices, faces)`` scores a mesh
against the shape's source (native module; see ``gen_dataset.predictions``);
``ds.source_path(shape)`` finds a shape's source from any folder.
"""

from .arrays import FIELDS, ShapeArrays
from .dataset import (
    DEFAULT_CUBE,
    INSIDE,
    LABEL_NAMES,
    NULL,
    OUTSIDE,
    Dataset,
    open_dataset,
)
from .errors import DatasetError, MeshError
from .inmemory import has_native, label, load_mesh
from .predictions import evaluate, reconstruct
from .sampling import sample, sample_indices
from .completion import completion_item
from .shapes import Shape, Shapes
from .subsets import Split, read_split
from .voxel import grid_coords, grid_points, voxelize

#: Opens a dataset folder; the same as :func:`open_dataset`.
open = open_dataset

__version__ = "0.2.0"

__all__ = [
    "DEFAULT_CUBE",
    "FIELDS",
    "INSIDE",
    "LABEL_NAMES",
    "NULL",
    "OUTSIDE",
    "Dataset",
    "DatasetError",
    "MeshError",
    "Shape",
    "ShapeArrays",
    "Shapes",
    "Split",
    "open",
    "open_dataset",
    "read_split",
    "sample",
    "sample_indices",
    "completion_item",
    "grid_coords",
    "grid_points",
    "voxelize",
    "has_native",
    "label",
    "load_mesh",
    "reconstruct",
    "evaluate",
]
