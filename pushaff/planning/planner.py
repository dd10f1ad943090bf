"""Greedy push planning: contact proposal (eq. 1 + softmax, rdn, geo) and push optimisation.

A contact-reasoning planner (`ContactPlanner`) is a contact proposal composed with a push
optimiser (and, outside this module, an affordance model): each is a small strategy class
(`PROPOSALS`, `OPTIMISERS`: the names a planner config chooses them by), so a new method
is a new conf/planner yaml or a new part. Any object with `plan(state, goal) -> Plan` is a
planner to the controller (`Planner`; a learned baseline is one: its conf/planner yaml's
`_target_` builds it, docs/design.md §2). Scores are costs (lower is better):
eq. 1 with translation error in `translation_unit` and rotation error in degrees weighted
by lambda.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any, Protocol

import numpy as np

from pushaff.core.config import conf_defaults
from pushaff.core.errors import ConfigError
from pushaff.core.geometry import cross as _cross
from pushaff.core.geometry import rotate as _rotate
from pushaff.core.geometry import to_world, wrap
from pushaff.dynamics.affordance import ANGLES_DEG, LENGTHS, AffordanceMap, State
from pushaff.dynamics.push_path import approach_start
from pushaff.dynamics.quasistatic import kernel_terms, rollout
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape

UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}


@dataclass(kw_only=True)
class PlannerConfig:
    """A contact-reasoning planner's settings: its method (conf/planner, where each
    method's proposal and optimiser are written) and the `planning` keys."""

    method: str  # the name in tables
    proposal: str  # eq1 | random | geometric (PROPOSALS)
    optimiser: str  # rollout | direct (OPTIMISERS)
    contacts: int = 1  # k candidate contact points per step
    lam: float = 2.0  # eq. 1 weight of the rotation error (degrees)
    # Eq. 1 mixes a length and degrees and the paper leaves the length unit open; with
    # millimetres, lambda = 2 weighs 1 degree as 2 mm, "stronger" than translation as the
    # paper says. Centimetres (1 degree = 2 cm) make the planner so averse to rotation that
    # it creeps along in short pushes (tri1 translation, 60 trials: 23 % success, 22.5 steps;
    # `python -m evaluation planning.translation_unit=cm only=[tri1]`).
    translation_unit: str = "mm"
    # Softmax temperature in score units (mm-equivalents); the paper leaves it open. 2 keeps
    # the best points likely while still sampling their neighbours.
    temperature: float = 2.0
    substep: float = 0.005  # rollout substep (paper: 0.5 cm)
    max_length: float = 0.05  # longest push (paper: 5 cm)
    min_length: float = 0.01  # shortest push (paper: 1 cm)
    # The desired motion of one step is the whole remaining pose error: the score of a push
    # is how close it brings the object to the goal itself (greedy, as the paper).
    geo_rotation_deg: float = 2.0  # geo: below this rotation, stay near the line m
    geo_band: float = 0.02  # geo: half-width of the band around m (2 cm)
    geo_min_translation: float = 0.005  # geo: below this, select by torque sign only
    pusher_radius: float = PUSHER_RADIUS
    # The rig's approach (its `clearance`): a push into the surface starts this far back
    # along the push line. The rollouts start there too, so they predict the push the rig
    # executes: at an acute corner, a pusher that approaches along a line close to the
    # adjacent edge touches that edge first and slides along it, where a rollout started at
    # the corner (touching, normal = the bisector) predicts a full push. Planning at 0 on
    # the sim rig (clearance 2 mm) repeated such a push for 30 steps (tri1 translation).
    approach: float = 0.0
    # Robust push optimisation: each push scored by its mean over the estimate's state
    # and this many draws of (c, l, mu) from the estimate's covariance (0: the estimate
    # alone, as the paper), the draws' standard normals fixed by `robust_seed` (the same
    # every step, so that plans differ by the estimate and not by the draw).
    robust_samples: int = 0
    robust_seed: int = 0
    # Step 1's base push directions, degrees from the inward normal (the paper's five, those
    # of the representative pushes). Narrower ones keep every push near its normal, where
    # a compliant wrist that yields sideways under load stays on its line
    # (docs/results/sim_real.md, pushes near the normal).
    angles_deg: tuple[float, ...] = ANGLES_DEG

    @classmethod
    def from_conf(cls, method: str, **overrides: Any) -> PlannerConfig:
        """conf/planner/`method`.yaml's method, proposal and optimiser, with `overrides`
        (the `planning` keys, `contacts`)."""
        d = conf_defaults(f"planner/{method}.yaml", "")
        return cls(**{k: d[k] for k in ("method", "proposal", "optimiser")}, **overrides)

    def __post_init__(self):
        if self.proposal not in PROPOSALS:
            raise ConfigError(f"proposal '{self.proposal}' unknown; one of {list(PROPOSALS)}")
        if self.optimiser not in OPTIMISERS:
            raise ConfigError(f"optimiser '{self.optimiser}' unknown; one of "
                             f"{list(OPTIMISERS)}")
        if self.contacts < 1:
            raise ConfigError("contacts (k) must be >= 1")
        self.angles_deg = tuple(float(a) for a in self.angles_deg)
        check_planning(self)
        if self.optimiser == "direct" and self.angles_deg != tuple(ANGLES_DEG):
            raise ConfigError(f"planning.angles_deg={list(self.angles_deg)}: the direct "
                              "optimiser reads the affordance map's own directions "
                              f"{list(ANGLES_DEG)}; other directions need optimiser rollout")


