"""The MIT Push Dataset's objects (conf/objects/mit_push.yaml) and the contact point a
push's file name gives."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pushaff.core.errors import InputFileError
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape


class RealPushError(InputFileError):
    """A per-push file that cannot be read or scored; the message names the file."""


OBJECT_SET = PROJECT_ROOT / "conf/objects/mit_push.yaml"
# objects whose name gives the contact as a fraction of the perimeter (side 0), not a
# position along the polygon side i
CURVED = ("ellip1", "ellip2", "ellip3", "butter")


def mit_shapes(path: str | Path = OBJECT_SET) -> dict[str, Shape]:
    """The eleven MIT shapes by name, in the data's object frame."""
    from omegaconf import OmegaConf

    return load_object_set(OmegaConf.load(path).shapes)


def perimeter_point(shape: Shape, s: float) -> tuple[np.ndarray, np.ndarray]:
    """(point, inward normal) at fraction `s` of the perimeter, counter-clockwise from
    vertex 0; the normal is that of the outline edge the point lies on."""
    a = shape.outline
    e = np.roll(a, -1, axis=0) - a
    length = np.linalg.norm(e, axis=1)
    ends = np.cumsum(length)
    at = (s % 1.0) * ends[-1]
    k = min(int(np.searchsorted(ends, at, side="right")), len(a) - 1)
    frac = (at - (ends[k] - length[k])) / length[k]
    return a[k] + frac * e[k], shape.edge_normals[k]


def named_contact(shape: Shape, side: int, s: float, path: Path | str = "?"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(contact point, inward unit normal), object frame, of a push's `i` and `s`: on a
    polygon, at s along the side from vertex i to i + 1; on an ellipse or butter (i = 0),
    at fraction s of the perimeter."""
    if shape.name in CURVED:
        if side != 0:
            raise RealPushError(f"{path}: side i={side} of '{shape.name}' must be 0 (s is "
                                "the fraction of the perimeter)")
        return perimeter_point(shape, s)
    v = shape.outline
    if side >= len(v):
        raise RealPushError(f"{path}: side i={side} of '{shape.name}' does not exist (it "
                            f"has {len(v)} sides)")
    b = v[(side + 1) % len(v)]
    return v[side] + s * (b - v[side]), shape.edge_normals[side]
