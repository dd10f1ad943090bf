"""Outline geometry of planar polygons: validation, signed area, simplification, edge
and area sampling, ear-clipping triangulation, support-foot loads.

Outlines are (V, 2) arrays in metres in the object frame, counter-clockwise, not closed
(the last vertex is not a copy of the first). Concave outlines are fine.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from pushaff.core.errors import UserError
from pushaff.core.geometry import cross, turn
from pushaff.objects.params import PUSHER_RADIUS

MAX_ACROSS = 0.5  # m: a loaded outline larger than this is refused (millimetres?)
MIN_ACROSS = 2 * PUSHER_RADIUS  # m: nor one smaller than the pusher (its diameter)


class ShapeError(UserError):
    """A degenerate or malformed outline; the message names the object and its source."""


def check_size(outline: np.ndarray, name: str = "?", source: str = "inline",
               max_across: float = MAX_ACROSS, min_across: float = MIN_ACROSS) -> float:
    """The size across (largest side of the bounding box, m) of a loaded outline, or
    ShapeError if it is larger than `max_across` (an outline in millimetres is 1000 times
    too large and would "succeed" as a 100 m object) or smaller than the pusher."""
    across = float(np.ptp(np.asarray(outline, float), axis=0).max())
    where = f"object '{name}' ({source})"
    if across > max_across:
        hint = (" — millimetres? divide by 1000" if across > 20 * max_across else
                " — centimetres? divide by 100" if across > 2 * max_across else "")
        raise ShapeError(f"{where}: outline coordinates are metres; this one is {across:.3g} m "
                         f"across, larger than {max_across:g} m{hint}")
    if across < min_across:
        raise ShapeError(f"{where}: outline coordinates are metres; this one is {across:.3g} m "
                         f"across, smaller than the pusher ({min_across * 1000:.3g} mm)")
    return across


def signed_area(outline: np.ndarray) -> float:
    x, y = outline[:, 0], outline[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _segments_intersect(outline: np.ndarray) -> tuple[int, int] | None:
    """First pair of non-adjacent edges that cross, or None (O(V^2), vectorised per edge)."""
    a, b = outline, np.roll(outline, -1, axis=0)
    v = len(outline)
    for i in range(v):
        j = np.arange(i + 2, v)
        if i == 0:
            j = j[j != v - 1]  # edge 0 and edge V-1 share vertex 0
        if len(j) == 0:
            continue
        p, r = a[i], b[i] - a[i]
        q, s = a[j], b[j] - a[j]
        rxs = cross(r, s)
        qp = q - p
        ok = np.abs(rxs) > 1e-15
        t = np.where(ok, cross(qp, s) / np.where(ok, rxs, 1), -1)
        w = np.where(ok, cross(qp, r) / np.where(ok, rxs, 1), -1)
        hit = ok & (t > 1e-9) & (t < 1 - 1e-9) & (w > 1e-9) & (w < 1 - 1e-9)
        if hit.any():
            return i, int(j[np.argmax(hit)])
    return None


def validate_outline(outline: npt.ArrayLike, name: str = "?", source: str = "inline") -> np.ndarray:
    """Return a clean (V, 2) counter-clockwise outline or raise ShapeError.

    Fixes (silently, as they lose nothing): a closing vertex equal to the first, and
    repeated consecutive vertices. Rejects: fewer than 3 vertices, non-finite values,
    zero area, self-intersection, and clockwise order (rejected rather than reversed,
    because a clockwise outline usually means the x/y columns or the frame are wrong).
    """
    where = f"object '{name}' ({source})"
    try:
        pts = np.asarray(outline, dtype=float)
    except (TypeError, ValueError) as e:
        raise ShapeError(f"{where}: outline is not a list of [x, y] pairs: {e}") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ShapeError(f"{where}: outline must have shape (V, 2), got {pts.shape}")
    if not np.isfinite(pts).all():
        raise ShapeError(f"{where}: outline has non-finite coordinates")
    if len(pts) > 1 and np.allclose(pts[0], pts[-1]):
        pts = pts[:-1]
    keep = np.linalg.norm(pts - np.roll(pts, 1, axis=0), axis=1) > 1e-9
    pts = pts[keep] if keep.any() else pts[:1]
    if len(pts) < 3:
        raise ShapeError(f"{where}: outline needs at least 3 distinct vertices, got {len(pts)}")
    crossing = _segments_intersect(pts)
    if crossing is not None:
        raise ShapeError(f"{where}: outline intersects itself (edges {crossing[0]} and "
                         f"{crossing[1]}); give a simple polygon")
    area = signed_area(pts)
    scale = np.ptp(pts, axis=0).max()
    if abs(area) < 1e-6 * max(scale, 1e-9) ** 2 or scale < 1e-6:
        raise ShapeError(f"{where}: outline has zero area (collinear or coincident vertices)")
    if area < 0:
        raise ShapeError(f"{where}: outline is clockwise; vertices must be counter-clockwise "
                         "(reverse the list if the coordinates are right)")
    return pts


def simplify_outline(outline: np.ndarray, tol: float) -> np.ndarray:
    """Douglas-Peucker on a closed outline: a subset of its vertices within `tol` of it.

    A scanned outline (butter: 636 vertices, 288 of them reflex from noise) would need
    hundreds of convex pieces as collision geometry, and costs every closest-point query
    in a rollout O(V): pybullet's hulls and the EKF's process model use the simplified one.
    """
    pts = np.asarray(outline, float)
    n = len(pts)
    if tol <= 0 or n <= 4:
        return pts
    far = int(np.argmax(np.linalg.norm(pts - pts[0], axis=1)))
    keep = np.zeros(n, bool)
    keep[[0, far]] = True
    stack = [(0, far), (far, n)]
    while stack:
        a, b = stack.pop()
        if b - a < 2:
            continue
        ids = np.arange(a + 1, b)
        pa, d = pts[a % n], pts[b % n] - pts[a % n]
        rel = pts[ids % n] - pa
        dist = np.abs(d[0] * rel[:, 1] - d[1] * rel[:, 0]) / max(np.hypot(*d), 1e-15)
        k = int(np.argmax(dist))
        if dist[k] > tol:
            m = int(ids[k])
            keep[m % n] = True
            stack += [(a, m), (m, b)]
    return pts[keep]


def edge_samples(outline: np.ndarray, normals: np.ndarray,
                 spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Points at about `spacing` along each edge's interior, with the edge's normal."""
    e = np.roll(outline, -1, axis=0) - outline
    k = np.maximum(1, np.round(np.linalg.norm(e, axis=1) / spacing).astype(int))
    edge = np.repeat(np.arange(len(outline)), k)
    first = np.cumsum(k) - k
    t = (np.arange(k.sum()) - first[edge] + 0.5) / k[edge]
    return outline[edge] + t[:, None] * e[edge], normals[edge]


