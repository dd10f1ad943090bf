"""The object model: `Shape` (an extruded simple polygon with its mass distribution,
normals, contact sampling) and its top-down encoding for the shape CNN (`rasterise`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from pushaff.core.errors import ConfigError
from pushaff.core.geometry import cross
from pushaff.objects.polygon import (
    ShapeError,
    edge_samples,
    foot_loads,
    signed_area,
    validate_outline,
)

SAMPLE_SPACING = 0.002  # metres between outline samples (the paper's outline pixels)


@dataclass(frozen=True, eq=False)
class Shape:
    """A flat extruded object: a simple polygon outline plus its thickness."""

    name: str
    outline: np.ndarray  # (V, 2) counter-clockwise, object frame, metres
    thickness: float = 0.0127
    source: str = "inline"
    spacing: float = field(default=SAMPLE_SPACING)
    # mass distribution (object sets' `weights`, `hollows`, `mass`; see `mass_samples`)
    weights: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) x, y, kg
    hollows: tuple = ()  # outlines (object frame, CCW) of regions without material
    body_mass: float | None = None  # kg of the material (uniform over outline - hollows)

    def __post_init__(self) -> None:
        object.__setattr__(self, "outline", validate_outline(self.outline, self.name,
                                                             self.source))
        if not self.thickness > 0:
            raise ShapeError(f"object '{self.name}' ({self.source}): thickness must be > 0")
        _check_mass_data(self)

    # ---- mass distribution -----------------------------------------------------------
    @property
    def is_weighted(self) -> bool:
        """Point masses or hollows: the COM and pressure are not the uniform slab's."""
        return len(self.weights) > 0 or len(self.hollows) > 0

    def mass_samples(self, body_mass: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(points (N, 2), masses (N,) in kg) of the object's mass: the fixed interior
        samples outside the hollows, sharing the body mass (`body_mass`, else the object
        set's `mass`, else 0.5 kg), plus the point masses."""
        m = float(body_mass if body_mass is not None else (self.body_mass or 0.5))
        pts = self._area_samples
        if self.hollows:
            keep = ~np.any([Shape("hollow", h).contains(pts) for h in self.hollows], axis=0)
            pts = pts[keep]
        w = np.full(len(pts), m / len(pts))
        return np.r_[pts, self.weights[:, :2]], np.r_[w, self.weights[:, 2]]

    def mass_properties(self, body_mass: float | None = None) -> tuple[float, np.ndarray]:
        """(total mass kg, centre of mass (2,)) of the mass distribution."""
        pts, w = self.mass_samples(body_mass)
        return float(w.sum()), (w @ pts) / w.sum()

    @cached_property
    def memo(self) -> dict:
        """Results of functions of the (immutable) outline, kept with it: an evaluation
        builds a new planner on the same shape every trial (affordance.pusher_fits)."""
        return {}

    # ---- integral properties -------------------------------------------------------
    @cached_property
    def area(self) -> float:
        return signed_area(self.outline)

    @cached_property
    def centroid(self) -> np.ndarray:
        """Area centroid (the centre of mass of a uniform object), object frame."""
        p, q = self.outline, np.roll(self.outline, -1, axis=0)
        c = cross(p, q)
        return np.array([np.sum((p[:, 0] + q[:, 0]) * c), np.sum((p[:, 1] + q[:, 1]) * c)]) / (
            6.0 * self.area)

    @cached_property
    def _area_samples(self) -> np.ndarray:
        # rejection sampling, not the faster `area_samples`: that draws other points, and
        # every l (datasets, checkpoints, evaluations) was computed from these
        return self.interior_samples(20000, seed=0)

    def limit_surface_ratio(self, com: np.ndarray | None = None,
                            pressure: str = "uniform") -> float:
        """l = m_max / f_max: the pressure-weighted mean distance of the area to the COM
        (Monte Carlo over 20k fixed interior samples, ~0.2 % error).

        `pressure="uniform"` is the analytical model's assumption. `"elastic"` is a rigid
        object on an elastic table, as simulated: linear pressure with its centre at the
        COM (`foot_loads` over the area; it lifts off where it would pull). It equals the
        uniform value for the centred COM; for COMs drawn uniformly at least 5 mm inside
        the training objects it is 0.50 of it (median; 0.12-0.97). `"mass"`: each part
        of the object rests under its own weight (pressure = the mass distribution,
        `mass_samples`: hollows carry nothing, a point mass presses where it sits), as a
        weighted modular object (Omnipush) does; uniform for an unweighted object."""
        com = self.centroid if com is None else np.asarray(com, float)
        if pressure == "mass":
            pts, w = self.mass_samples()
            return float(w @ np.linalg.norm(pts - com, axis=1) / w.sum())
        d = np.linalg.norm(self._area_samples - com, axis=1)
        if pressure == "uniform":
            return float(np.mean(d))
        if pressure == "elastic":
            return float(foot_loads(self._area_samples, com) @ d)
        raise ConfigError(f"Shape.limit_surface_ratio: pressure {pressure!r} is not "
                         "'uniform', 'elastic' or 'mass'")

    @cached_property
    def is_convex(self) -> bool:
        e = np.roll(self.outline, -1, axis=0) - self.outline
        return bool(np.all(cross(e, np.roll(e, -1, axis=0)) >= -1e-12))

    @cached_property
    def radius(self) -> float:
        """Largest distance of a vertex from the centroid."""
        return float(np.linalg.norm(self.outline - self.centroid, axis=1).max())

    # ---- point queries ---------------------------------------------------------------
    def contains(self, pts: np.ndarray) -> np.ndarray:
        """Point-in-polygon by the crossing rule, vectorised over (..., 2)."""
        pts = np.asarray(pts, float)
        if len(self.outline) > 16 and pts.size > 2000:
            return self._contains_sorted(pts)
        x, y = pts[..., 0][..., None], pts[..., 1][..., None]
        ax, ay, by, dx, dy = self._crossing_terms
        straddle = (ay > y) != (by > y)
        xi = ax + (y - ay) * dx / dy
        # a sum, not count_nonzero(axis=): same count, less Python overhead on the hot path
        return (np.sum(straddle & (x < xi), axis=-1) % 2) == 1

    def _contains_sorted(self, pts: np.ndarray) -> np.ndarray:
        """`contains` for many points and vertices: the same crossing test, each edge
        against only the points within its y span (points sorted by y), so the cost is
        the crossings rather than points x vertices (a 100 x 100 raster of butter's 636
        vertices: 0.5 ms, matplotlib's path test 3.8 ms, the same mask)."""
        flat = pts.reshape(-1, 2)
        ax, ay, by, dx, dy = self._crossing_terms
        order = np.argsort(flat[:, 1], kind="stable")
        ys = flat[order, 1]
        lo = np.searchsorted(ys, np.minimum(ay, by))  # an edge straddles min <= y < max
        n = np.searchsorted(ys, np.maximum(ay, by)) - lo
        e = np.repeat(np.arange(len(ax)), n)
        p = order[np.arange(n.sum()) - np.repeat(np.cumsum(n) - n - lo, n)]
        y = flat[p, 1]
        hit = flat[p, 0] < ax[e] + (y - ay[e]) * dx[e] / dy[e]
        return (np.bincount(p[hit], minlength=len(flat)) % 2 == 1).reshape(pts.shape[:-1])

    @cached_property
    def _crossing_terms(self):
        """Per-edge constants of `contains` (the rollouts query a few points many times)."""
        a, b = self.outline, np.roll(self.outline, -1, axis=0)
        dy = np.where(b[:, 1] == a[:, 1], 1e-300, b[:, 1] - a[:, 1])
        return a[:, 0], a[:, 1], b[:, 1], b[:, 0] - a[:, 0], dy

    @cached_property
    def _edges(self):
        """(edge vectors, their squared lengths) of `closest_point`."""
        e = np.roll(self.outline, -1, axis=0) - self.outline
        return e, np.einsum("ij,ij->i", e, e)

    def closest_point(self, pts: np.ndarray
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Closest outline point to each of `pts` (..., 2).

        Returns (point (..., 2), distance (...), edge index (...), edge parameter t (...)).
        """
        pts = np.asarray(pts, float)
        a = self.outline
        e, ee = self._edges
        d = pts[..., None, :] - a  # (..., V, 2)
        t = np.clip(np.einsum("...vj,vj->...v", d, e) / ee, 0.0, 1.0)
        proj = a + t[..., None] * e
        dist2 = np.sum((pts[..., None, :] - proj) ** 2, axis=-1)
        idx = np.argmin(dist2, axis=-1)
        # the entries at idx by flat indexing (take_along_axis cost a tenth of a rollout)
        lead, v = idx.shape, len(a)
        flat = np.arange(idx.size) * v + idx.ravel()
        point = proj.reshape(-1, 2)[flat].reshape(lead + (2,))
        dist = np.sqrt(dist2.reshape(-1)[flat].reshape(lead))
        return point, dist, idx, t.reshape(-1)[flat].reshape(lead)

    def signed_distance(self, pts: np.ndarray) -> np.ndarray:
        """Distance to the outline, negative inside."""
        _, dist, _, _ = self.closest_point(pts)
        return np.where(self.contains(pts), -dist, dist)

    # ---- outline samples -------------------------------------------------------------
    @cached_property
    def edge_normals(self) -> np.ndarray:
        """Inward unit normal of each edge (left of the edge for a CCW outline)."""
        e = np.roll(self.outline, -1, axis=0) - self.outline
        n = np.stack([-e[:, 1], e[:, 0]], axis=1)
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def normal_at(self, edge: np.ndarray, t: np.ndarray, corner: float = 1e-9) -> np.ndarray:
        """Inward normal at parameter t of edge; at a vertex, the bisector of both edges."""
        edge = np.asarray(edge)
        t = np.asarray(t, float)
        v = len(self.outline)
        n = self.edge_normals[edge]
        at_start = t <= corner
        at_end = t >= 1 - corner
        prev_n = self.edge_normals[(edge - 1) % v]
        next_n = self.edge_normals[(edge + 1) % v]
        n = np.where(at_start[..., None], n + prev_n, n)
        n = np.where(at_end[..., None], n + next_n, n)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        return n / np.where(norm < 1e-12, 1.0, norm)

    @cached_property
    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Outline points at about `spacing` apart and their inward unit normals.

        Each edge gets points at its interior (never exactly on a vertex, where the normal
        is ambiguous for a pusher), so every sample has the normal of its edge.
        """
        return edge_samples(self.outline, self.edge_normals, self.spacing)

    @property
    def points(self) -> np.ndarray:
        return self.samples[0]

    @property
    def normals(self) -> np.ndarray:
        return self.samples[1]

    def interior_samples(self, n: int, seed: int = 0) -> np.ndarray:
        """`n` points uniformly distributed inside the outline (rejection sampling)."""
        rng = np.random.default_rng(seed)
        lo, hi = self.outline.min(0), self.outline.max(0)
        chunk = max(64, min(2 * n, 2_000_000 // len(self.outline)))  # bounds memory
        out, have = [], 0
        while have < n:
            cand = rng.uniform(lo, hi, size=(chunk, 2))
            out.append(cand[self.contains(cand)])
            have += len(out[-1])
        return np.concatenate(out)[:n]

    def transformed(self, pose: np.ndarray, pts: np.ndarray | None = None) -> np.ndarray:
        """Points of the object frame (default: the outline) in the world at `pose`."""
        pts = self.outline if pts is None else pts
        c, s = np.cos(pose[2]), np.sin(pose[2])
        return pts @ np.array([[c, s], [-s, c]]) + pose[:2]


def _check_mass_data(shape: Shape) -> None:
    """Weights (x, y, kg) inside the outline and out of the hollows, masses > 0; hollows
    valid outlines inside the outline that leave material; else ShapeError naming it."""
    where = f"object '{shape.name}' ({shape.source})"
    try:
        w = np.asarray(shape.weights, float).reshape(-1, 3)
    except (TypeError, ValueError):
        raise ShapeError(f"{where}: weights must be [x, y, kg] rows, got "
                         f"{shape.weights!r}") from None
    hollows = tuple(validate_outline(h, f"{shape.name} hollow {i}", shape.source)
                    for i, h in enumerate(shape.hollows))
    object.__setattr__(shape, "weights", w)
    object.__setattr__(shape, "hollows", hollows)
    if shape.body_mass is not None and not (np.isfinite(shape.body_mass)
                                            and shape.body_mass > 0):
        raise ShapeError(f"{where}: mass={shape.body_mass} must be > 0 (kg)")
    for i, (x, y, m) in enumerate(w):
        if not (np.isfinite(m) and m > 0):
            raise ShapeError(f"{where}: weight {i} has mass {m} kg; masses must be > 0")
        if not shape.contains(np.array([x, y])):
            raise ShapeError(f"{where}: weight {i} at ({x:g}, {y:g}) m is outside the "
                             "outline")
        if any(Shape("hollow", h).contains(np.array([x, y])) for h in hollows):
            raise ShapeError(f"{where}: weight {i} at ({x:g}, {y:g}) m sits in a hollow")
    for i, h in enumerate(hollows):
        if not np.all(shape.contains(h)):
            raise ShapeError(f"{where}: hollow {i} reaches outside the outline")
    if hollows and sum(signed_area(h) for h in hollows) >= 0.95 * shape.area:
        raise ShapeError(f"{where}: the hollows leave (almost) no material")


# ---- shape encoding -------------------------------------------------------------------
ENCODING_CHANNELS = ("mask", "x", "y", "outline", "normal_x", "normal_y")


def _contains_in_box(shape: Shape, pts: np.ndarray) -> np.ndarray:
    """shape.contains(pts), testing only the points in the outline's bounding box (a
    rotated raster's box holds a fraction of its pixels). The points outside it are
    outside by the crossing rule itself: beyond the vertices' y span no edge straddles, and
    left or right of all vertices (1 um of margin over xi's rounding) the straddling edges,
    an even number, cross all or none; the points tested give the same bits."""
    lo, hi = shape.outline.min(0) - 1e-6, shape.outline.max(0) + 1e-6
    x, y = pts[..., 0], pts[..., 1]
    box = (x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1])
    mask = np.zeros(pts.shape[:-1], bool)
    mask[box] = shape.contains(pts[box])
    return mask


def rasterise(shape: Shape, size: int = 100, extent: float = 0.2, theta: float = 0.0,
              centre: np.ndarray | None = None) -> np.ndarray:
    """Object-centric top-down shape encoding, (size, size, 6) float32, channels as
    ENCODING_CHANNELS: mask, pixel x and y in metres relative to `centre` (inputs of the
    shape CNN), outline indicator and inward unit normal at outline pixels (its targets).

    The image covers `extent` metres around `centre` (default: the centroid); row 0 is the
    largest y, so the image reads as a top-down view; `theta` rotates the object.
    """
    centre = shape.centroid if centre is None else np.asarray(centre, float)
    px = extent / size
    coords = (np.arange(size) + 0.5) * px - extent / 2
    gx, gy = np.meshgrid(coords, coords[::-1])
    grid = np.stack([gx, gy], axis=-1)
    c, s = np.cos(theta), np.sin(theta)
    rot = np.array([[c, -s], [s, c]])
    local = grid @ rot + centre  # pixel centres in the object frame (inverse rotation)
    mask = _contains_in_box(shape, local)
    out = np.zeros((size, size, 6), np.float32)
    out[..., 0] = mask
    out[..., 1] = np.where(mask, gx, 0.0)
    out[..., 2] = np.where(mask, gy, 0.0)
    # outline pixels: those the sampled outline passes through (dense sampling, half a pixel)
    pts, nrm = edge_samples(shape.outline, shape.edge_normals, px / 3)
    world = (pts - centre) @ rot.T
    wn = nrm @ rot.T
    col = np.clip(((world[:, 0] + extent / 2) / px).astype(int), 0, size - 1)
    row = np.clip(((extent / 2 - world[:, 1]) / px).astype(int), 0, size - 1)
    out[row, col, 3] = 1.0
    np.add.at(out[..., 4], (row, col), wn[:, 0])
    np.add.at(out[..., 5], (row, col), wn[:, 1])
    norm = np.hypot(out[..., 4], out[..., 5])
    nz = norm > 1e-9
    out[..., 4][nz] /= norm[nz]
    out[..., 5][nz] /= norm[nz]
    return out
