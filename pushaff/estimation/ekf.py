"""EKF over the object state x = (px, py, theta, cx, cy, l, mu) (filterpy).

Process model: the analytical substep rollout driven by the executed push (pusher start
and displacement); its Jacobian by finite differences in one batched rollout. Observation:
the object pose (identity selection, as the paper). After each step the centre of mass is
kept inside the outline and l, mu inside their physical ranges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from pushaff.core.config import conf_defaults
from pushaff.core.errors import ConfigError, require
from pushaff.core.geometry import wrap
from pushaff.dynamics.affordance import State
from pushaff.dynamics.quasistatic import rollout
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.polygon import simplify_outline
from pushaff.objects.shape import Shape

H = np.hstack([np.eye(3), np.zeros((3, 4))])


def pair_of(values: Any) -> tuple[float, float]:
    """A (low, high) range from a config's list."""
    low, high = values
    return float(low), float(high)


@dataclass(kw_only=True)
class EKFConfig:
    """The EKF's settings. Those without a default here are written in one place,
    conf/estimation/ekf.yaml (`from_conf`: its values, for code outside a composed
    config)."""

    estimate_com: bool  # false: the fixed_com ablation (c stays at its initial value)
    # Initial estimates: c at the object-frame origin (paper: zero); l, mu "reasonable".
    l0: float | None  # None: the shape's uniform-pressure value about its origin
    mu0: float
    # Initial standard deviations (m, degrees)
    p0_pos: float
    p0_rot_deg: float
    p0_com: float
    p0_l: float
    p0_mu: float
    # Process noise per push, standard deviations
    q_pos: float
    q_rot_deg: float
    q_com: float
    q_l: float
    q_mu: float
    # Observation noise of the pose
    r_pos: float
    r_rot_deg: float
    substep: float  # rollout substep of the process model
    model_tolerance: float  # m: the process model's outline, simplified (the rollout's cost
    # grows with the vertex count)
    l_range: tuple[float, float] = (0.005, 0.1)
    mu_range: tuple[float, float] = (0.05, 1.5)
    com_margin: float = 0.002  # keep c at least this far inside the outline
    fd_step: tuple[float, ...] = (1e-4, 1e-4, 1e-3, 1e-3, 1e-3, 5e-4, 1e-2)  # per state

    @classmethod
    def from_conf(cls, **overrides: Any) -> EKFConfig:
        """conf/estimation/ekf.yaml's settings, with `overrides`."""
        return cls(**{**conf_defaults("estimation/ekf.yaml", "ekf"), **overrides})

    def __post_init__(self):
        self.l_range, self.mu_range = pair_of(self.l_range), pair_of(self.mu_range)
        self.fd_step = tuple(self.fd_step)
        require(self, "estimation.ekf", positive=("substep", "mu0", "r_pos", "r_rot_deg"),
                non_negative=("model_tolerance", "p0_pos", "p0_rot_deg", "p0_com", "p0_l",
                              "p0_mu", "q_pos", "q_rot_deg", "q_com", "q_l", "q_mu",
                              "com_margin"))
        check_latent_bounds(self, "estimation.ekf")
        if len(self.fd_step) != 7 or min(self.fd_step) <= 0:
            raise ConfigError(f"estimation.ekf.fd_step={list(self.fd_step)}: 7 steps > 0")


def check_latent_bounds(cfg, where: str) -> None:
    """l0 (or null) and the l and mu ranges of an estimator's config."""
    if cfg.l0 is not None and not cfg.l0 > 0:
        raise ConfigError(f"{where}.l0={cfg.l0} must be > 0 (m) or null")
    for key in ("l_range", "mu_range"):
        lo, hi = getattr(cfg, key)
        if not 0 < lo < hi:
            raise ConfigError(f"{where}.{key}={[lo, hi]}: need 0 < low < high")


def model_shape(shape: Shape, tolerance: float) -> Shape:
    """The outline the estimator's rollouts use: many-vertex outlines simplified within
    `tolerance` (m), which the rollout's cost grows with."""
    if tolerance > 0 and len(shape.outline) > 16:
        return Shape(shape.name, simplify_outline(shape.outline, tolerance), shape.thickness,
                     shape.source)
    return shape


def _diag(*std):
    return np.diag(np.square(std))


