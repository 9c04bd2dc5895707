"""Reads gen-dataset output (3PSDF labels in sharded Parquet) for training::

    import gen_dataset as gd
    ds = gd.open("dataset")                        # manifest.json, else the shard folders
    ds.shapes[0].shape_id, ds.shapes[0].counts     # the shapes table, one Shape per row
    batch = ds.sample(0, 16384, balance="label", seed=0)
    batch["xyz"].shape, batch["xyz"].dtype         # (16384, 3) float32 in the cube

``gen_dataset.torch.ShapePoints`` is the PyTorch iterable dataset (needs torch);
``ds.surface`` / ``ds.samples`` read the per-shape tables, ``voxelize`` makes IF-Net input
grids and ``gen_dataset.torch.PointCloudCompletion`` yields point-cloud completion items.
"""

from .dataset import (
    DEFAULT_CUBE,
    INSIDE,
    LABEL_NAMES,
    NULL,
    OUTSIDE,
    Dataset,
    DatasetError,
    Shape,
    open_dataset,
)
from .sampling import sample, sample_indices
from .completion import completion_item
from .voxel import grid_coords, grid_points, voxelize

#: Opens a dataset folder; the same as :func:`open_dataset`.
open = open_dataset

__version__ = "0.1.0"

__all__ = [
    "DEFAULT_CUBE",
    "INSIDE",
    "LABEL_NAMES",
    "NULL",
    "OUTSIDE",
    "Dataset",
    "DatasetError",
    "Shape",
    "open",
    "open_dataset",
    "sample",
    "sample_indices",
    "completion_item",
    "grid_coords",
    "grid_points",
    "voxelize",
]
