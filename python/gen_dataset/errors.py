"""The reader's error type, and the error of a mesh that ``gen_dataset.label`` refuses."""


class DatasetError(Exception):
    """A dataset folder, shard, shape, column or split file that cannot be read; the message
    names the file and what is wrong."""


class MeshError(ValueError):
    """A mesh that :func:`gen_dataset.label` cannot label (wrong array shapes or dtypes,
    indices out of range, NaN vertices, no triangles, ...); the message is the one the CLI
    gives for the same mesh."""
