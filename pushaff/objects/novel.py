"""Novel shapes nobody chose: a seeded generator of random simple polygons,
convex and concave, with the areas, sizes and aspect ratios of the test objects.

A shape is a star-shaped polygon about the origin (vertices at sorted random angles and
random radii, so it is simple by construction), stretched to an aspect ratio, turned, and
scaled to an area drawn uniformly in `area_cm2`. A convex one is the hull of those
vertices; a concave one keeps at least one reflex vertex. Draws that would be hard to
push or to see (an edge shorter than `min_edge`, a corner sharper than `min_angle_deg`,
a notch the pusher cannot enter, larger than the 20 cm perception view) are redrawn.
Shape i depends only on (seed, i), so a larger `n` adds shapes and keeps the others.

`objects=novel` uses it through the `${novel_shapes:...}` config resolver (`resolve`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, cast

import numpy as np

from pushaff.core.errors import ConfigError
from pushaff.core.geometry import cross
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.polygon import ShapeError, signed_area
from pushaff.objects.shape import Shape

MAX_SHAPES = 1000  # a larger set is a mistyped count (1000 take ~8 s to draw)
PROGRESS_FROM = 100


@dataclass
class NovelConfig:
    n: int = 30
    seed: int = 0
    concave: float = 0.5  # fraction of concave shapes (shape i concave: i-th draw)
    area_cm2: tuple[float, float] = (30.0, 150.0)
    aspect: tuple[float, float] = (1.0, 1.8)  # stretch (long / short) of the star polygon
    vertices: tuple[int, int] = (5, 12)  # of the star polygon before the hull
    min_edge: float = 0.006  # m
    min_angle_deg: float = 30.0  # sharpest corner (convex or reflex)
    max_radius: float = 0.085  # m from the centroid: inside the 20 cm perception view
    thickness: float = 0.0127

    def __post_init__(self) -> None:
        # from the config these come as lists; the checks below reject a wrong length
        self.area_cm2 = cast("tuple[float, float]", tuple(float(v) for v in self.area_cm2))
        self.aspect = cast("tuple[float, float]", tuple(float(v) for v in self.aspect))
        self.vertices = cast("tuple[int, int]", tuple(int(v) for v in self.vertices))
        where = "objects.generator"
        if not 1 <= self.n <= MAX_SHAPES:
            raise ConfigError(f"{where}.n={self.n}: from 1 to {MAX_SHAPES} shapes (each is "
                              "drawn, checked and evaluated: ~8 ms to draw, trials x "
                              "seconds to run)")
        if not 0.0 <= self.concave <= 1.0:
            raise ConfigError(f"{where}.concave={self.concave}: a fraction in [0, 1]")
        lo, hi = self.area_cm2
        if not 0 < lo <= hi or hi > 400:
            raise ConfigError(f"{where}.area_cm2={[lo, hi]}: need 0 < low <= high <= 400 "
                              "(cm^2; the perception view is 20 cm across)")
        if not 1.0 <= self.aspect[0] <= self.aspect[1] <= 4.0:
            raise ConfigError(f"{where}.aspect={list(self.aspect)}: need 1 <= low <= high "
                              "<= 4")
        if not 3 <= self.vertices[0] <= self.vertices[1] <= 64:
            raise ConfigError(f"{where}.vertices={list(self.vertices)}: need 3 <= low <= "
                              "high <= 64")
        if self.concave > 0 and self.vertices[1] < 4:
            raise ConfigError(f"{where}: a concave polygon needs vertices up to >= 4")
        for key in ("min_edge", "min_angle_deg", "max_radius", "thickness"):
            if not getattr(self, key) > 0:
                raise ConfigError(f"{where}.{key}={getattr(self, key)} must be > 0")


def _hull(pts: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise (monotone chain)."""
    pts = pts[np.lexsort((pts[:, 1], pts[:, 0]))]

    def half(seq: np.ndarray) -> list[np.ndarray]:
        out: list[np.ndarray] = []
        for p in seq:
            while len(out) >= 2 and cross(out[-1] - out[-2], p - out[-2]) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def _corner_angles(outline: np.ndarray) -> np.ndarray:
    """Interior angle at each vertex (radians, > pi at reflex vertices) of a CCW outline."""
    a, b = np.roll(outline, 1, axis=0) - outline, np.roll(outline, -1, axis=0) - outline
    ang = np.arctan2(cross(b, a), np.einsum("ij,ij->i", a, b)) % (2 * np.pi)
    return ang


