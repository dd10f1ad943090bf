"""Object bodies for the simulator, pure numpy: how a planar outline becomes pybullet geometry.

Concave outlines become convex collision prisms (`convex_pieces` / `convex_decomposition`:
ear clipping + Hertel-Mehlhorn, `shrink_piece` against the collision margin); the object
stands on small sphere feet (`support_feet`: convex-hull sites and k-means cells, centred
on the COM with equal loads and spread to the friction torque of a rigid object on an
elastic table, `pressure_limit_surface_ratio`); and the generated URDF's mesh and inertia
text (`prism_obj`, `extrusion_obj`, `slab_inertia`). Triangulation and the area sampler
live in `pushaff.objects.polygon` (`triangulate`, `area_samples`). `body_geometry` gathers
these per outline; `pushaff.sim.world` builds the body from them.
"""

from __future__ import annotations

import numpy as np

from pushaff.core.geometry import turn
from pushaff.objects.polygon import (
    area_samples,
    foot_loads,
    signed_area,
    simplify_outline,
    triangulate,
)
from pushaff.objects.shape import Shape

# ==== convex decomposition ==================================================================


def _merge_convex(p1: list[int], p2: list[int], a: int, b: int,
                  pts: np.ndarray) -> list[int] | None:
    """Union of two pieces sharing the edge a->b (in p1) / b->a (in p2), if convex."""
    i, j = p1.index(b), p2.index(a)
    path1 = p1[i:] + p1[:i]  # b ... a
    path2 = p2[j:] + p2[:j]  # a ... b
    merged = path1 + path2[1:-1]
    m = len(merged)
    for v in (0, len(path1) - 1):  # only the two shared vertices change their angle
        prev, nxt = merged[(v - 1) % m], merged[(v + 1) % m]
        if turn(pts[prev], pts[merged[v]], pts[nxt]) < -1e-15:
            return None
    return merged


def convex_pieces(outline: np.ndarray) -> list[list[int]]:
    """Hertel-Mehlhorn: triangulate, then drop diagonals while both sides stay convex.

    Returns CCW vertex-index lists into `outline`; at most 4x the optimal piece count.
    """
    pts = np.asarray(outline, float)
    pieces = {i: list(t) for i, t in enumerate(triangulate(pts))}
    owner = {}  # directed edge -> piece id
    for pid, poly in pieces.items():
        for u, v in zip(poly, poly[1:] + poly[:1]):
            owner[(u, v)] = pid
    diagonals = [e for e in owner if (e[1], e[0]) in owner and e[0] < e[1]]
    for a, b in diagonals:
        p1, p2 = owner.get((a, b)), owner.get((b, a))
        if p1 is None or p2 is None or p1 == p2:
            continue
        merged = _merge_convex(pieces[p1], pieces[p2], a, b, pts)
        if merged is None:
            continue
        del pieces[p2], owner[(a, b)], owner[(b, a)]
        pieces[p1] = merged
        for u, v in zip(merged, merged[1:] + merged[:1]):
            owner[(u, v)] = p1
    return list(pieces.values())


def convex_decomposition(outline: np.ndarray, tol: float = 0.0) -> list[np.ndarray]:
    """Convex pieces (each (k, 2), CCW) whose union is the outline (simplified by `tol`).

    With tol = 0 the pieces tile the outline exactly; a convex outline is one piece.
    """
    pts = simplify_outline(np.asarray(outline, float), tol)
    return [pts[idx] for idx in convex_pieces(pts)]


