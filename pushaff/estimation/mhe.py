"""Moving-horizon estimation of the object's parameters (estimation=mhe).

The EKF (pushaff.estimation.ekf) corrects c, l and mu by one linearised step per push and can
diverge when the COM is far from where it starts (45-92 mm COM errors at extreme COMs).
Here c, l and mu are instead re-fitted after every push to all pushes in a window: each
push k predicts, with the substep rollout (pushaff.dynamics.quasistatic), the pose observed after it
from the pose observed before it, and (c, l, mu) minimise the squared prediction errors in
units of the observation noise, plus a weak prior. So the fit is global in the history:

- it starts from the previous solution and from the best of a grid of COMs inside the
  outline (each with its uniform-pressure l), so it is not trapped where the EKF's
  linearisation leads it;
- pushes whose residual at the fit exceeds `gate` (chi-square, 3 dof) are dropped and the
  fit repeated (an outlier observation, a mis-read frame);
- the COM is kept inside the outline by a penalty, and projected inside at the end.

The pose is a per-component Kalman filter: the rollout with the fitted parameters
predicts it, the observation corrects it. Where the fit gates the latest push out, or
the frame is beyond the gate of that prediction, the model is what cannot be trusted
there: the pose is the observation (a prediction trusted instead lets the controller
stop on a pose the object never reached, or plan pushes that miss it: measured, 4 of
180 trials drifting 10 cm away in a 30-push cycle of lost contacts).
The class has the EKF's interface (predict, update, x, P, state), so the estimators
(pushaff.estimation.estimators) use it in place of the EKF.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pushaff.core.config import conf_defaults
from pushaff.core.errors import require
from pushaff.core.geometry import wrap
from pushaff.dynamics.affordance import State
from pushaff.dynamics.quasistatic import rollout
from pushaff.estimation.ekf import check_latent_bounds, model_shape, pair_of
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape


@dataclass(kw_only=True)
class MHEConfig:
    """The MHE's settings. Those without a default here are written in one place,
    conf/estimation/mhe.yaml (`from_conf`: its values, for code outside a composed
    config)."""

    window: int  # pushes kept in the fit
    l0: float | None  # prior l; None: the uniform-pressure value about the origin
    mu0: float
    prior_com: float  # m: standard deviations of the weak prior about (0, l0, mu0)
    prior_l: float
    prior_mu: float
    r_pos: float  # observation noise of the pose
    r_rot_deg: float
    q_pos: float  # model error of the pose prediction per push
    q_rot_deg: float
    gate: float  # chi-square (3 dof) beyond which a push or frame is an outlier
    grid: int  # COM candidates inside the outline for the global start
    max_nfev: int  # least-squares evaluations per start
    substep: float
    model_tolerance: float
    seed: int = 0  # of the COM grid (the yaml's: the run's seed)
    l_range: tuple[float, float] = (0.005, 0.1)
    mu_range: tuple[float, float] = (0.05, 1.5)
    com_margin: float = 0.002

    @classmethod
    def from_conf(cls, **overrides: Any) -> MHEConfig:
        """conf/estimation/mhe.yaml's settings, with `overrides`."""
        return cls(**{**conf_defaults("estimation/mhe.yaml", "mhe"), **overrides})

    def __post_init__(self):
        self.l_range, self.mu_range = pair_of(self.l_range), pair_of(self.mu_range)
        require(self, "estimation.mhe", positive=(
            "window", "mu0", "prior_com", "prior_l", "prior_mu", "r_pos", "r_rot_deg",
            "gate", "max_nfev", "substep"),
            non_negative=("q_pos", "q_rot_deg", "grid", "com_margin", "model_tolerance"))
        check_latent_bounds(self, "estimation.mhe")