def _acceptable(outline: np.ndarray, cfg: NovelConfig, concave: bool) -> bool:
    edges = np.linalg.norm(np.roll(outline, -1, axis=0) - outline, axis=1)
    ang = _corner_angles(outline)
    sharp = math.radians(cfg.min_angle_deg)
    if edges.min() < cfg.min_edge or ang.min() < sharp or ang.max() > 2 * np.pi - sharp:
        return False
    if concave != bool(np.any(ang > np.pi + 1e-6)):
        return False
    try:
        shape = Shape("draw", outline)
    except ShapeError:
        return False
    if shape.radius > cfg.max_radius:
        return False
    # the pusher fits into every notch: the outline's inner offset by its radius stays
    # connected enough that each reflex corner's edges are at least a pusher apart
    return not concave or _notches_open(outline)


def _notches_open(outline: np.ndarray) -> bool:
    """Each reflex vertex's neighbours are more than a pusher diameter apart."""
    ang = _corner_angles(outline)
    prev, nxt = np.roll(outline, 1, axis=0), np.roll(outline, -1, axis=0)
    gap = np.linalg.norm(nxt - prev, axis=1)
    return bool(np.all(gap[ang > np.pi] > 2 * PUSHER_RADIUS * 1.5))


def _draw(rng: np.random.Generator, cfg: NovelConfig, concave: bool) -> np.ndarray:
    v = int(rng.integers(max(cfg.vertices[0], 4 if concave else 3), cfg.vertices[1] + 1))
    gaps = rng.uniform(0.4, 1.0, v)
    ang = np.cumsum(gaps) / gaps.sum() * 2 * np.pi + rng.uniform(0, 2 * np.pi)
    rad = rng.uniform(0.45, 1.0, v) if concave else np.ones(v) * rng.uniform(0.8, 1.0, v)
    pts = np.c_[rad * np.cos(ang), rad * np.sin(ang)]
    if not concave:
        pts = _hull(pts)
    aspect = rng.uniform(*cfg.aspect)
    pts = pts * [math.sqrt(aspect), 1 / math.sqrt(aspect)]
    t = rng.uniform(0, 2 * np.pi)
    pts = pts @ np.array([[math.cos(t), math.sin(t)], [-math.sin(t), math.cos(t)]])
    area = rng.uniform(*cfg.area_cm2) * 1e-4
    pts = pts * math.sqrt(area / signed_area(pts))
    shape = Shape("draw", pts)  # simple by construction; centroid at the origin
    return pts - shape.centroid


def novel_outline(cfg: NovelConfig, i: int, tries: int = 1000) -> np.ndarray:
    """Outline i of the set (deterministic in seed and i)."""
    rng = np.random.default_rng([int(cfg.seed), int(i)])
    concave = bool(rng.uniform() < cfg.concave)
    for _ in range(tries):
        pts = _draw(rng, cfg, concave)
        if _acceptable(pts, cfg, concave):
            return pts
    raise ConfigError(f"objects.generator: no acceptable polygon in {tries} draws for shape "
                      f"{i}; loosen min_edge / min_angle_deg or widen area_cm2")


def novel_shapes(cfg: NovelConfig) -> dict[str, Shape]:
    """The set's shapes; a bar on stderr from PROGRESS_FROM shapes (a second or more)."""
    from tqdm import tqdm

    ids = tqdm(range(cfg.n), desc="drawing novel shapes", unit="shape",
               disable=cfg.n < PROGRESS_FROM)
    return {f"novel{i:02d}": Shape(f"novel{i:02d}", novel_outline(cfg, i), cfg.thickness,
                                   source=f"novel(seed={cfg.seed})") for i in ids}


def resolve(node: Mapping[str, Any]) -> dict:
    """`${novel_shapes:${.generator}}` (registered in pushaff/__init__.py): the object-set
    entries of the generator's config."""
    cfg = NovelConfig(**dict(node))
    return {name: {"outline": np.round(s.outline, 6).tolist(), "thickness": s.thickness}
            for name, s in novel_shapes(cfg).items()}
