"""Object sets: outlines from configs and CSV files (conf/objects/, docs/design.md §4)."""

from __future__ import annotations

import csv
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from pushaff.core.paths import resolve_path
from pushaff.objects.polygon import ShapeError, check_size
from pushaff.objects.shape import Shape


def read_outline_csv(path: Path, name: str) -> np.ndarray:
    """Read an `x,y` CSV (an optional header row is skipped)."""
    rows = []
    with open(path, newline="") as f:
        for i, row in enumerate(csv.reader(f)):
            if not row or row[0].strip().startswith("#"):
                continue
            try:
                rows.append([float(row[0]), float(row[1])])
            except (ValueError, IndexError):
                if i == 0:
                    continue  # header
                raise ShapeError(f"object '{name}' ({path}): line {i + 1} is not 'x,y': "
                                 f"{row}") from None
    return np.array(rows)


def shape_from_config(name: str, spec: Mapping[str, Any], root: Path | None = None) -> Shape:
    """A Shape from one entry of an `objects` config: outline as a list or a CSV path."""
    if not hasattr(spec, "get") or "outline" not in spec:
        raise ShapeError(f"object '{name}': entry needs an 'outline' (list of [x, y] or a CSV "
                         f"path), got {spec!r}")
    outline = spec["outline"]
    try:
        thickness = float(spec.get("thickness", 0.0127))
    except (TypeError, ValueError):
        raise ShapeError(f"object '{name}': thickness {spec.get('thickness')!r} is not a "
                         "number (metres)") from None
    if isinstance(outline, (str, Path)):
        path = resolve_path(outline, root)
        if not path.is_file():
            raise ShapeError(f"object '{name}': outline file not found: {path}")
        shape = Shape(name, read_outline_csv(path, name), thickness, source=str(path),
                      **_mass_spec(name, spec))
    else:
        shape = Shape(name, np.asarray(list(outline), dtype=object).tolist(), thickness,
                      source="config", **_mass_spec(name, spec))
    check_size(shape.outline, name, shape.source)
    return shape


def _mass_spec(name: str, spec: Mapping[str, Any]) -> dict[str, Any]:
    """The optional mass keys of an object entry: `mass` (kg of the body), `weights`
    ([x, y, kg] point masses) and `hollows` (outlines without material)."""
    out: dict[str, Any] = {}
    try:
        if spec.get("mass") is not None:
            out["body_mass"] = float(spec["mass"])
        if spec.get("weights"):
            out["weights"] = np.array([list(map(float, r)) for r in spec["weights"]])
        if spec.get("hollows"):
            out["hollows"] = tuple(np.array([list(map(float, q)) for q in h])
                                   for h in spec["hollows"])
    except (TypeError, ValueError):
        raise ShapeError(f"object '{name}': mass must be a number (kg), weights rows of "
                         "[x, y, kg], hollows lists of [x, y] (metres)") from None
    return out


def load_object_set(shapes_cfg: Mapping[str, Any] | None,
                    root: Path | None = None) -> dict[str, Shape]:
    """All shapes of an object-set config's `shapes:` mapping, by name, in order."""
    if shapes_cfg is None or len(shapes_cfg) == 0:
        raise ShapeError("object set has no shapes (expected a 'shapes:' mapping)")
    return {str(n): shape_from_config(str(n), spec, root) for n, spec in shapes_cfg.items()}
