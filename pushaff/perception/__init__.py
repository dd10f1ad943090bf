"""Perception (docs/design.md §3): the pipeline from an RGB-D frame to the object's pose
and shape (`pipeline`; its settings `config`, its orientation search `orientation`, its
segmentation window `window`), the networks it and the learned affordance run (`nets`)
and the inference runtimes (`runtime`)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    nets: AffordanceNet SegmentationNet ShapeNet load_net save_net
    pipeline: Perception PerceptionConfig PerceptionError make_perception
    runtime: RUNTIMES use_runtime
""")
