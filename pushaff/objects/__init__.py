"""The objects: outline geometry (`polygon`), the `Shape` model and its encoding (`shape`),
physical properties (`params`), object sets from configs (`sets`) and the novel-shape
generator (`novel`)."""

from pushaff.core.lazy import exports

_WHERE = {
    "NovelConfig": "novel",
    "novel_shapes": "novel",
    "ObjectParams": "params",
    "ShapeError": "polygon",
    "triangulate": "polygon",
    "validate_outline": "polygon",
    "load_object_set": "sets",
    "shape_from_config": "sets",
    "Shape": "shape",
    "rasterise": "shape",
}
__getattr__, __dir__ = exports(__name__, _WHERE)
__all__ = sorted(_WHERE)
