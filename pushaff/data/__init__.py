"""Datasets: the HDF5 schema and reader that datagen writes and training reads (`dataset`),
and the MIT Push Dataset's real pushes (`mitpush`)."""

from pushaff.core.lazy import exports

_WHERE = {
    "DatasetError": "dataset",
    "DatasetReader": "dataset",
    "FORMAT_VERSION": "dataset",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
