"""Identification of mu, the l scale and the COM per object x surface from real pushes
(evaluation.real_pushes `fit=cv`): the rollout's poses at every 1 cm of travel and at the
end, fitted to the measured ones over the whole trajectory (the COM is observable in how
the rotation builds up along a push, not only in its end)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from evaluation.real_models import Case, Params, rollout_many
from pushaff.geometry import wrap

BOUNDS = {"mu": (0.02, 1.5), "l_scale": (0.3, 1.6)}
DEG_PER_MM = 1.0  # the loss weighs 1 deg of rotation error as 1 mm of position error


def trajectory_loss(cases: list[Case], params: Params, substep: float) -> float:
    """Mean over the pushes and their marks of |position error| (mm) + |rotation error|
    (deg) / DEG_PER_MM: an L1 loss, so a push the model cannot explain (a slide-off it
    misses) does not drag the fit."""
    preds = rollout_many(cases, params, substep)
    total, n = 0.0, 0
    for c, p in zip(cases, preds):
        pos = np.linalg.norm(p[:, :2] - c.measured[:, :2], axis=1) * 1000
        rot = np.degrees(np.abs(wrap(p[:, 2] - c.measured[:, 2])))
        total += float(np.sum(pos + rot / DEG_PER_MM))
        n += len(pos)
    return total / n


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
