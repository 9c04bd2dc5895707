"""The one error type of the reader."""


class DatasetError(Exception):
    """A dataset folder, shard, shape, column or split file that cannot be read; the message
    names the file and what is wrong."""
