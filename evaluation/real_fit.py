"""Identification of mu, the l scale and the COM per object x surface from real pushes
(evaluation.real_pushes `fit=cv`): the rollout's poses at every 1 cm of travel and at the
end, fitted to the measured ones over the whole trajectory (the COM is observable in how
the rotation builds up along a push, not only in its end)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from evaluation.real_models import Case, Params, rollout_many
from pushaff.core.geometry import wrap
from pushaff.data.mitpush import TIP_RADIUS

BOUNDS = {"mu": (0.02, 1.5), "l_scale": (0.3, 1.6)}
DEG_PER_MM = 1.0  # the loss weighs 1 deg of rotation error as 1 mm of position error


def mark_loss(case: Case, pred: np.ndarray) -> float:
    """Sum over the push's marks of |position error| (mm) + |rotation error| (deg) /
    DEG_PER_MM."""
    pos = np.linalg.norm(pred[:, :2] - case.measured[:, :2], axis=1) * 1000
    rot = np.degrees(np.abs(wrap(pred[:, 2] - case.measured[:, 2])))
    return float(np.sum(pos + rot / DEG_PER_MM))


def trajectory_loss(cases: list[Case], params: Params, substep: float) -> float:
    """Mean over the pushes and their marks of `mark_loss`: an L1 loss, so a push the
    model cannot explain (a slide-off it misses) does not drag the fit."""
    preds = rollout_many(cases, params, substep)
    return sum(mark_loss(c, p) for c, p in zip(cases, preds)) / sum(len(c.marks)
                                                                    for c in cases)


def fit_params(cases: list[Case], start: Params, substep: float = 0.002,
               maxiter: int = 120) -> Params:
    """Nelder-Mead over (mu, l_scale, COM) from `start`; the COM is kept inside the
    outline and mu, l_scale within BOUNDS by a penalty."""
    shape = cases[0].shape
    com0 = start.com_of(shape)

    def params_of(x) -> Params:
        return Params(float(x[0]), float(x[1]), (float(x[2]), float(x[3])))

    def loss(x) -> float:
        pen = 0.0
        for v, (lo, hi) in zip(x[:2], BOUNDS.values()):
            pen += 1e3 * (max(0.0, lo - v) + max(0.0, v - hi))
        if pen > 0 or not shape.contains(np.asarray(x[2:4])[None])[0]:
            return 1e3 + pen
        return trajectory_loss(cases, params_of(x), substep)

    x0 = np.r_[start.mu, start.l_scale, com0]
    simplex = np.array([x0, x0 + [0.1, 0, 0, 0], x0 + [0, 0.2, 0, 0],
                        x0 + [0, 0, 0.01, 0], x0 + [0, 0, 0, 0.01]])
    res = minimize(loss, x0, method="Nelder-Mead", options={
        "initial_simplex": simplex, "maxiter": maxiter, "xatol": 1e-4, "fatol": 1e-3})
    return params_of(res.x)


def segments(case: Case) -> list[tuple]:
    """The push as the controller observes it online: one (pose before, tip start, tip
    motion, pose after) per 1 cm of travel, the poses measured at the marks."""
    d = case.u / np.linalg.norm(case.u)
    at = np.r_[0.0, case.marks]
    poses = np.vstack([case.pose0, case.measured])
    return [(poses[k], case.tip0 + at[k] * d, (at[k + 1] - at[k]) * d, poses[k + 1])
            for k in range(len(case.marks))]


def fit_params_mhe(cases: list[Case], start: Params, mhe_cfg: dict) -> Params:
    """pushaff.estimation.mhe's fit of (COM, l, mu) over every 1 cm segment of the pushes (the
    controller's online estimator, its window holding them all), its prior at `start`."""
    from pushaff.estimation.mhe import MHEConfig, PushMHE

    shape = cases[0].shape
    history = [s for c in cases for s in segments(c)]
    cfg = MHEConfig(**{**mhe_cfg, "window": len(history), "mu0": start.mu,
                       "l0": start.l_of(shape)})
    mhe = PushMHE(shape, cfg, cases[0].pose0, pusher_radius=TIP_RADIUS)
    mhe.fit_history(history)
    cx, cy, l, mu = mhe.theta
    com = np.array([cx, cy])
    return Params(float(mu), float(l / shape.limit_surface_ratio(com)), (float(cx), float(cy)))


def fit_shared(cases: list[Case], start: Params, substep: float = 0.002,
               maxiter: int = 80) -> Params:
    """Nelder-Mead over one (mu, l_scale) shared by pushes of several objects (those of
    one surface: mu is a property of the pusher and surface), each object's COM at its
    centroid (the solid objects' true COM)."""
    by_shape: dict[str, list[Case]] = {}
    for c in cases:
        by_shape.setdefault(c.shape.name, []).append(c)
    marks = {k: sum(len(c.marks) for c in v) for k, v in by_shape.items()}

    def loss(x) -> float:
        pen = sum(1e3 * (max(0.0, lo - v) + max(0.0, v - hi))
                  for v, (lo, hi) in zip(x, BOUNDS.values()))
        if pen > 0:
            return 1e3 + pen
        p = Params(float(x[0]), float(x[1]))
        return sum(trajectory_loss(v, p, substep) * marks[k] for k, v in by_shape.items()
                   ) / sum(marks.values())

    x0 = np.r_[start.mu, start.l_scale]
    res = minimize(loss, x0, method="Nelder-Mead", options={
        "initial_simplex": np.array([x0, x0 + [0.1, 0], x0 + [0, 0.2]]), "maxiter": maxiter,
        "xatol": 1e-4, "fatol": 1e-3})
    return Params(float(res.x[0]), float(res.x[1]))