def check_planning(p: Any) -> None:
    """The `planning` keys every planner shares (attributes of `p`: a PlannerConfig, or the
    composed `planning` node a planner of another kind is handed)."""
    if p.translation_unit not in UNITS:
        raise ConfigError(f"translation_unit must be one of {list(UNITS)}")
    if p.approach < 0:
        raise ConfigError(f"approach={p.approach} must be >= 0 (m)")
    for key in ("substep", "temperature", "min_length", "max_length", "pusher_radius"):
        if not getattr(p, key) > 0:
            raise ConfigError(f"planning.{key}={getattr(p, key)} must be > 0")
    if p.min_length > p.max_length:
        raise ConfigError(f"planning.min_length={p.min_length} > max_length="
                          f"{p.max_length}: the shortest push must not be longer "
                          "than the longest")
    if p.lam < 0:
        raise ConfigError(f"planning.lam={p.lam} must be >= 0")
    angles = [float(a) for a in getattr(p, "angles_deg", ANGLES_DEG)]
    if len(angles) < 3 or any(b <= a for a, b in zip(angles, angles[1:])) or \
            max(abs(a) for a in angles) >= 90:
        raise ConfigError(f"planning.angles_deg={angles}: at least three increasing "
                          "directions strictly within 90 degrees of the normal (step 4 "
                          "fits a parabola through three)")
    if getattr(p, "robust_samples", 0) < 0:
        raise ConfigError(f"planning.robust_samples={p.robust_samples} must be >= 0 (0: "
                          "the estimate alone)")


@dataclass
class Plan:
    contact: np.ndarray  # (2,) world
    normal: np.ndarray  # (2,) world, inward
    push: np.ndarray  # (2,) world displacement of the pusher
    score: float
    predicted: np.ndarray  # (3,) predicted pose change dx, dy (world), dtheta
    candidates: np.ndarray  # (k, 2) world contact candidates
    candidate_scores: np.ndarray  # (k,) optimised score of each candidate
    plan_ms: float = 0.0

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


class Planner(Protocol):
    """What the controller asks of a planner: a push for the believed state towards the
    goal. One that proposes contacts may also have `avoid` (ContactPlanner's), which the
    controller sets to the contacts its pushes missed."""

    def plan(self, state: State, goal: np.ndarray) -> Plan: ...


