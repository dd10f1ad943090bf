"""Quasi-static planar pushing with an ellipsoidal limit surface (Lynch et al. 1992).

With the limit surface H(f, m) = |f|^2 / f_max^2 + m^2 / m_max^2 and l = m_max / f_max, an
applied force f at contact r (relative to the COM) moves the object with a twist
proportional to (f, (r x f) / l^2). The contact point then moves with A f, where
A = I + r_perp r_perp^T / l^2 and r_perp = (-r_y, r_x). Sticking: the contact moves with
the pusher, f = A^-1 u. Sliding: f lies on the edge of the friction cone on the side of u,
and only the normal component of the pusher motion is transmitted.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

# to_object and to_world stay importable from here (callers: evaluation, tests)
from pushaff.core.geometry import cross, dot, pair, rotate, rotate_cs, to_world
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape


def _contact_map(r: np.ndarray, l: np.ndarray | float, f: np.ndarray) -> np.ndarray:
    """A f: contact-point velocity caused by force direction f at r."""
    rp = pair(-r[..., 1], r[..., 0])
    return f + rp * (dot(rp, f) / l**2)[..., None]


def _contact_map_inv(r: np.ndarray, l: np.ndarray, v: np.ndarray) -> np.ndarray:
    """A^-1 v, by Sherman-Morrison."""
    rp = pair(-r[..., 1], r[..., 0])
    return v - rp * (dot(rp, v) / (l**2 + dot(r, r)))[..., None]


def _expand(a: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """np.broadcast_to, skipped when `a` has the shape already (rollouts call it often)."""
    return a if a.shape == shape else np.broadcast_to(a, shape)


def push_motion(r: npt.ArrayLike, n: npt.ArrayLike, u: npt.ArrayLike, l: npt.ArrayLike,
                mu: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """One-step quasi-static prediction (docs/design.md §4 contract).

    r: contact point relative to the COM (..., 2); n: unit inward surface normal (..., 2);
    u: pusher displacement (..., 2); l: limit-surface ratio m_max/f_max (m); mu: pusher-object
    friction coefficient. Returns (dxy (..., 2) COM displacement, dtheta (...) radians), in the
    frame of the inputs. Zero where the pusher moves away from the surface (u.n <= 0).
    """
    r, n, u = (np.asarray(a, float) for a in (r, n, u))
    shape = r.shape if r.shape == n.shape == u.shape else np.broadcast_shapes(
        r.shape, n.shape, u.shape)
    r, n, u = (_expand(a, shape) for a in (r, n, u))
    l = _expand(np.asarray(l, float), shape[:-1])
    mu = _expand(np.asarray(mu, float), shape[:-1])

    alpha = np.arctan(mu)
    edge_l = rotate(n, alpha)  # friction-cone edges (force directions)
    edge_r = rotate(n, -alpha)
    vl, vr = _contact_map(r, l, edge_l), _contact_map(r, l, edge_r)  # motion-cone edges

    # Sticking when u lies between the motion-cone edges (A is positive definite, so it
    # keeps their orientation: vl is counter-clockwise of vr).
    inside = (cross(vr, u) >= 0) & (cross(u, vl) >= 0)
    # Outside: slide along the edge u is angularly closer to (not the side of n it is on,
    # which is wrong when the cone is skewed by a large offset r).
    ang_l = np.arctan2(np.abs(cross(vl, u)), dot(vl, u))
    ang_r = np.arctan2(np.abs(cross(vr, u)), dot(vr, u))
    vb = np.where((ang_l <= ang_r)[..., None], vl, vr)
    vb_n = dot(vb, n)
    u_n = dot(u, n)
    scale = np.where(vb_n > 1e-12, u_n / np.where(vb_n > 1e-12, vb_n, 1.0), 0.0)
    v_contact = np.where(inside[..., None], u, vb * scale[..., None])
    v_contact = np.where((u_n > 0)[..., None], v_contact, 0.0)

    f = _contact_map_inv(r, l, v_contact)
    return f, cross(r, f) / l**2


def sticks(r: npt.ArrayLike, n: npt.ArrayLike, u: npt.ArrayLike, l: np.ndarray | float,
           mu: npt.ArrayLike) -> np.ndarray:
    """Whether the push sticks (u inside the motion cone and moving into the surface)."""
    r, n, u = (np.asarray(a, float) for a in (r, n, u))
    alpha = np.arctan(np.asarray(mu, float))
    vl = _contact_map(r, l, rotate(n, alpha))
    vr = _contact_map(r, l, rotate(n, -alpha))
    return (cross(vr, u) >= 0) & (cross(u, vl) >= 0) & (dot(u, n) > 0)


# ---- substep rollout with contact tracking --------------------------------------------
def pose_compose(pose: npt.ArrayLike, dxy_com: np.ndarray, dtheta: np.ndarray | float,
                 com: npt.ArrayLike) -> np.ndarray:
    """New outline-frame pose after the COM moved by dxy (world) and rotated by dtheta."""
    pose = np.asarray(pose, float)
    th = pose[..., 2]
    com = _expand(np.asarray(com, float), pose[..., :2].shape)
    com_w = to_world(pose, com)
    th_new = th + dtheta
    origin = com_w + dxy_com - rotate(com, th_new)
    return np.concatenate([origin, th_new[..., None]], axis=-1)


@dataclass
class Rollout:
    """Result of pushing along straight lines, batched over B pushes and S substeps."""

    poses: np.ndarray  # (B, S+1, 3) object pose after each substep (index 0: start)
    lost: np.ndarray  # (B, S) contact was lost at or before this substep
    pusher: np.ndarray  # (B, S+1, 2) pusher centre, world frame


def _batch(pose: npt.ArrayLike, com: npt.ArrayLike, l: npt.ArrayLike, mu: npt.ArrayLike,
           start: npt.ArrayLike, u: npt.ArrayLike, substep: float, n_steps: int | None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Inputs of a rollout broadcast over the B pushes, the substep count and motion."""
    start = np.atleast_2d(np.asarray(start, float))
    u = np.atleast_2d(np.asarray(u, float))
    pose, com = np.atleast_2d(np.asarray(pose, float)), np.atleast_2d(np.asarray(com, float))
    b = max(len(start), len(u), len(pose), len(com), np.size(l), np.size(mu))
    start, u = np.broadcast_to(start, (b, 2)), np.broadcast_to(u, (b, 2))
    pose = np.array(np.broadcast_to(pose, (b, 3)), order="C")  # a writable copy
    com = np.broadcast_to(com, (b, 2))
    l = np.broadcast_to(np.asarray(l, float), (b,))
    mu = np.broadcast_to(np.asarray(mu, float), (b,))
    if n_steps is None:
        n_steps = max(1, int(np.ceil(np.linalg.norm(u, axis=1).max() / substep - 1e-9)))
    return pose, com, l, mu, start, u / n_steps, n_steps


