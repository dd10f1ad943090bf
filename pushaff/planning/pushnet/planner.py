"""`planner=pushnet`: Push-Net's planning loop (docs/guide/pushnet.md).

Per step: the centred mask of the object (the frame's own top-down mask where the estimator
gives one, `estimation=perceived`; else the shape the estimator knows rasterised at its
pose), a sub-goal at most `subgoal_pos` / `subgoal_rot_deg` toward the goal,
its image (the mask rotated and shifted), `candidates` sampled pushes scored with the two
image features computed once and shared, cost e_w + e_x + e_y, the argmin executed. The
memory is saved before scoring (scoring never changes it) and stepped once with the chosen
push, which the harness executes next.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
import torch

from pushaff.core.errors import ConfigError, InputFileError
from pushaff.core.geometry import wrap
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.shape import Shape
from pushaff.planning.planner import Plan, check_planning
from pushaff.planning.pushnet import images, released
from pushaff.planning.pushnet.net import PushNet
from pushaff.planning.pushnet.sampler import sample_pushes

if TYPE_CHECKING:

    from pushaff.dynamics.affordance import State
    from pushaff.objects.shape import Shape

DEFAULT_CHECKPOINT = PROJECT_ROOT / "pushaff" / "assets" / "checkpoints" / "pushnet.pt"


@dataclass
class PushNetConfig:
    # a plain-torch export (training) or a released .pth.tar; None: the committed one
    checkpoint: str | None = None
    candidates: int = 1000
    subgoal_pos: float = 0.05  # m, sub-goal translation step (the paper: 5 cm)
    subgoal_rot_deg: float = 10.0  # sub-goal rotation step (the paper: 10 deg)
    pusher_radius: float = PUSHER_RADIUS
    px_size: float = images.RES  # m per pixel of the mask frame (docs/guide/pushnet.md)
    # where candidate pushes end and start (pushnet.sampler.regions): inside the mask
    # shrunk to `inner`, in the ring between the mask scaled by `ring`; the released
    # planner's 0.9 and 1.4-2.0 (a shorter ring: shorter pushes)
    inner: float = 0.9
    ring: tuple[float, float] = (1.4, 2.0)

    def __post_init__(self) -> None:
        self.ring = (float(self.ring[0]), float(self.ring[1]))
        if not (0 < self.inner <= 1 and 1 < self.ring[0] < self.ring[1]):
            raise ConfigError(f"planner.inner={self.inner}, ring={list(self.ring)}: need "
                              "0 < inner <= 1 < ring[0] < ring[1] (scales of the mask)")
        if int(self.candidates) < 1:
            raise ConfigError(f"planner.candidates={self.candidates}: must be >= 1")
        if not self.px_size > 0:
            raise ConfigError(f"planner.px_size={self.px_size}: must be > 0 (m per pixel)")
        if self.subgoal_pos <= 0 or self.subgoal_rot_deg <= 0:
            raise ConfigError("planner.subgoal_pos and subgoal_rot_deg must be > 0")


def save_net(net: PushNet, path: str | Path, **meta: Any) -> Path:
    """The plain-torch export: weights, the memory and coords flags and `meta` (how it was
    made)."""
    path = Path(path)
    torch.save({"state_dict": net.state_dict(), "memory": net.memory, "coords": net.coords,
                "com": net.com is not None, "meta": meta}, path)
    return path


def load_net(path: str | Path | None = None) -> PushNet:
    """The net of a plain-torch export (save_net; None: the committed one) or of a
    checkpoint the Push-Net authors released (`pushaff.planning.pushnet.released`); another kind of
    file, or weights of another layout, an InputFileError naming it."""
    from pushaff.perception.nets import checkpoint_kind, first_sentence

    path = Path(path) if path else DEFAULT_CHECKPOINT
    hint = "train one: python -m training model=pushnet data=<pushnet dataset>"
    if not path.is_file():
        raise InputFileError(f"pushnet: no checkpoint {path} ({hint})")
    try:
        d = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # the released legacy format needs its own restricted reader
        d = released.read(path)
    if released.is_released(d):
        return released.load_released(path, d)
    if not isinstance(d, dict) or "state_dict" not in d or "memory" not in d:
        raise InputFileError(f"pushnet: {path} is not a Push-Net checkpoint "
                             f"({checkpoint_kind(d)}; expected the state_dict and memory flag "
                             f"that training model=pushnet exports, or a released .pth.tar); "
                             f"{hint}")
    try:
        net = PushNet(memory=bool(d["memory"]), coords=bool(d.get("coords", False)),
                      com=bool(d.get("com", True)))
        net.load_state_dict(d["state_dict"])
    except (TypeError, RuntimeError, KeyError) as e:
        raise InputFileError(f"pushnet: {path}: its weights do not fit Push-Net "
                             f"({first_sentence(e)})") from e
    return net.eval()


def subgoal(delta_xy: npt.ArrayLike, dtheta: npt.ArrayLike, step_pos: float, step_rot: float
            ) -> tuple[np.ndarray, float]:
    """The sub-goal (dxy, dtheta): at most `step_pos` m and `step_rot` rad toward the goal."""
    d = np.asarray(delta_xy, float)
    n = float(np.linalg.norm(d))
    if n > step_pos:
        d = d * (step_pos / n)
    return d, float(np.clip(dtheta, -step_rot, step_rot))


def _tensor(mask: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(np.asarray(mask, np.float32))[None, None]


class PushNetPlanner:
    """plan(state, goal) -> Plan, as the contact-reasoning planner (pushaff.planning.planner)."""

    def __init__(self, shape: Shape, net: PushNet, cfg: PushNetConfig,
                 rng: np.random.Generator) -> None:
        self.shape, self.net, self.cfg, self.rng = shape, net.eval(), cfg, rng
        self.memory = net.zero_state() if net.memory else None

    def costs(self, mask: np.ndarray, goal_mask: np.ndarray, starts: np.ndarray,
              ends: np.ndarray) -> np.ndarray:
        """e_w + e_x + e_y of each candidate (pixels), from the current memory."""
        return self._costs(self._features(mask, goal_mask), starts, ends)

    def _features(self, mask: np.ndarray, goal_mask: np.ndarray) -> torch.Tensor:
        """(2, 128): the current and the goal image's features, shared by all candidates."""
        with torch.inference_mode():
            return self.net.features(torch.cat([_tensor(mask), _tensor(goal_mask)]))

    def _costs(self, f: torch.Tensor, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        a = torch.from_numpy(images.action_vector(starts, ends))
        return self.net.score(f[:1], f[1:], a, self.memory).sum(1).numpy()

    def current_mask(self, state: State) -> tuple[np.ndarray, np.ndarray]:
        """(the centred mask, its centre in world metres): the frame's own top-down mask
        where the estimator gives one (estimation=perceived), else the outline it knows
        rasterised at its pose."""
        view = getattr(state, "view", None)
        if view is not None:
            mask = images.mask_from_view(view, float(state.view_extent), self.cfg.px_size)
            if mask.any():
                return mask, np.asarray(state.view_centre, float)
        return images.mask_of(self.shape, np.asarray(state.pose, float), self.cfg.px_size)

    def plan(self, state: State, goal: np.ndarray) -> Plan:
        t0 = time.perf_counter()
        pose, goal = np.asarray(state.pose, float), np.asarray(goal, float)
        mask, c = self.current_mask(state)
        d, w = subgoal(images.centroid_world(self.shape, goal) - c, wrap(goal[2] - pose[2]),
                       self.cfg.subgoal_pos, np.radians(self.cfg.subgoal_rot_deg))
        res = self.cfg.px_size
        gmask = images.goal_image(mask, w, d, res)
        starts, ends = sample_pushes(mask, int(self.cfg.candidates), self.rng,
                                     inner=self.cfg.inner, ring=self.cfg.ring)
        f = self._features(mask, gmask)
        cost = self._costs(f, starts, ends)
        i = int(np.argmin(cost))
        if self.memory is not None:  # the executed push: one step from the saved memory
            a = torch.from_numpy(images.action_vector(starts[i:i + 1], ends[i:i + 1]))
            self.memory = self.net.step(f[:1], a, self.memory)
        s, e = images.px_to_world(starts[i], c, res), images.px_to_world(ends[i], c, res)
        u = e - s
        n = u / max(float(np.linalg.norm(u)), 1e-9)
        # the rig starts a push at contact - r n - clearance n: contact = start + r n
        contact = s + self.cfg.pusher_radius * n
        return Plan(contact, n, u, float(cost[i]), np.array([*d, w]),
                    images.px_to_world(ends, c, res), cost, (time.perf_counter() - t0) * 1e3)


def pushnet_planner(method: str, checkpoint: str | None, candidates: int, subgoal_pos: float,
                    subgoal_rot_deg: float, px_size: float | None, inner: float = 0.9,
                    ring: Any = (1.4, 2.0), *, planning: Any, contacts: int, shape: Shape,
                    rng: np.random.Generator) -> PushNetPlanner:
    """conf/planner/pushnet.yaml's planner (its keys; `planning`, `contacts`, `shape` and
    `rng` handed by the controller at build time: pushaff.agent.build.build_planner)."""
    check_planning(planning)
    cfg = PushNetConfig(checkpoint=checkpoint, candidates=int(candidates),
                        subgoal_pos=float(subgoal_pos), subgoal_rot_deg=float(subgoal_rot_deg),
                        pusher_radius=planning.pusher_radius,
                        px_size=float(px_size or images.RES), inner=float(inner),
                        ring=tuple(ring))
    return PushNetPlanner(shape, load_net(cfg.checkpoint), cfg, rng)
