"""The substep rollout of pushaff.dynamics.quasistatic compiled with numba
(docs/design.md §8).

`rollout_reference` in pushaff.dynamics.quasistatic is the readable numpy version; this kernel
performs
the same floating-point operations in the same order per push, so it returns the same bits
(tests/dynamics/test_rollout_numba.py checks it on random pushes). Two things stay in numpy, outside
the kernel, because numpy's vectorised arctan differs from libm's in the last bit: the
friction-cone half-angle arctan(mu) and its cosine and sine are passed in. The one libm
call left whose last bit may differ from numpy's is arctan2 in choosing the motion-cone
edge to slide along; it decides only between two edges at practically equal angles.

The numpy version costs O(B V) array operations per substep (B pushes, V outline vertices)
plus some forty numpy calls' overhead; here a substep of one push is a loop over the
outline's edges, with no temporaries. The edges go in blocks of `BLOCK` consecutive ones
with their bounding boxes (`edge_blocks`): the closest-point search skips a block whose
box is farther than an edge already found, the crossing rule one whose y span the query
misses. The edges that remain are visited in index order with the same arithmetic, so the
result is the full loop's (the first minimum, the same crossing count): on butter's 636
edges a substep reads some 40 boxes and two or three blocks instead of 1272 edges.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

BLOCK = 16  # edges per bounding box of `edge_blocks`
# Boxes grow by BOX_MARGIN (m) and a block is skipped only when its distance, shrunk by the
# factor KEEP, exceeds the bound: the rounding of a projected point (~1e-17 m) and of the
# distances can then never skip an edge that the full loop would choose.
BOX_MARGIN = 1e-9
KEEP = 1.0 - 1e-9


def edge_blocks(outline: np.ndarray) -> np.ndarray:
    """(ceil(V / BLOCK), 6) per block of consecutive edges: x min, x max, y min, y max of
    its box grown by BOX_MARGIN (closest point), then its exact y min and y max (the
    crossing rule)."""
    a = np.asarray(outline, float)
    b = np.roll(a, -1, axis=0)
    n = -(-len(a) // BLOCK)
    out = np.empty((n, 6))
    for j in range(n):
        seg = np.concatenate([a[j * BLOCK:(j + 1) * BLOCK], b[j * BLOCK:(j + 1) * BLOCK]])
        lo, hi = seg.min(axis=0), seg.max(axis=0)
        out[j] = (lo[0] - BOX_MARGIN, hi[0] + BOX_MARGIN, lo[1] - BOX_MARGIN,
                  hi[1] + BOX_MARGIN, lo[1], hi[1])
    return out


@njit(cache=True)
def _closest_in(qx, qy, ax, ay, ex, ey, ee, lo, hi, best, bx, by):
    """Edges lo..hi-1 of `_closest`'s loop, continuing from (best, bx, by)."""
    for v in range(lo, hi):
        dx, dy = qx - ax[v], qy - ay[v]
        t = (dx * ex[v] + dy * ey[v]) / ee[v]
        t = min(max(t, 0.0), 1.0)
        px, py = ax[v] + t * ex[v], ay[v] + t * ey[v]
        wx, wy = qx - px, qy - py
        d2 = wx * wx + wy * wy
        if d2 < best:  # strict: the first minimum, as np.argmin
            best, bx, by = d2, px, py
    return best, bx, by


@njit(cache=True)
def _box_d2(qx, qy, box):
    """Squared distance from (qx, qy) to a block's grown box."""
    dx = max(box[0] - qx, 0.0, qx - box[1])
    dy = max(box[2] - qy, 0.0, qy - box[3])
    return dx * dx + dy * dy


