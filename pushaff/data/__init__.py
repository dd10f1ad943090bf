"""Datasets: the HDF5 schema and reader that datagen writes and training reads (`dataset`),
and the MIT Push Dataset's real pushes (`mitpush`)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    dataset: DatasetError DatasetReader FORMAT_VERSION
""")
