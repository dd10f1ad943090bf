"""The push models scored on real pushes (evaluation.real_pushes): each predicts the
object pose at given pusher travels from the measured start pose and tip path.

A `Case` is one real push as the models see it: the pose and tip at rest, the straight
tip motion `u`, the travels `marks` (every 1 cm, then the end) and the measured poses
there. `Params` are the latent properties (mu, an l scale of the uniform-pressure l, the
COM); `nominal` is the analytical model's assumption (COM at the centroid, uniform
pressure, mu = 0.25).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from pushaff.core.geometry import cross, dot, pose_mul, rotate, to_object
from pushaff.core.paths import resolve_path
from pushaff.data.mitpush import TIP_RADIUS, ReaderConfig, RealPush, read_pushes
from pushaff.dynamics.affordance import ANGLES_DEG, LENGTHS, State, origin_motion
from pushaff.dynamics.quasistatic import push_motion, rollout
from pushaff.objects.sets import load_object_set

if TYPE_CHECKING:
    from omegaconf import DictConfig

MARK = 0.01  # m of pusher travel between compared poses


@dataclass(frozen=True)
class Params:
    mu: float = 0.25
    l_scale: float = 1.0  # l = l_scale x the uniform-pressure l about the COM
    com: tuple[float, float] | None = None  # object frame; None: the centroid

    def com_of(self, shape) -> np.ndarray:
        return shape.centroid if self.com is None else np.asarray(self.com, float)

    def l_of(self, shape) -> float:
        return self.l_scale * shape.limit_surface_ratio(self.com_of(shape))


@dataclass
class Case:
    push: RealPush
    pose0: np.ndarray  # (3,) object pose at rest
    tip0: np.ndarray  # (2,) tip centre at rest
    u: np.ndarray  # (2,) tip motion, world
    marks: np.ndarray  # (K,) travels compared: 1 cm, 2 cm, ..., the end
    measured: np.ndarray  # (K, 3) measured poses there
    lag: float = 0.0  # s the object's motion onset trails the tip's (mitpush.sync)

    @property
    def shape(self):
        return self.push.shape


def make_case(push: RealPush) -> Case:
    """The measured poses at every 1 cm of travel along the push line and at the end."""
    tip0, u = push.tip[0], push.tip[-1] - push.tip[0]
    length = float(np.linalg.norm(u))
    along = dot(push.tip - tip0, np.broadcast_to(u / length, push.tip.shape))
    along = np.maximum.accumulate(along)  # the tip never backs up (noise at rest)
    marks = np.r_[np.arange(1, int(length / MARK + 1e-9) + 1) * MARK, length]
    marks = np.unique(np.round(marks, 6))
    measured = np.stack([np.interp(marks, along, c) for c in push.object_pose.T], axis=1)
    measured[-1] = push.object_pose[-1]
    return Case(push, push.object_pose[0].copy(), tip0, u, marks, measured)


def load_cases(cfg: DictConfig) -> tuple[list[Case], list[tuple[str, str]]]:
    """The readable pushes under `cfg.data` as cases, and (file, why) of those refused;
    the object set and reader settings from the real-push configs' shared keys."""
    from omegaconf import OmegaConf

    shapes = load_object_set(cfg.objects.shapes)
    pushes, failed = read_pushes(resolve_path(cfg.data), shapes,
                                 ReaderConfig(**OmegaConf.to_container(cfg.reader)))
    return [make_case(p) for p in pushes], failed


def save_table(rows: list[dict], out: Path, name: str) -> pd.DataFrame:
    """The stage's rows as a table, written to <out>/<name>."""
    table = pd.DataFrame(rows)
    table.to_csv(out / name, index=False)
    return table


def done_line(n_read: int, n_refused: int, table: pd.DataFrame, out: Path, name: str,
              seconds: float) -> str:
    """What a real-push stage prints when it has written its table and report."""
    return (f"{n_read} pushes read, {n_refused} refused; {len(table)} rows in {out / name}, "
            f"report {out / 'report.md'} ({seconds:.1f} s)")


def by_object(cases: list[Case]) -> dict[tuple[str, str], list[Case]]:
    """Cases grouped per (object, surface)."""
    groups: dict[tuple[str, str], list[Case]] = {}
    for c in cases:
        groups.setdefault((c.push.name.object, c.push.name.surface), []).append(c)
    return groups


def predict_rollout(case: Case, params: Params, substep: float = 0.001) -> np.ndarray:
    """pushaff.dynamics.quasistatic.rollout along the measured tip line, poses at `case.marks`."""
    return rollout_many([case], params, substep)[0]


def rollout_many(cases: list[Case], params: Params, substep: float = 0.001, **options
                 ) -> list[np.ndarray]:
    """`predict_rollout` of several pushes of one shape in one batched rollout; `options`
    are rollout keywords (radius, contact_tol) in place of the tip's."""
    shape = cases[0].shape
    lengths = np.array([np.linalg.norm(c.u) for c in cases])
    n = max(1, int(np.ceil(lengths.max() / substep)))
    # every push moves in n equal substeps of its own length: index k is travel k / n
    r = rollout(shape, np.array([c.pose0 for c in cases]), params.com_of(shape),
                params.l_of(shape), params.mu, np.array([c.tip0 for c in cases]),
                np.array([c.u for c in cases]), n_steps=n, **{"radius": TIP_RADIUS, **options})
    out = []
    for i, c in enumerate(cases):
        s = np.linspace(0.0, lengths[i], n + 1)
        out.append(np.stack([np.interp(c.marks, s, r.poses[i, :, j]) for j in range(3)], 1))
    return out