@njit(cache=True)
def _closest(qx, qy, ax, ay, ex, ey, ee, blocks, lb):
    """Closest outline point to (qx, qy): (px, py, squared distance) as Shape.closest_point.

    The block nearest by its box bounds the distance; then every block whose box is within
    that bound is searched in index order (`lb`: scratch, one entry per block)."""
    nv, nb = len(ax), len(blocks)
    near, near_d2 = 0, np.inf
    for j in range(nb):
        lb[j] = _box_d2(qx, qy, blocks[j])
        if lb[j] < near_d2:
            near, near_d2 = j, lb[j]
    bound = _closest_in(qx, qy, ax, ay, ex, ey, ee, near * BLOCK,
                        min(nv, (near + 1) * BLOCK), np.inf, 0.0, 0.0)[0]
    best, bx, by = np.inf, 0.0, 0.0
    for j in range(nb):
        if not lb[j] * KEEP > bound:  # NaN anywhere: searched, as the full loop
            best, bx, by = _closest_in(qx, qy, ax, ay, ex, ey, ee, j * BLOCK,
                                       min(nv, (j + 1) * BLOCK), best, bx, by)
    return bx, by, best


@njit(cache=True)
def _contains(qx, qy, ax, ay, by, dx, dy, blocks):
    """Crossing rule, as Shape.contains; a block whose y span [min, max) misses qy has no
    edge that straddles it."""
    count = 0
    nv = len(ax)
    for j in range(len(blocks)):
        if qy < blocks[j, 4] or qy >= blocks[j, 5]:
            continue
        for v in range(j * BLOCK, min(nv, (j + 1) * BLOCK)):
            if (ay[v] > qy) != (by[v] > qy):
                if qx < ax[v] + (qy - ay[v]) * dx[v] / dy[v]:
                    count += 1
    return count % 2 == 1


@njit(cache=True)
def _contact_map(rx, ry, l2, fx, fy):
    """A f (physics._contact_map)."""
    px, py = -ry, rx
    k = (px * fx + py * fy) / l2
    return fx + px * k, fy + py * k


@njit(cache=True)
def _push_motion(rx, ry, nx, ny, ux, uy, l, ca, sa, car, sar):
    """physics.push_motion for one push; (ca, sa), (car, sar): cos, sin of +-arctan(mu)."""
    l2 = l * l
    vlx, vly = _contact_map(rx, ry, l2, ca * nx - sa * ny, sa * nx + ca * ny)
    vrx, vry = _contact_map(rx, ry, l2, car * nx - sar * ny, sar * nx + car * ny)
    inside = (vrx * uy - vry * ux >= 0) and (ux * vly - uy * vlx >= 0)
    ang_l = math.atan2(abs(vlx * uy - vly * ux), vlx * ux + vly * uy)
    ang_r = math.atan2(abs(vrx * uy - vry * ux), vrx * ux + vry * uy)
    bx, by = (vlx, vly) if ang_l <= ang_r else (vrx, vry)
    vb_n = bx * nx + by * ny
    u_n = ux * nx + uy * ny
    scale = u_n / vb_n if vb_n > 1e-12 else 0.0
    if not u_n > 0:
        vx, vy = 0.0, 0.0
    elif inside:
        vx, vy = ux, uy
    else:
        vx, vy = bx * scale, by * scale
    px, py = -ry, rx
    k = (px * vx + py * vy) / (l2 + (rx * rx + ry * ry))
    fx, fy = vx - px * k, vy - py * k
    return fx, fy, (rx * fy - ry * fx) / l2