class PushEKF:
    """Tracks one object through an episode."""

    def __init__(self, shape: Shape, cfg: EKFConfig, pose0, pusher_radius: float = PUSHER_RADIUS):
        shape = model_shape(shape, cfg.model_tolerance)
        # filterpy imports scipy.stats (0.6 s): only in runs that build an EKF
        from filterpy.kalman import ExtendedKalmanFilter

        from pushaff.dynamics.rollout_numba import warm

        warm()  # its process model's compiled rollout loaded now, not in the first update
        self.shape, self.cfg, self.radius = shape, cfg, pusher_radius
        l0 = cfg.l0 if cfg.l0 is not None else shape.limit_surface_ratio(np.zeros(2))
        self.ekf = ExtendedKalmanFilter(dim_x=7, dim_z=3)
        self.ekf.x = np.array([*np.asarray(pose0, float), 0.0, 0.0, l0, cfg.mu0])[:, None]
        rot0, rotq, rotr = np.radians([cfg.p0_rot_deg, cfg.q_rot_deg, cfg.r_rot_deg])
        com0, comq = (cfg.p0_com, cfg.q_com) if cfg.estimate_com else (0.0, 0.0)
        self.ekf.P = _diag(cfg.p0_pos, cfg.p0_pos, rot0, com0, com0, cfg.p0_l, cfg.p0_mu)
        self.ekf.Q = _diag(cfg.q_pos, cfg.q_pos, rotq, comq, comq, cfg.q_l, cfg.q_mu)
        self.ekf.R = _diag(cfg.r_pos, cfg.r_pos, rotr)
        self._constrain()

    # ---- state access -----------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return self.ekf.x[:, 0].copy()

    @property
    def P(self) -> np.ndarray:
        return self.ekf.P.copy()

    @property
    def state(self) -> State:
        return State.from_vector(self.x)

    # ---- process model ----------------------------------------------------------------
    def transition(self, xs: np.ndarray, start, u) -> np.ndarray:
        """f(x) for a batch of states (B, 7): the pose after the push; c, l, mu constant."""
        xs = np.atleast_2d(xs)
        ro = rollout(self.shape, xs[:, :3], xs[:, 3:5], np.maximum(xs[:, 5], 1e-4),
                     np.maximum(xs[:, 6], 0.0), np.asarray(start)[None], np.asarray(u)[None],
                     substep=self.cfg.substep, radius=self.radius)
        out = xs.copy()
        out[:, :3] = ro.poses[:, -1]
        return out

    def linearise(self, x, start, u, central: bool = False):
        """(f(x), d f / d x) by finite differences, all perturbations in one batched rollout.
        Forward differences by default; central ones (twice the rollouts) for checking."""
        step = np.asarray(self.cfg.fd_step)
        eps = np.diag(step)
        if central:
            f = self.transition(np.vstack([x[None], x + eps, x - eps]), start, u)
            return f[0], ((f[1:8] - f[8:]) / (2 * step)[:, None]).T
        f = self.transition(np.vstack([x[None], x + eps]), start, u)
        return f[0], ((f[1:] - f[0]) / step[:, None]).T

    def predict(self, start, u) -> None:
        """Propagate through the executed push: pusher centre `start`, displacement `u`."""
        f, F = self.linearise(self.x, start, u)
        self.ekf.F = F
        self.ekf.x = f[:, None]
        self.ekf.P = F @ self.ekf.P @ F.T + self.ekf.Q
        self.ekf.x_prior, self.ekf.P_prior = self.ekf.x.copy(), self.ekf.P.copy()
        self._constrain()

    # ---- observation ------------------------------------------------------------------
    def update(self, pose) -> None:
        """Fuse an observed pose (x, y, theta), wrapping the angle innovation."""
        z = np.asarray(pose, float)[:, None]
        self.ekf.update(z, HJacobian=lambda x: H, Hx=lambda x: x[:3], residual=_residual)
        self._constrain()

    def _constrain(self) -> None:
        x = self.ekf.x[:, 0]
        x[2] = float(wrap(x[2]))
        com = x[3:5]
        if self.shape.signed_distance(com) > -self.cfg.com_margin:
            x[3:5] = self._inside(com)
        x[5] = np.clip(x[5], *self.cfg.l_range)
        x[6] = np.clip(x[6], *self.cfg.mu_range)

    def _inside(self, com):
        """Nearest point at least com_margin inside the outline (towards the centroid)."""
        pt, _, edge, t = self.shape.closest_point(com)
        n = self.shape.normal_at(edge, t)
        cand = pt + self.cfg.com_margin * n
        return cand if self.shape.contains(cand) else self.shape.centroid.copy()


def _residual(z, hx):
    r = z - hx
    r[2] = wrap(r[2])
    return r