def clip_halfplane(poly: np.ndarray, point: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of convex `poly` where (x - point) . normal >= 0."""
    if len(poly) == 0:
        return poly
    s = (poly - point) @ normal
    out = []
    for i in range(len(poly)):
        j = (i + 1) % len(poly)
        if s[i] >= 0:
            out.append(poly[i])
        if (s[i] >= 0) != (s[j] >= 0):
            t = s[i] / (s[i] - s[j])
            out.append(poly[i] + t * (poly[j] - poly[i]))
    return np.array(out).reshape(-1, 2)


def shrink_piece(outline: np.ndarray, idx: list[int], margin: float) -> np.ndarray:
    """Piece `outline[idx]` shrunk so that, once Bullet inflates it by `margin`, it
    reaches the outline but never beyond it.

    Bullet inflates a mesh hull by its collision margin (rounded corners). The piece's
    outline edges move inward by `margin`; its internal cut edges stay (neighbouring
    pieces then overlap instead of leaving seams). Where the piece touches an outline
    vertex, the inflated corner would poke out of the object: at a convex vertex the
    piece is also clipped by both incident outline edges, at a reflex vertex that none
    of its own edges meets, by a line `margin` away from the outside wedge.
    """
    pts = np.asarray(outline, float)
    n, k = len(pts), len(idx)
    own = {idx[i] for i in range(k) if (idx[(i + 1) % k] - idx[i]) % n == 1}
    cuts = set(own)  # outline edge j runs from vertex j to j + 1
    extra = []
    for v in idx:
        prev, nxt = pts[(v - 1) % n], pts[(v + 1) % n]
        if turn(prev, pts[v], nxt) > 0:  # convex outline vertex
            cuts |= {(v - 1) % n, v}
        elif (v - 1) % n not in own and v not in own:  # apex at a reflex vertex
            a = pts[v] - prev
            b = nxt - pts[v]
            w = b / np.hypot(*b) - a / np.hypot(*a)  # bisector of the outside wedge
            s = -w / np.hypot(*w)
            extra.append((pts[v] + margin * s, s))
    out = pts[idx]
    for j in sorted(cuts):
        e = pts[(j + 1) % n] - pts[j]
        nrm = np.array([-e[1], e[0]]) / np.hypot(*e)  # inward for CCW
        out = clip_halfplane(out, pts[j] + margin * nrm, nrm)
    for point, nrm in extra:
        out = clip_halfplane(out, point, nrm)
    return out


# ==== support feet ==========================================================================


def kmeans(points: np.ndarray, k: int, seed: int = 0, iters: int = 50) -> np.ndarray:
    """Lloyd's k-means with k-means++ seeding; returns the (k, 2) cluster means."""
    rng = np.random.default_rng(seed)
    centres = [points[rng.integers(len(points))]]
    for _ in range(1, k):
        d2 = np.min(((points[:, None] - np.array(centres)[None]) ** 2).sum(-1), axis=1)
        centres.append(points[rng.choice(len(points), p=d2 / d2.sum())])
    centres = np.array(centres)
    for _ in range(iters):
        label = np.argmin(((points[:, None] - centres[None]) ** 2).sum(-1), axis=1)
        new = np.array([points[label == j].mean(0) if np.any(label == j) else centres[j]
                        for j in range(k)])
        if np.allclose(new, centres, atol=1e-9):
            break
        centres = new
    return centres


def convex_hull(pts: np.ndarray) -> np.ndarray:
    """Indices of the convex hull of 2-D points, counter-clockwise (monotone chain)."""
    pts = np.asarray(pts, float)
    order = np.lexsort((pts[:, 1], pts[:, 0]))

    def chain(idx):
        out: list[int] = []
        for i in idx:
            while len(out) >= 2 and turn(pts[out[-2]], pts[out[-1]], pts[i]) <= 1e-15:
                out.pop()
            out.append(int(i))
        return out

    lower, upper = chain(order), chain(order[::-1])
    return np.array(lower[:-1] + upper[:-1])


def hull_foot_sites(shape: Shape, inset: float) -> np.ndarray:
    """The outline's convex-hull vertices, each moved `inset` inside both of its outline
    edges (CCW): where feet span the widest support polygon a foot sphere allows."""
    idx = convex_hull(shape.outline)
    nrm = shape.edge_normals
    n1, n2 = nrm[(idx - 1) % len(nrm)], nrm[idx]
    sites = shape.outline[idx] + inset * (n1 + n2) / (1.0 + np.sum(n1 * n2, 1))[:, None]
    for _ in range(3):  # tiny edges (butter): the bisector point may leave the outline
        sites = _pull_inside(shape, sites, inset)
    return sites[np.r_[True, np.linalg.norm(np.diff(sites, axis=0), axis=1) > 1e-6]]


def support_margin(feet: np.ndarray, com: np.ndarray) -> float:
    """Distance of `com` inside the convex hull of the feet (< 0: outside)."""
    h = feet[convex_hull(feet)]
    e = np.roll(h, -1, axis=0) - h
    e = e / np.linalg.norm(e, axis=1, keepdims=True)
    return float(np.min((com - h)[:, 1] * e[:, 0] - (com - h)[:, 0] * e[:, 1]))


def farthest_points(pts: np.ndarray, k: int, start: np.ndarray) -> np.ndarray:
    """`k` of `pts` by farthest-point selection, the first farthest from `start`."""
    pick = [int(np.argmax(np.linalg.norm(pts - start, axis=1)))]
    d = np.linalg.norm(pts - pts[pick[0]], axis=1)
    while len(pick) < min(k, len(pts)):
        pick.append(int(np.argmax(d)))
        d = np.minimum(d, np.linalg.norm(pts - pts[pick[-1]], axis=1))
    return pts[np.array(pick)]


def centre_feet(shape: Shape, feet: np.ndarray, com: np.ndarray, inset: float,
                iters: int = 60, tol: float = 1e-6) -> np.ndarray:
    """`feet` translated until their mean is `com`, feet that would leave the outline
    held `inset` inside it. Equally stiff feet then carry equal loads: a rigid body rests
    level (no tilt of the soft contacts) with its COM at the centre of pressure, well
    inside the support polygon."""
    com = np.asarray(com, float)
    f = _pull_inside(shape, np.asarray(feet, float), inset)
    for _ in range(iters):
        d = com - f.mean(0)
        if np.linalg.norm(d) < tol:
            break
        f = _pull_inside(shape, f + d * (len(f) / max(1, len(f) - 1)), inset)
    return f


def pressure_limit_surface_ratio(samples: np.ndarray, com: np.ndarray) -> float:
    """l = m_max / f_max of a rigid object on an elastic table: the linear pressure over
    its area (`samples`, uniform) whose centre is the COM (`foot_loads` of the samples,
    lifting off where it would pull). With the COM at the centroid it is uniform."""
    com = np.asarray(com, float)
    return float(foot_loads(samples, com) @ np.linalg.norm(samples - com, axis=1))


def spread_feet(shape: Shape, pattern: np.ndarray, com: np.ndarray, target: float,
                inset: float) -> np.ndarray:
    """`pattern` scaled about its mean and centred on the COM (`centre_feet`), the scale
    chosen so that the feet's mean distance to the COM (equal loads: the friction torque
    over mu m g) is `target`."""
    com = np.asarray(com, float)
    pattern = np.asarray(pattern, float)
    mid = pattern.mean(0)
    s_lo, s_hi, best = 0.0, 2.5, None
    for _ in range(24):  # bisection on the scale
        s = 0.5 * (s_lo + s_hi)
        feet = centre_feet(shape, com + (pattern - mid) * s, com, inset)
        l = float(np.mean(np.linalg.norm(feet - com, axis=1)))
        if best is None or abs(l - target) < abs(best[0] - target):
            best = (l, feet)
        if abs(l - target) < 1e-4 * target:
            break
        s_lo, s_hi = (s, s_hi) if l < target else (s_lo, s)
    return best[1]


def base_feet(shape: Shape, cells: np.ndarray, sites: np.ndarray, n_hull: int) -> np.ndarray:
    """The COM-independent foot pattern: `n_hull` hull feet (farthest-point picks of the
    inset hull vertices `sites`) and the interior `cells`; `spread_feet` places it."""
    hull = farthest_points(sites, n_hull, shape.centroid) if n_hull else np.zeros((0, 2))
    return np.r_[hull, np.asarray(cells, float)]


def support_feet(shape: Shape, pattern: np.ndarray, samples: np.ndarray, com: np.ndarray,
                 inset: float) -> np.ndarray:
    """Feet of an object with its COM at `com`: the foot `pattern` centred on the COM
    with equal loads and spread to the friction torque of a rigid object on an elastic
    table (`pressure_limit_surface_ratio`; uniform pressure for the centred COM). All feet
    carry load, the COM is the centre of pressure well inside their support polygon, and
    the object rests level. (Feet fixed under an off-centre COM left it near or outside
    their support polygon: it tipped onto its hull edge, up to 14 deg.)"""
    return spread_feet(shape, pattern, com, pressure_limit_surface_ratio(samples, com), inset)


def limit_surface_ratio(feet: np.ndarray, com: np.ndarray) -> float:
    """l = m_max / f_max of the feet's loads: sum_i w_i |f_i - com| (`foot_loads`, sum 1)."""
    com = np.asarray(com, float)
    return float(foot_loads(feet, com) @ np.linalg.norm(feet - com, axis=1))


def _pull_inside(shape: Shape, pts: np.ndarray, inset: float) -> np.ndarray:
    """Points closer than `inset` to (or outside) the outline moved to `inset` inside it."""
    closest, dist, edge, _ = shape.closest_point(pts)
    bad = (dist < inset) | ~shape.contains(pts)
    if not bad.any():
        return pts
    out = pts.copy()
    out[bad] = closest[bad] + inset * shape.edge_normals[edge[bad]]
    return out


# ==== generated URDF ========================================================================


def prism_obj(poly: np.ndarray, z0: float, z1: float) -> str:
    """OBJ text of a convex polygon extruded from z0 to z1 (collision: its hull is used)."""
    k = len(poly)
    v = [f"v {x:.9g} {y:.9g} {z:.9g}" for z in (z0, z1) for x, y in poly]
    f = ["f " + " ".join(str(i + 1) for i in reversed(range(k))),
         "f " + " ".join(str(k + i + 1) for i in range(k))]
    f += [f"f {i + 1} {(i + 1) % k + 1} {k + (i + 1) % k + 1} {k + i + 1}" for i in range(k)]
    return "\n".join(v + f) + "\n"


def extrusion_obj(outline: np.ndarray, z0: float, z1: float,
                  tris: list[tuple[int, int, int]] | None = None) -> str:
    """OBJ text with normals of a (possibly concave) outline extruded from z0 to z1."""
    k = len(outline)
    tris = triangulate(outline) if tris is None else tris
    v = [f"v {x:.9g} {y:.9g} {z:.9g}" for z in (z0, z1) for x, y in outline]
    e = np.roll(outline, -1, axis=0) - outline
    side = np.c_[e[:, 1], -e[:, 0]] / np.linalg.norm(e, axis=1, keepdims=True)
    vn = ["vn 0 0 -1", "vn 0 0 1"] + [f"vn {nx:.6g} {ny:.6g} 0" for nx, ny in side]
    f = [f"f {a + 1}//1 {c + 1}//1 {b + 1}//1" for a, b, c in tris]
    f += [f"f {k + a + 1}//2 {k + b + 1}//2 {k + c + 1}//2" for a, b, c in tris]
    for i in range(k):
        j, n = (i + 1) % k, i + 3
        f += [f"f {i + 1}//{n} {j + 1}//{n} {k + j + 1}//{n}",
              f"f {i + 1}//{n} {k + j + 1}//{n} {k + i + 1}//{n}"]
    return "\n".join(v + vn + f) + "\n"


def slab_inertia(shape: Shape, samples: np.ndarray, com: np.ndarray,
                 mass: float) -> dict[str, float]:
    """Diagonal inertia about `com` of a uniform slab, in the object frame.

    The product of inertia is left out on purpose: pybullet diagonalises the tensor and
    would silently rotate the base (COM) frame to its principal axes, so that
    getBasePositionAndOrientation no longer gave the object frame's yaw. Quasi-static
    pushing does not feel the difference.
    """
    d = samples - com
    h2 = shape.thickness ** 2 / 12.0
    xx, yy = np.mean(d[:, 0] ** 2), np.mean(d[:, 1] ** 2)
    return dict(ixx=mass * (yy + h2), iyy=mass * (xx + h2), izz=mass * (xx + yy),
                ixy=0.0, ixz=0.0, iyz=0.0)


def urdf_origin(xyz) -> str:
    return '<origin xyz="{:.9g} {:.9g} {:.9g}" rpy="0 0 0"/>'.format(*xyz)


def body_geometry(shape: Shape, c) -> dict:
    """The collision prisms, area samples, foot cells, triangles and foot pattern of
    `shape` under the settings `c` (a `pushaff.sim.world.SimConfig`)."""
    simple = simplify_outline(shape.outline, 0.0 if shape.is_convex else c.hull_tolerance)
    pieces = [shrink_piece(simple, idx, c.collision_margin) for idx in convex_pieces(simple)]
    pieces = [q for q in pieces if len(q) >= 3 and signed_area(q) > 1e-9]
    tris = triangulate(shape.outline)
    samples = area_samples(shape.outline, 20000, seed=c.seed, tris=tris)
    sites = hull_foot_sites(shape, c.foot_inset)
    n_hull = min(c.n_hull_feet, len(sites))
    cells = kmeans(samples[:4000], c.n_feet - n_hull, seed=c.seed)
    pattern = base_feet(shape, cells, sites, n_hull)
    return dict(pieces=pieces, samples=samples, cells=cells, tris=tris, pattern=pattern)
