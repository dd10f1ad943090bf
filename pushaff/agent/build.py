"""Build the controller's parts from the config groups they are named by (conf/planner,
conf/estimation, conf/perception; docs/design.md §7).

Each estimation and planner option's `_target_` names its builder here (or, for a planner
of another kind, beside it): the option's keys are its arguments, and `build_estimator` /
`build_planner` hand it what only the controller knows at build time (the shape, the
perception in the loop, the rig's truth accessor, the `planning` keys, the rng)."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from omegaconf import DictConfig, OmegaConf

from pushaff.agent.controller import Controller, Region
from pushaff.agent.progress import ProgressConfig
from pushaff.core.config import build
from pushaff.core.errors import ConfigError
from pushaff.estimation.ekf import EKFConfig
from pushaff.estimation.estimators import (
    Estimator,
    GroundTruth,
    PerceivedEKF,
    PoseSensorEKF,
    Tracker,
)
from pushaff.estimation.mhe import MHEConfig
from pushaff.objects.shape import Shape
from pushaff.planning.planner import ContactPlanner, Planner, PlannerConfig
from pushaff.rig.base import Rig

# ---- estimators: conf/estimation/<name>.yaml's `_target_`s ------------------------------


def ground_truth_estimator(name: str, *, shape: Shape, radius: float, perception: Any = None,
                           truth: Callable[[], Any] | None = None,
                           hide_truth: bool = False) -> GroundTruth:
    """The oracle, handed `truth` (the rig's accessor); refused with perception in the loop
    or where the rig hides its truth."""
    if perception is not None:
        raise ConfigError("perception in the loop needs estimation=ekf or fixed_com (the "
                          "ground-truth estimator ignores what perception sees)")
    if hide_truth or truth is None:
        raise ConfigError("estimation=ground_truth reads the rig's true state, which "
                          "rig.hide_truth=true withholds: use estimation=ekf")
    return GroundTruth(shape, truth)


def tracker_estimator(name: str, mu: float, *, shape: Shape, radius: float,
                      perception: Any = None, truth: Callable[[], Any] | None = None,
                      hide_truth: bool = False) -> Tracker:
    """The rig's pose sensor with the known object and the model's l and `mu`."""
    if perception is not None:
        raise ConfigError("estimation=tracker reads the rig's pose sensor (an external "
                          "tracker), not perception: use perception=none")
    return Tracker(shape, float(mu))


def perceived_estimator(name: str, mu: float, *, shape: Shape, radius: float,
                        perception: Any = None, truth: Callable[[], Any] | None = None,
                        hide_truth: bool = False) -> Estimator:
    """Perception's pose of each frame, no filter (needs perception in the loop)."""
    if perception is None:
        raise ConfigError("estimation=perceived is perception's pose of each frame: it "
                          "needs perception in the loop (a camera rig, rig=sim, with "
                          "perception=auto|cnn|oracle)")
    from pushaff.estimation.perceived import PerceivedPose

    return PerceivedPose(perception, float(mu))


def ekf_estimator(name: str, ekf: EKFConfig, *, shape: Shape, radius: float,
                  perception: Any = None, truth: Callable[[], Any] | None = None,
                  hide_truth: bool = False) -> Estimator:
    """The EKF (ekf, fixed_com) on perceived poses with perception, else on the rig's pose
    sensor."""
    if perception is not None:
        return PerceivedEKF(perception, ekf, radius)
    return PoseSensorEKF(shape, ekf, radius)


def mhe_estimator(name: str, mhe: MHEConfig, *, shape: Shape, radius: float,
                  perception: Any = None, truth: Callable[[], Any] | None = None,
                  hide_truth: bool = False) -> Estimator:
    """As ekf, the moving-horizon fit of c, l, mu (pushaff.estimation.mhe) in place of the
    EKF."""
    from pushaff.estimation.mhe_estimators import PerceivedMHE, PoseSensorMHE

    if perception is not None:
        return PerceivedMHE(perception, mhe, radius)
    return PoseSensorMHE(shape, mhe, radius)


def _target_of(node: DictConfig, group: str) -> None:
    if not isinstance(node, DictConfig) or "_target_" not in node:
        raise ConfigError(f"{group}: no _target_ (the builder of its object, as in "
                          f"conf/{'eval.yaml' if group == 'stall' else group})")


def build_estimator(est_cfg: DictConfig, shape: Shape | None, radius: float,
                    perception: Any = None, truth: Callable[[], Any] | None = None,
                    hide_truth: bool = False) -> Estimator:
    """The estimator of the `estimation` group (its `_target_`, handed the shape, the
    pusher radius, perception, the rig's truth accessor and whether the rig hides it)."""
    _target_of(est_cfg, "estimation")
    return build(est_cfg, shape=shape, radius=radius, perception=perception, truth=truth,
                 hide_truth=hide_truth)


# ---- planners: conf/planner/<name>.yaml's `_target_`s -----------------------------------


def build_affordance(kind: str, checkpoint: str | None, shape: Shape, radius: float,
                     runtime: str = "torch") -> Any:
    """`planner.affordance`: analytic | learned (`checkpoint`: its weights; None: the
    committed ones; `runtime`: what runs its net, torch | onnxruntime)."""
    if kind == "learned":
        from pushaff.planning.learned import LearnedAffordance

        return LearnedAffordance(shape, checkpoint, pusher_radius=radius, runtime=runtime)
    if kind != "analytic":
        raise ConfigError(f"planner.affordance '{kind}' unknown; one of analytic, learned")
    from pushaff.dynamics.affordance import AnalyticalAffordance

    return AnalyticalAffordance(shape, radius)


def planner_config(method: str, proposal: str, optimiser: str, contacts: int,
                   planning: Any) -> PlannerConfig:
    """PlannerConfig of a planner option's method, `contacts` and the `planning` keys."""
    return PlannerConfig(method=method, contacts=int(contacts), proposal=proposal,
                         optimiser=optimiser, **dict(planning))


def contact_reasoning_planner(method: str, proposal: str, optimiser: str, affordance: str,
                              checkpoint: str | None = None, runtime: str = "torch", *,
                              planning: Any, contacts: int, shape: Shape,
                              rng: np.random.Generator) -> ContactPlanner:
    """The paper's planner: a contact proposal and a push optimiser on affordances."""
    pcfg = planner_config(method, proposal, optimiser, contacts, planning)
    return ContactPlanner(pcfg, shape, build_affordance(affordance, checkpoint, shape,
                                                        pcfg.pusher_radius, runtime), rng)


def build_planner(cfg: DictConfig, shape: Shape, rng: np.random.Generator) -> Planner:
    """The planner of an eval config's `planner` group (its `_target_`, handed the
    `planning` keys, `contacts`, the shape and the rng)."""
    _target_of(cfg.planner, "planner")
    return build(cfg.planner, planning=OmegaConf.create(
        OmegaConf.to_container(cfg.planning, resolve=True)), contacts=int(cfg.contacts),
        shape=shape, rng=rng)


def progress_config(cfg: DictConfig) -> ProgressConfig:
    """The controller's no-progress rules: the `stall` node (conf/eval.yaml's, where their
    defaults are written)."""
    stall = cfg.get("stall")
    if stall is None:
        return ProgressConfig.from_conf()
    _target_of(stall, "stall")
    return build(stall)


def build_controller(cfg: DictConfig, shape: Shape | None, rng: np.random.Generator,
                     perception: Any = None, truth: Callable[[], Any] | None = None,
                     hide_truth: bool = False) -> Controller:
    """The controller of an eval config: estimator, planner (built on the shape the
    estimator knows) and the goal region."""
    est = build_estimator(cfg.estimation, shape, float(cfg.planning.pusher_radius),
                          perception, truth, hide_truth)

    def planner(shp: Shape, rng: np.random.Generator = rng) -> Planner:
        return build_planner(cfg, shp, rng)

    return Controller(est, planner, Region(float(cfg.goal.pos), float(cfg.goal.rot_deg)),
                      stop_sd=float(cfg.get("stop_sd", 0.0)), progress=progress_config(cfg))


def make_rig(cfg) -> Rig:
    """The rig its config group's `_target_` names, built from its keys (conf/rig/*.yaml;
    a sim rig's `world` node is its SimConfig)."""
    from pushaff.core.config import instantiate

    if "_target_" not in cfg:
        raise ConfigError("rig: a rig config names its class or builder in _target_ "
                          "(conf/rig/*.yaml)")
    return instantiate(cfg)
