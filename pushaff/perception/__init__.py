"""Perception (docs/reference/design.md §3): the pipeline from an RGB-D frame to the object's pose
and shape (`pipeline`), the networks it and the learned affordance run (`nets`) and the
inference runtimes (`runtime`)."""

from pushaff.core.lazy import exports

_WHERE = {
    "AffordanceNet": "nets",
    "SegmentationNet": "nets",
    "ShapeNet": "nets",
    "load_net": "nets",
    "save_net": "nets",
    "Perception": "pipeline",
    "PerceptionConfig": "pipeline",
    "PerceptionError": "pipeline",
    "make_perception": "pipeline",
    "RUNTIMES": "runtime",
    "use_runtime": "runtime",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