def rollout(shape: Shape, pose: npt.ArrayLike, com: npt.ArrayLike, l: npt.ArrayLike,
            mu: npt.ArrayLike, start: npt.ArrayLike, u: npt.ArrayLike, substep: float = 0.005,
            radius: float = PUSHER_RADIUS, n_steps: int | None = None, contact_tol: float = 0.001,
            ) -> Rollout:
    """Roll the one-step model out over substeps of a straight pusher motion (compiled).

    The same as `rollout_reference`, bit for bit (pushaff.dynamics.rollout_numba), 4-7x faster in
    planning and the EKF (docs/results/performance.md).
    """
    from pushaff.dynamics.rollout_numba import rollout_kernel

    pose, com, l, mu, start, du, n_steps = _batch(pose, com, l, mu, start, u, substep,
                                                  n_steps)
    b = len(pose)
    alpha = np.arctan(mu)  # numpy's arctan and cos/sin, as push_motion (see rollout_numba)
    cone = np.empty((b, 4))
    cone[:, 0], cone[:, 1], cone[:, 2], cone[:, 3] = (np.cos(alpha), np.sin(alpha),
                                                      np.cos(-alpha), np.sin(-alpha))
    a, e, ee, crossing, blocks = kernel_terms(shape)
    poses, pusher = np.empty((b, n_steps + 1, 3)), np.empty((b, n_steps + 1, 2))
    lost = np.empty((b, n_steps), bool)
    rollout_kernel(a, e, ee, crossing, blocks, pose, _own(com), _own(l), cone, _own(start),
                   _own(du), float(radius), float(contact_tol), poses, lost, pusher)
    return Rollout(poses, lost, pusher)


