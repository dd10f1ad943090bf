"""The objects: outline geometry (`polygon`), the `Shape` model and its encoding (`shape`),
physical properties (`params`), object sets from configs (`sets`) and the novel-shape
generator (`novel`)."""

from pushaff.core.lazy import exports

__getattr__, __dir__, __all__ = exports(__name__, """
    novel: NovelConfig novel_shapes
    params: ObjectParams
    polygon: ShapeError triangulate validate_outline
    sets: load_object_set shape_from_config
    shape: Shape rasterise
""")