@njit(cache=True)
def rollout_kernel(outline: np.ndarray, edges: np.ndarray, ee: np.ndarray, crossing: np.ndarray,
                   blocks: np.ndarray, pose: np.ndarray, com: np.ndarray, l: np.ndarray,
                   cone: np.ndarray, start: np.ndarray, du: np.ndarray, radius: float,
                   contact_tol: float, poses: np.ndarray, lost: np.ndarray,
                   pusher: np.ndarray) -> None:
    """Fill poses (B, S+1, 3), lost (B, S), pusher (B, S+1, 2) as physics.rollout_reference.

    outline (V, 2), edges (V, 2) and ee (V,): Shape._edges; crossing (5, V):
    Shape._crossing_terms; blocks: edge_blocks(outline); pose (B, 3), com (B, 2), l (B,),
    cone (B, 4): cos, sin of arctan(mu) and of -arctan(mu); start, du (B, 2).
    """
    ax, ay, ex, ey = outline[:, 0], outline[:, 1], edges[:, 0], edges[:, 1]
    cax, cay, cby, cdx, cdy = crossing[0], crossing[1], crossing[2], crossing[3], crossing[4]
    n_steps = lost.shape[1]
    lb = np.empty(len(blocks))
    for b in range(pose.shape[0]):
        x, y, th = pose[b, 0], pose[b, 1], pose[b, 2]
        qx, qy = start[b, 0], start[b, 1]
        dux, duy = du[b, 0], du[b, 1]
        cx, cy = com[b, 0], com[b, 1]
        gone, touched = False, False
        poses[b, 0, 0], poses[b, 0, 1], poses[b, 0, 2] = x, y, th
        pusher[b, 0, 0], pusher[b, 0, 1] = qx, qy
        for k in range(n_steps):
            c, s = math.cos(-th), math.sin(-th)  # into the object frame
            rx, ry = qx - x, qy - y
            ox, oy = c * rx - s * ry, s * rx + c * ry
            px, py, d2 = _closest(ox, oy, ax, ay, ex, ey, ee, blocks, lb)
            dist = math.sqrt(d2)
            inside = _contains(ox, oy, cax, cay, cby, cdx, cdy, blocks)
            gap = (-dist if inside else dist) - radius
            gone = gone or (touched and gap > contact_tol)
            touched = touched or gap <= contact_tol
            dx, dy = px - ox, py - oy
            nd = max(math.sqrt(dx * dx + dy * dy), 1e-12)
            if inside:
                dx, dy = -dx, -dy
            nx, ny = dx / nd, dy / nd
            uox, uoy = c * dux - s * duy, s * dux + c * duy
            frac = 1.0 - max(gap, 0.0) / max(uox * nx + uoy * ny, 1e-12)
            frac = min(max(frac, 0.0), 1.0)
            push = max(-gap, 0.0)
            ux, uy = uox * frac + push * nx, uoy * frac + push * ny
            if touched and not gone:
                fx, fy, dth = _push_motion(px - cx, py - cy, nx, ny, ux, uy, l[b],
                                           cone[b, 0], cone[b, 1], cone[b, 2], cone[b, 3])
                cw, sw = math.cos(th), math.sin(th)
                # pose_compose(pose, rotate(f, th), dth, com)
                wx, wy = cw * fx - sw * fy, sw * fx + cw * fy
                comx, comy = cw * cx - sw * cy + x, sw * cx + cw * cy + y
                th_new = th + dth
                cn, sn = math.cos(th_new), math.sin(th_new)
                x = comx + wx - (cn * cx - sn * cy)
                y = comy + wy - (sn * cx + cn * cy)
                th = th_new
            qx, qy = qx + dux, qy + duy
            poses[b, k + 1, 0], poses[b, k + 1, 1], poses[b, k + 1, 2] = x, y, th
            pusher[b, k + 1, 0], pusher[b, k + 1, 1] = qx, qy
            lost[b, k] = gone or not touched


def warm() -> None:
    """Load the kernel now (from numba's on-disk cache; compiled on a cold cache), so that
    the first planning step of a process does not pay for it. physics.rollout passes every
    array C-contiguous and writable, so this call's types are the ones every call has and
    one cached overload serves them all (docs/results/performance.md, first step)."""
    tri = np.array([[0.0, 0.0], [0.02, 0.0], [0.0, 0.02]])
    edges = np.roll(tri, -1, axis=0) - tri
    crossing = np.ones((5, 3))
    rollout_kernel(tri, edges, np.einsum("ij,ij->i", edges, edges), crossing,
                   edge_blocks(tri), np.zeros((1, 3)), np.zeros((1, 2)), np.full(1, 0.01),
                   np.ones((1, 4)), np.zeros((1, 2)), np.zeros((1, 2)), 0.005, 0.001,
                   np.empty((1, 2, 3)), np.empty((1, 1), np.bool_), np.empty((1, 2, 2)))