def kernel_terms(shape: Shape) -> tuple[np.ndarray, ...]:
    """The kernel's per-edge constants of `shape` (outline, edges, their squared lengths,
    the crossing rule's terms, the edge blocks), kept in `shape.memo`: a planning step
    rolls out twice on the same outline."""
    if "rollout_terms" not in shape.memo:
        from pushaff.dynamics.rollout_numba import edge_blocks

        a = _own(shape.outline)
        nxt = np.roll(a, -1, axis=0)
        e = nxt - a
        ee = np.einsum("ij,ij->i", e, e)
        dy = np.where(nxt[:, 1] == a[:, 1], 1e-300, nxt[:, 1] - a[:, 1])
        crossing = np.stack([a[:, 0], a[:, 1], nxt[:, 1], nxt[:, 0] - a[:, 0], dy])
        shape.memo["rollout_terms"] = (a, e, ee, crossing, edge_blocks(a))
    return shape.memo["rollout_terms"]


def _own(a: npt.ArrayLike) -> np.ndarray:
    """C-contiguous and writable: numba types a read-only array (a broadcast view) apart,
    and each type is one more overload to load from the cache in a new process."""
    return np.require(a, float, ["C_CONTIGUOUS", "WRITEABLE"])


def rollout_reference(shape: Shape, pose: npt.ArrayLike, com: npt.ArrayLike, l: npt.ArrayLike,
                      mu: npt.ArrayLike, start: npt.ArrayLike, u: npt.ArrayLike,
                      substep: float = 0.005,
                      radius: float = PUSHER_RADIUS, n_steps: int | None = None,
                      contact_tol: float = 0.001) -> Rollout:
    """Roll the one-step model out over substeps of a straight pusher motion.

    A disk pusher of `radius` starts with centre `start` (world, (B, 2)) and moves by `u`
    ((B, 2)) in `n_steps` equal substeps (default: |u| / substep, at least 1). At each substep
    the contact is the outline point closest to the pusher centre and the normal points from
    the pusher centre to it, so the disk rolls around convex corners and finds the next
    face in concave ones. A pusher that starts off the surface moves freely until it
    touches; once it has touched, contact is lost when it is more than `contact_tol` from
    the outline (it slid off or separated), and the object then stays put. A pusher that
    never touches counts as lost too. `pose` (B, 3) or (3,), `com` (2,) or (B, 2) in the
    object frame, `l` and `mu` broadcast over B. The readable numpy version of `rollout`.
    """
    pose, com, l, mu, start, du, n_steps = _batch(pose, com, l, mu, start, u, substep,
                                                  n_steps)
    b = len(pose)
    poses = np.empty((b, n_steps + 1, 3))
    pusher = np.empty((b, n_steps + 1, 2))
    lost = np.zeros((b, n_steps), bool)
    poses[:, 0], pusher[:, 0] = pose, start
    q = start.copy()
    gone = np.zeros(b, bool)
    touched = np.zeros(b, bool)
    for k in range(n_steps):
        c, s = np.cos(-pose[:, 2]), np.sin(-pose[:, 2])  # into the object frame
        q_obj = rotate_cs(q - pose[:, :2], c, s)  # to_object(pose, q)
        point, dist, _, _ = shape.closest_point(q_obj)
        inside = shape.contains(q_obj)
        gap = np.where(inside, -dist, dist) - radius
        gone |= touched & (gap > contact_tol)
        touched |= gap <= contact_tol
        # Normal from pusher centre to the contact (flipped if the centre went inside).
        d = point - q_obj
        nd = np.linalg.norm(d, axis=1, keepdims=True)
        n_obj = np.where(inside[:, None], -d, d) / np.maximum(nd, 1e-12)
        r_obj = point - com
        du_obj = rotate_cs(du, c, s)
        # A pusher still approaching (gap > 0, within tolerance) transmits only the part of
        # the substep after touching; one that penetrated (gap < 0, first-order error of the
        # last substep) pushes the object back out along the normal.
        frac = np.clip(1.0 - np.maximum(gap, 0.0) / np.maximum(dot(du_obj, n_obj), 1e-12),
                       0.0, 1.0)
        u_eff = du_obj * frac[:, None] + np.maximum(-gap, 0.0)[:, None] * n_obj
        dxy, dth = push_motion(r_obj, n_obj, u_eff, l, mu)
        move = touched & ~gone
        new_pose = pose_compose(pose, rotate(dxy, pose[:, 2]), dth, com)
        pose = np.where(move[:, None], new_pose, pose)
        q = q + du
        poses[:, k + 1], pusher[:, k + 1] = pose, q
        lost[:, k] = gone | ~touched
    return Rollout(poses, lost, pusher)