def contact_at_rest(case: Case) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(contact point, inward normal, push direction), object frame, of the tip at rest."""
    shape = case.shape
    q = to_object(case.pose0, case.tip0)
    point, _, edge, t = shape.closest_point(q[None])
    normal = shape.normal_at(edge, t)[0]
    direction = rotate(case.u / np.linalg.norm(case.u), -case.pose0[2])
    return point[0], normal, direction


def predict_onestep(case: Case, params: Params) -> np.ndarray:
    """The paper's one-step analytical prediction (push_motion) for a push of each
    mark's length from the start."""
    shape = case.shape
    point, normal, direction = contact_at_rest(case)
    com = params.com_of(shape)
    k = len(case.marks)
    u = direction[None] * case.marks[:, None]
    dxy, dth = push_motion(np.broadcast_to(point - com, (k, 2)), np.broadcast_to(normal,
                           (k, 2)), u, params.l_of(shape), params.mu)
    motion = origin_motion(dxy, dth, com)
    return np.stack([pose_mul(case.pose0, m) for m in motion])


def predict_static(case: Case, params: Params) -> np.ndarray:
    return np.broadcast_to(case.pose0, (len(case.marks), 3)).copy()


def predict_follow(case: Case, params: Params) -> np.ndarray:
    """The object translates with the pusher, without turning."""
    d = case.u / np.linalg.norm(case.u)
    out = predict_static(case, params)
    out[:, :2] += case.marks[:, None] * d
    return out


class LearnedModel:
    """The committed affordance net (trained in simulation only) at the contact sample
    nearest the tip, interpolated in angle between its representative directions and in
    length between 0, 1 and 5 cm (linearly beyond). Pushes more than 60 deg off the
    normal lie outside its directions: ValueError, recorded as not scored."""

    def __init__(self, checkpoint=None):
        self.checkpoint = checkpoint
        self._nets: dict[str, object] = {}

    def _net(self, shape):
        from pushaff.planning.learned import LearnedAffordance

        if shape.name not in self._nets:
            self._nets[shape.name] = LearnedAffordance(shape, self.checkpoint,
                                                       pusher_radius=TIP_RADIUS)
        return self._nets[shape.name]

    def by_length(self, shape, pose: np.ndarray, point: np.ndarray, direction: np.ndarray,
                  params: Params, clamp: bool = False) -> np.ndarray:
        """(2, 3) the net's origin motion (object frame) of the 1 cm and 5 cm pushes along
        `direction` (object frame) at the contact sample nearest `point`, interpolated in
        angle between its directions, for the object at `pose`; beyond them: ValueError,
        or with `clamp` the nearest direction's."""
        i = int(np.argmin(np.linalg.norm(shape.points - point, axis=1)))
        n = shape.normals[i]
        angle = float(np.degrees(np.arctan2(cross(n, direction), dot(n, direction))))
        if abs(angle) > max(ANGLES_DEG) + 0.5 and not clamp:
            raise ValueError(f"push {angle:.0f} deg off the normal, outside the net's "
                             f"directions (+-{max(ANGLES_DEG):g} deg)")
        state = State(pose, params.com_of(shape), params.l_of(shape), params.mu)
        motion = self._net(shape).predict(state).motion[i].reshape(len(ANGLES_DEG),
                                                                  len(LENGTHS), 3)
        return np.stack([np.interp(angle, ANGLES_DEG, motion[:, j, c])
                         for j in range(len(LENGTHS)) for c in range(3)]).reshape(
                             len(LENGTHS), 3)

    def __call__(self, case: Case, params: Params) -> np.ndarray:
        point, _, direction = contact_at_rest(case)
        by_length = self.by_length(case.shape, case.pose0, point, direction, params)
        # 0 -> 1 cm -> 5 cm, linear in each piece, the last extended beyond 5 cm
        lo, hi = LENGTHS
        m = case.marks[:, None]
        pred = np.where(m <= lo, by_length[0] * m / lo,
                        by_length[0] + (by_length[1] - by_length[0]) * (m - lo) / (hi - lo))
        return np.stack([pose_mul(case.pose0, q) for q in pred])


class LearnedRollout(LearnedModel):
    """The same net chained along the push in steps of its shorter representative push
    (1 cm, up to each mark), as the rollout chains the analytical model over its substeps:
    each step's contact is the outline point nearest the tip at the object's pose so far
    and its motion is the net's 1 cm push there (linear in length for the last, shorter
    step), predicted for that pose. A push that starts more than 60 deg off the normal is
    not scored (as `lrn`); later steps beyond the net's directions take the nearest
    one's. Once the tip is more than `contact_tol` from the outline it has slid off, and
    the object stays."""

    def __init__(self, checkpoint=None, contact_tol: float = 0.001):
        super().__init__(checkpoint)
        self.contact_tol = contact_tol

    def __call__(self, case: Case, params: Params) -> np.ndarray:
        shape, pose = case.shape, case.pose0.copy()
        d = case.u / np.linalg.norm(case.u)
        out, done, lost = [], 0.0, False
        for k, mark in enumerate(case.marks):
            step = float(mark - done)
            tip = to_object(pose, case.tip0 + done * d)
            point, dist, _, _ = shape.closest_point(tip[None])
            gap = (-dist[0] if shape.contains(tip[None])[0] else dist[0]) - TIP_RADIUS
            lost |= k > 0 and gap > self.contact_tol
            direction = rotate(d, -pose[2])
            if not lost and step > 0:
                motion = self.by_length(shape, pose, point[0], direction, params,
                                        clamp=k > 0)[0]
                pose = pose_mul(pose, motion * step / LENGTHS[0])
            out.append(pose.copy())
            done = float(mark)
        return np.stack(out)


def with_com(params: Params, com) -> Params:
    return replace(params, com=None if com is None else (float(com[0]), float(com[1])))