class PushMHE:
    """Tracks one object through an episode (the EKF's interface)."""

    FD = np.array([2e-4, 2e-4, 2e-4, 5e-3])  # finite-difference steps of (cx, cy, l, mu)

    def __init__(self, shape: Shape, cfg: MHEConfig, pose0, pusher_radius: float = PUSHER_RADIUS):
        shape = model_shape(shape, cfg.model_tolerance)
        self.shape, self.cfg, self.radius = shape, cfg, pusher_radius
        l0 = cfg.l0 if cfg.l0 is not None else shape.limit_surface_ratio(np.zeros(2))
        self.prior = np.array([0.0, 0.0, np.clip(l0, *cfg.l_range), cfg.mu0])
        self.theta = self.prior.copy()
        self.theta[:2] = self._inside(self.theta[:2])
        self.sigma = np.array([cfg.r_pos, cfg.r_pos, np.radians(cfg.r_rot_deg)])
        self.q = np.array([cfg.q_pos, cfg.q_pos, np.radians(cfg.q_rot_deg)])
        self.pose = np.asarray(pose0, float).copy()
        self.var = self.sigma**2
        self.last_obs = self.pose.copy()  # the latest observation (the next push's start)
        self.pushes: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        self.inliers = np.zeros(0, bool)
        self.rejected_frames = 0  # frames taken as the pose, the prediction refused
        # the push awaiting its end observation: (observed pose, start, u, pose, variance)
        self.pending: tuple[np.ndarray, ...] | None = None
        self.theta_cov = np.diag(np.r_[cfg.prior_com, cfg.prior_com, cfg.prior_l,
                                       cfg.prior_mu] ** 2)
        if cfg.grid:
            g = shape.interior_samples(4 * cfg.grid, seed=cfg.seed)
            g = g[shape.signed_distance(g) < -cfg.com_margin][:cfg.grid]
            ls = np.clip([shape.limit_surface_ratio(c) for c in g], *cfg.l_range)
            self.grid = np.c_[g, ls]
        else:
            self.grid = np.zeros((0, 3))

    # ---- state access (as PushEKF) ------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return np.r_[self.pose, self.theta]

    @property
    def P(self) -> np.ndarray:
        p = np.zeros((7, 7))
        p[:3, :3] = np.diag(self.var)
        p[3:, 3:] = self.theta_cov
        return p

    @property
    def state(self) -> State:
        return State.from_vector(self.x)

    # ---- the model ------------------------------------------------------------------------
    def _predict_poses(self, thetas, starts, us, poses0):
        """End poses (T, N, 3) of N pushes for T parameter vectors (cx, cy, l, mu)."""
        t, n = len(thetas), len(starts)
        th = np.repeat(thetas, n, axis=0)
        ro = rollout(self.shape, np.tile(poses0, (t, 1)), th[:, :2], np.maximum(th[:, 2], 1e-4),
                     np.maximum(th[:, 3], 0.0), np.tile(starts, (t, 1)), np.tile(us, (t, 1)),
                     substep=self.cfg.substep, radius=self.radius)
        return ro.poses[:, -1].reshape(t, n, 3)

    def _push_residuals(self, thetas, data):
        """(T, N, 3) prediction errors in units of the observation noise."""
        z0, starts, us, z1 = data
        r = z1[None] - self._predict_poses(thetas, starts, us, z0)
        r[..., 2] = wrap(r[..., 2])
        return r / (np.sqrt(2) * self.sigma)  # both ends of a push are observed

    def _residuals(self, thetas, data):
        """(T, M): the pushes' residuals, the prior's and the inside penalty."""
        thetas = np.atleast_2d(thetas)
        c = self.cfg
        push = self._push_residuals(thetas, data).reshape(len(thetas), -1)
        prior = (thetas - self.prior) / np.array([c.prior_com, c.prior_com, c.prior_l,
                                                  c.prior_mu])
        out = self.shape.signed_distance(thetas[:, :2]) + c.com_margin
        return np.c_[push, prior, np.maximum(out, 0.0) / 0.0005]

    def _fit(self, data) -> tuple[np.ndarray, float, np.ndarray]:
        """Least squares from the previous solution and the best grid start."""
        from scipy.optimize import least_squares  # scipy: only in runs that build an MHE

        lo = np.r_[self.shape.outline.min(0), self.cfg.l_range[0], self.cfg.mu_range[0]]
        hi = np.r_[self.shape.outline.max(0), self.cfg.l_range[1], self.cfg.mu_range[1]]
        starts = [np.clip(self.theta, lo, hi)]
        if len(self.grid):
            cand = np.c_[self.grid, np.full(len(self.grid), self.theta[3])]
            cost = np.sum(self._residuals(cand, data) ** 2, axis=1)
            starts.append(np.clip(cand[np.argmin(cost)], lo, hi))

        def fun(th):
            return self._residuals(th, data)[0]

        def jac(th):
            r = self._residuals(np.vstack([th, th + np.diag(self.FD)]), data)
            return ((r[1:] - r[0]) / self.FD[:, None]).T

        best = None
        for s in starts:
            sol = least_squares(fun, s, jac=jac, bounds=(lo, hi), max_nfev=self.cfg.max_nfev,
                                x_scale=np.r_[0.01, 0.01, 0.01, 0.2])
            if best is None or sol.cost < best.cost:
                best = sol
        assert best is not None  # starts holds at least the previous solution
        return best.x, best.cost, best.jac

    def _gated_fit(self) -> None:
        data = [np.array(a) for a in zip(*self.pushes[-self.cfg.window:])]
        n = len(data[0])
        theta, _, _ = self._fit(data)
        chi2 = np.sum(self._push_residuals(theta[None], data)[0] ** 2, axis=1)
        keep = chi2 <= self.cfg.gate
        if keep.sum() < max(1, n // 2):  # the model, not the frames, is off: keep the best half
            keep = chi2 <= np.sort(chi2)[max(1, n // 2) - 1]
        if not keep.all():
            self.theta = theta
            theta, _, _ = self._fit([a[keep] for a in data])
        self.inliers = keep
        self.theta = theta
        self.theta[:2] = self._inside(theta[:2])
        r = self._residuals(np.vstack([theta, theta + np.diag(self.FD)]),
                            [a[keep] for a in data])
        j = ((r[1:] - r[0]) / self.FD[:, None]).T
        self.theta_cov = np.linalg.pinv(j.T @ j)  # Gauss-Newton covariance of the fit

    def fit_history(self, pushes) -> None:
        """Fit c, l, mu once to a recorded history `pushes` [(pose before, pusher start,
        u, pose after)]: the fit `update` makes after the last of them, without the
        refits after each one before (identification from logged pushes)."""
        self.pushes = [(np.asarray(a, float), np.asarray(b, float), np.asarray(c, float),
                        np.asarray(d, float)) for a, b, c, d in pushes]
        self._gated_fit()

    # ---- the filter ---------------------------------------------------------------------
    def predict(self, start, u) -> None:
        """Propagate the pose through the executed push with the current parameters."""
        start, u = np.asarray(start, float), np.asarray(u, float)
        self.pending = (self.last_obs.copy(), start, u, self.pose.copy(), self.var.copy())
        self.pose = self._predict_poses(self.theta[None], start[None], u[None],
                                        self.pose[None])[0, 0]
        self.var = self.var + self.q**2

    def update(self, pose) -> None:
        """Fuse an observed pose: refit c, l, mu to all pushes, then correct the pose."""
        z = np.asarray(pose, float)
        if self.pending is None:  # an observation without a push: fuse it into the pose
            self._fuse(z)
            return
        z_prev, start, u, pose_prev, var_prev = self.pending
        self.pending = None
        self.pushes.append((z_prev, start, u, z))
        self._gated_fit()
        self.pose = self._predict_poses(self.theta[None], start[None], u[None],
                                        pose_prev[None])[0, 0]
        self.var = var_prev + self.q**2
        self.last_obs = z.copy()
        innov = z - self.pose
        innov[2] = wrap(innov[2])
        far = np.sum(innov**2 / (self.var + self.sigma**2)) > self.cfg.gate
        if far or not self.inliers[-1]:  # the model mispredicts this push: trust the frame
            self.rejected_frames += 1
            self.pose, self.var = z.copy(), self.sigma**2
            self.pose[2] = wrap(self.pose[2])
            return
        self._fuse(z)

    def _fuse(self, z) -> None:
        k = self.var / (self.var + self.sigma**2)
        innov = z - self.pose
        innov[2] = wrap(innov[2])
        self.pose = self.pose + k * innov
        self.pose[2] = wrap(self.pose[2])
        self.var = (1 - k) * self.var

    def _inside(self, com):
        """COM at least com_margin inside the outline (else the nearest such point)."""
        com = np.asarray(com, float)
        if self.shape.signed_distance(com) <= -self.cfg.com_margin:
            return com.copy()
        pt, _, edge, t = self.shape.closest_point(com)
        cand = pt + self.cfg.com_margin * self.shape.normal_at(edge, t)
        return cand if self.shape.contains(cand) else self.shape.centroid.copy()