class Scorer:
    """Eq. 1 for a fixed desired motion (v_d in some frame, theta_d)."""

    def __init__(self, v_d: np.ndarray, th_d: float, lam: float, unit: str):
        self.v_d, self.th_d, self.lam, self.k = np.asarray(v_d, float), th_d, lam, UNITS[unit]

    def __call__(self, v_p: np.ndarray, th_p: np.ndarray) -> np.ndarray:
        # |v_d - v_p| as np.linalg.norm(axis=-1) computes it (sqrt of x^2 + y^2, the same
        # bits) without its temporaries: the proposal scores every push of the map
        dx, dy = self.v_d[..., 0] - v_p[..., 0], self.v_d[..., 1] - v_p[..., 1]
        trans = np.sqrt(dx * dx + dy * dy) * self.k
        return trans + self.lam * np.degrees(np.abs(self.th_d - th_p))


def squares(x: np.ndarray) -> np.ndarray:
    """x ** 2 per element as a scalar: numpy's scalar power, which `parabola_min`'s
    figures have always used, not an array's x * x."""
    return np.array([v**2 for v in np.asarray(x, float).ravel()]).reshape(np.shape(x))


def parabola_min(x: np.ndarray, y: np.ndarray, x_sq: np.ndarray) -> np.ndarray:
    """Minimisers of the parabolas through three points, rows of x, y (n, 3), clamped to
    the row's x range; a row whose parabola does not open upwards gives its lowest x.
    x_sq: squares(x)."""
    x0, x1, x2 = x[:, 0], x[:, 1], x[:, 2]
    y0, y1, y2 = y[:, 0], y[:, 1], y[:, 2]
    q0, q1, q2 = x_sq[:, 0], x_sq[:, 1], x_sq[:, 2]
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (q2 * (y0 - y1) + q1 * (y2 - y0) + q0 * (y1 - y2)) / den
    best = x[np.arange(len(x)), np.argmin(y, axis=1)]
    with np.errstate(divide="ignore", invalid="ignore"):
        vertex = np.clip(-b / (2 * a), x.min(axis=1), x.max(axis=1))
    return np.where(~np.isfinite(a) | (a <= 1e-12), best, vertex)


@dataclass
class Step:
    """One planning step, as its proposal and optimiser see it: the believed state, the
    goal, the affordance map, eq. 1 in the object frame (`scorer`), the desired motion in
    the world (`v_d_world`, `th_d`) and, once proposed, the candidates (`cand`: map
    indices; `pts_w`, `nrm_w`: their world points and inward normals)."""

    state: State
    goal: np.ndarray
    amap: AffordanceMap
    scorer: Scorer
    v_d_world: np.ndarray
    th_d: float
    cand: np.ndarray | None = None
    pts_w: np.ndarray | None = None
    nrm_w: np.ndarray | None = None


class Eq1Proposal:
    """Sample k points by the softmax of their eq. 1 scores (the paper's method)."""

    def propose(self, planner: ContactPlanner, amap: AffordanceMap, scorer: Scorer,
                state: State, goal: np.ndarray) -> np.ndarray:
        scores = planner.contact_scores(amap, scorer)
        p = np.exp(-(scores - scores.min()) / planner.cfg.temperature)
        p = np.where(amap.feasible, p, 0.0)
        n_ok = np.count_nonzero(p)
        return planner.rng.choice(len(p), size=min(planner.cfg.contacts, n_ok), replace=False,
                                  p=p / p.sum())


def _random_points(planner: ContactPlanner, pool: np.ndarray) -> np.ndarray:
    return planner.rng.choice(pool, size=min(planner.cfg.contacts, len(pool)), replace=False)


class RandomProposal:
    """rdn: k feasible points uniformly at random."""

    def propose(self, planner: ContactPlanner, amap: AffordanceMap, scorer: Scorer,
                state: State, goal: np.ndarray) -> np.ndarray:
        return _random_points(planner, np.flatnonzero(amap.feasible))


class GeometricProposal:
    """geo: k random points among those the geometric heuristic allows (all feasible ones
    where it allows none)."""

    def propose(self, planner: ContactPlanner, amap: AffordanceMap, scorer: Scorer,
                state: State, goal: np.ndarray) -> np.ndarray:
        feas = amap.feasible
        sel = np.flatnonzero(feas & planner.geo_mask(amap, state, goal))
        return _random_points(planner, sel if len(sel) else np.flatnonzero(feas))