def foot_loads(feet: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Load fractions of feet on equally stiff springs under a rigid body (sum 1).

    A rigid plate on springs sinks along a plane, so loads are affine in position; feet
    that would pull are dropped (unilateral contact) and the rest re-solved.
    """
    active = np.ones(len(feet), bool)
    for _ in range(len(feet)):
        a = np.c_[np.ones(active.sum()), feet[active] - com]
        # minimum-norm loads f = a @ w with sum f = 1 and sum f * (x - com) = 0
        w = np.linalg.lstsq(a.T @ a, np.array([1.0, 0.0, 0.0]), rcond=None)[0]
        f = np.zeros(len(feet))
        f[active] = a @ w
        if np.all(f[active] >= -1e-12):
            return np.clip(f, 0, None) / np.clip(f, 0, None).sum()
        active &= f > 0
    raise ValueError("foot_loads: the centre of mass is outside the support of the feet")


# ---- triangulation and area samples ----------------------------------------------------
def _min_angle(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> float:
    """Smallest interior angle of triangle abc (radians)."""
    def ang(p, q, r):
        u, v = q - p, r - p
        return math.atan2(abs(u[0] * v[1] - u[1] * v[0]), u @ v)
    return min(ang(a, b, c), ang(b, c, a), ang(c, a, b))


def triangulate(outline: np.ndarray) -> list[tuple[int, int, int]]:
    """Ear-clipping triangulation of a simple CCW polygon: CCW index triples.

    Clips the fattest ear (largest smallest angle) first: first-found ears fan out into
    slivers, which the collision margin then erodes away.
    """
    pts = np.asarray(outline, float)
    ring = list(range(len(pts)))
    ear, quality = {}, {}

    def update(k: int) -> None:
        m = len(ring)
        a, b, c = ring[(k - 1) % m], ring[k], ring[(k + 1) % m]
        ok = bool(turn(pts[a], pts[b], pts[c]) > 0)
        if ok:
            others = [i for i in ring if i not in (a, b, c)]
            q = pts[others]
            # no other vertex inside or on the candidate triangle
            ok = len(q) == 0 or not np.any(
                (turn(pts[a], pts[b], q) >= 0) & (turn(pts[b], pts[c], q) >= 0)
                & (turn(pts[c], pts[a], q) >= 0))
        ear[b] = ok
        quality[b] = _min_angle(pts[a], pts[b], pts[c]) if ok else -1.0

    for k in range(len(ring)):
        update(k)
    tris = []
    while len(ring) > 3:
        best = max(ring, key=quality.__getitem__)
        if not ear[best]:
            raise ValueError("triangulate: no ear found (outline not simple or CCW?)")
        k, m = ring.index(best), len(ring)
        tris.append((ring[(k - 1) % m], best, ring[(k + 1) % m]))
        ring.pop(k)
        update((k - 1) % len(ring))
        update(k % len(ring))
    a, b, c = ring  # fewer than 3 vertices never pass validate_outline
    tris.append((a, b, c))
    return tris


def area_samples(outline: np.ndarray, n: int, seed: int = 0,
                 tris: list | None = None) -> np.ndarray:
    """`n` points uniform over the outline's area, drawn per triangle (no point-in-polygon
    test: 40 times faster than rejection sampling on a 636-vertex outline)."""
    pts = np.asarray(outline, float)
    t = pts[np.array(tris if tris is not None else triangulate(pts))]  # (T, 3, 2)
    area = np.abs(turn(t[:, 0], t[:, 1], t[:, 2])) / 2
    rng = np.random.default_rng(seed)
    which = rng.choice(len(t), size=n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    flip = r1 + r2 > 1
    r1, r2 = np.where(flip, 1 - r1, r1), np.where(flip, 1 - r2, r2)
    a, b, c = t[which, 0], t[which, 1], t[which, 2]
    return a + r1[:, None] * (b - a) + r2[:, None] * (c - a)