class RolloutOptimiser:
    """The paper's push optimisation, scored in the world frame."""

    def optimise(self, planner: ContactPlanner, step: Step):
        world_scorer = Scorer(step.v_d_world, step.th_d, planner.cfg.lam,
                              planner.cfg.translation_unit)
        return planner.optimise(step.state, step.pts_w, step.nrm_w, world_scorer)


class DirectOptimiser:
    """The direct variant, in the object frame, then turned into the world."""

    def optimise(self, planner: ContactPlanner, step: Step):
        pose = np.asarray(step.state.pose, float)
        pushes_o, s_star, pred_o = planner.direct(step.amap, step.cand, step.scorer)
        pred = np.concatenate([_rotate(pred_o[:, :2], pose[2]), pred_o[:, 2:]], axis=1)
        return _rotate(pushes_o, pose[2]), s_star, pred


# the names a planner config chooses its parts by (planner.proposal, planner.optimiser)
PROPOSALS = {"eq1": Eq1Proposal, "random": RandomProposal, "geometric": GeometricProposal}
OPTIMISERS = {"rollout": RolloutOptimiser, "direct": DirectOptimiser}


class ContactPlanner:
    """The paper's planner: a contact proposal and a push optimiser on an affordance
    model (`predict(state) -> AffordanceMap`)."""

    def __init__(self, cfg: PlannerConfig, shape: Shape, affordance: Any,
                 rng: np.random.Generator):
        self.cfg, self.shape, self.affordance, self.rng = cfg, shape, affordance, rng
        self.angles = np.radians(cfg.angles_deg)
        self.angles_sq = squares(self.angles)
        self.proposal = PROPOSALS[cfg.proposal]()
        self.optimiser = OPTIMISERS[cfg.optimiser]()
        if cfg.optimiser == "rollout":  # the compiled rollout loaded and the outline's
            from pushaff.dynamics.rollout_numba import warm  # terms for it kept now, not

            warm()  # in the first step
            kernel_terms(shape)
        # optional: object-frame points (M, 2) -> (M,) bool, contacts to leave out (the
        # controller's mispredicted contacts, pushaff.agent.progress)
        self.avoid = None
        # the estimate's (c, l, mu) covariance (4, 4), set by the controller before each
        # plan; the robust optimisation draws from it (None: the estimate alone)
        self.latent_cov: np.ndarray | None = None
        self._normals = np.random.default_rng(cfg.robust_seed).standard_normal(
            (int(cfg.robust_samples), 4))

    def _without_avoided(self, amap: AffordanceMap) -> AffordanceMap:
        """The map with the avoided contacts infeasible, while k feasible ones remain."""
        if self.avoid is None:
            return amap
        keep = amap.feasible & ~np.asarray(self.avoid(amap.points), bool)
        if keep.sum() < self.cfg.contacts:
            return amap
        return replace(amap, feasible=keep)

    # ---- contact proposal -------------------------------------------------------------
    def propose(self, amap: AffordanceMap, scorer: Scorer, state: State,
                goal: np.ndarray) -> np.ndarray:
        """Indices of k candidate outline points (the configured proposal)."""
        return self.proposal.propose(self, amap, scorer, state, goal)

    @staticmethod
    def contact_scores(amap: AffordanceMap, scorer: Scorer) -> np.ndarray:
        """Eq. 1: best score over the representative pushes at each point (object frame)."""
        s = scorer(amap.motion[..., :2], amap.motion[..., 2])
        s = s.min(axis=1)
        return np.where(amap.feasible, s, np.inf)

    def geo_mask(self, amap: AffordanceMap, state: State, goal) -> np.ndarray:
        """The paper's geometric heuristic (its baseline figure), in the world frame."""
        cfg = self.cfg
        pts = to_world(np.asarray(state.pose), amap.points)
        p, d = state.pose[:2], np.asarray(goal[:2], float)
        th_d = float(wrap(goal[2] - state.pose[2]))
        dist = np.linalg.norm(d - p)
        if dist < cfg.geo_min_translation:
            # Pure rotation: the line m is undefined; take points whose normal push turns
            # the object the desired way.
            com_w = to_world(np.asarray(state.pose), state.com)
            nw = _rotate(amap.normals, state.pose[2])
            torque = _cross(pts - com_w, nw)
            return np.sign(torque) == np.sign(th_d)
        m = (d - p) / dist
        rel = pts - p
        behind = rel @ m < 0  # the far side of n from the goal affords pushing towards it
        side = _cross(m, rel)  # > 0 left of m
        if abs(np.degrees(th_d)) < cfg.geo_rotation_deg:
            rot = np.abs(side) < cfg.geo_band
        else:
            rot = side < 0 if th_d > 0 else side > 0  # right of m turns counter-clockwise
        return behind & rot

    # ---- push optimisation ------------------------------------------------------------
    def _rollout_scores(self, state, starts, pushes, scorer, n_steps=None):
        """Score every substep prefix of straight pushes (world frame); (B, S) scores and
        the estimate's predicted motion. With `robust_samples`, the scores are the mean
        over the estimate and its draws (`latent_draws`)."""
        def motion(com, l, mu):
            ro = rollout(self.shape, state.pose, com, l, mu, starts, pushes,
                         substep=self.cfg.substep, radius=self.cfg.pusher_radius,
                         n_steps=n_steps)
            return ro.poses[:, 1:] - ro.poses[:, :1]

        d = motion(state.com, state.l, state.mu)
        scores = scorer(d[..., :2], d[..., 2])
        draws = self.latent_draws(state)
        for com, l, mu in draws:
            dk = motion(com, l, mu)
            scores = scores + scorer(dk[..., :2], dk[..., 2])
        return scores / (1 + len(draws)), d

    def latent_draws(self, state) -> list[tuple[np.ndarray, float, float]]:
        """(c, l, mu) draws of the estimate's spread (`latent_cov`), each c inside the
        outline (a draw outside it takes the estimate's c), l and mu positive."""
        if not len(self._normals) or self.latent_cov is None:
            return []
        cov = np.asarray(self.latent_cov, float)
        w, v = np.linalg.eigh(0.5 * (cov + cov.T))
        x = np.r_[state.com, state.l, state.mu] + (
            self._normals * np.sqrt(np.clip(w, 0, None))) @ v.T
        inside = self.shape.signed_distance(x[:, :2]) < 0
        com = np.where(inside[:, None], x[:, :2], np.asarray(state.com, float))
        l = np.maximum(x[:, 2], 0.25 * float(state.l))
        mu = np.clip(x[:, 3], 0.05, 1.0)
        return [(com[i], float(l[i]), float(mu[i])) for i in range(len(x))]

    def _truncate(self, scores, n_sub):
        """Best prefix of each push, no shorter than min_length (of the push after the
        approach: prefix j ends (j + 1) / n_sub of the way through approach + max_length)."""
        cfg = self.cfg
        travel = cfg.max_length + cfg.approach
        first = max(0, int(np.ceil((cfg.min_length + cfg.approach) / travel * n_sub - 1e-9))
                    - 1)
        best = first + np.argmin(scores[:, first:], axis=1)
        return best, scores[np.arange(len(scores)), best]

    def _approach_starts(self, pts_w, nrm_w, dirs):
        """Pusher starts of pushes along `dirs` (..., 2) at the contacts: touching along
        the normal, then backed off by the approach along the push as the rig does."""
        return approach_start(pts_w, nrm_w, dirs, self.cfg.pusher_radius, self.cfg.approach)

    def optimise(self, state: State, pts_w, nrm_w, scorer: Scorer):
        """The paper's five steps at each candidate (vectorised over candidates)."""
        cfg = self.cfg
        k = len(pts_w)
        nb = len(self.angles)
        dirs = _rotate(np.repeat(nrm_w[:, None], nb, axis=1), self.angles)  # (k, 5, 2)
        starts = self._approach_starts(pts_w[:, None], nrm_w[:, None], dirs)
        travel = cfg.max_length + cfg.approach
        n_sub = int(round(cfg.max_length / cfg.substep)) + int(np.ceil(
            cfg.approach / cfg.substep - 1e-9))
        s, _ = self._rollout_scores(state, starts.reshape(-1, 2),
                                    dirs.reshape(-1, 2) * travel, scorer, n_sub)
        _, sbar = self._truncate(s, n_sub)
        sbar = sbar.reshape(k, nb)
        # Step 4: interpolate the direction between the best base push and its neighbours.
        ang = self.interp_angles(sbar)
        u_dir = _rotate(nrm_w, ang)
        # Step 5: optimise the length of that direction like steps 1-3.
        s2, d2 = self._rollout_scores(state, self._approach_starts(pts_w, nrm_w, u_dir),
                                      u_dir * travel, scorer, n_sub)
        best, s_star = self._truncate(s2, n_sub)
        length = (best + 1) * travel / n_sub - cfg.approach
        pushes = u_dir * length[:, None]
        predicted = d2[np.arange(k), best]
        return pushes, s_star, predicted

    def interp_angles(self, sbar: np.ndarray) -> np.ndarray:
        """Step 4 for rows of base-direction scores (k, 5): the parabola's minimiser through
        the best direction and its neighbours (the three at that end for an end one)."""
        mid = np.clip(np.argmin(sbar, axis=1), 1, len(self.angles) - 2)
        idx = mid[:, None] + np.array([-1, 0, 1])
        return parabola_min(self.angles[idx], np.take_along_axis(sbar, idx, axis=1),
                            self.angles_sq[idx])

    def direct(self, amap: AffordanceMap, cand, scorer: Scorer):
        """Direct variant: the affordance predictions of the 5 directions, linearly rescaled
        to the desired motion instead of rolled out (directions interpolated linearly)."""
        cfg = self.cfg
        long_i = np.arange(len(ANGLES_DEG)) * len(LENGTHS) + LENGTHS.index(cfg.max_length)
        m = amap.motion[cand][:, long_i]  # (k, 5, 3) object frame, for max_length pushes
        alpha = np.linspace(cfg.min_length / cfg.max_length, 1.0, 41)
        s = scorer(alpha[:, None, None, None] * m[None, ..., :2],
                   alpha[:, None, None] * m[None, ..., 2])
        sbar = s.min(axis=0)  # (k, 5)
        pushes, s_star, pred = [], [], []
        for i, a in enumerate(self.interp_angles(sbar)):
            j = np.clip(np.searchsorted(self.angles, a) - 1, 0, len(self.angles) - 2)
            w = (a - self.angles[j]) / (self.angles[j + 1] - self.angles[j])
            mi = (1 - w) * m[i, j] + w * m[i, j + 1]
            si = scorer(alpha[:, None] * mi[:2], alpha * mi[2])
            bi = int(np.argmin(si))
            nrm = amap.normals[cand[i]]
            pushes.append(_rotate(nrm, a) * cfg.max_length * alpha[bi])
            s_star.append(si[bi])
            pred.append(alpha[bi] * mi)
        return np.array(pushes), np.array(s_star), np.array(pred)

    # ---- one planning step ------------------------------------------------------------
    def plan(self, state: State, goal: np.ndarray) -> Plan:
        t0 = time.perf_counter()
        pose = np.asarray(state.pose, float)
        goal = np.asarray(goal, float)
        th_d = float(wrap(goal[2] - pose[2]))
        v_d_world = goal[:2] - pose[:2]
        amap = self._without_avoided(self.affordance.predict(state))
        obj_scorer = Scorer(_rotate(v_d_world, -pose[2]), th_d, self.cfg.lam,
                            self.cfg.translation_unit)
        cand = self.propose(amap, obj_scorer, state, goal)
        pts_w = to_world(pose, amap.points[cand])
        nrm_w = _rotate(amap.normals[cand], pose[2])
        pushes, s_star, pred = self.optimiser.optimise(self, Step(
            state, goal, amap, obj_scorer, v_d_world, th_d, cand, pts_w, nrm_w))
        i = int(np.argmin(s_star))
        return Plan(pts_w[i], nrm_w[i], pushes[i], float(s_star[i]), pred[i], pts_w, s_star,
                    (time.perf_counter() - t0) * 1e3)
