"""Build the controller's parts from the config groups they are named by (conf/planner,
conf/estimation, conf/perception; docs/reference/design.md §7)."""

from __future__ import annotations

import importlib

from pushaff.agent.controller import Controller, Region
from pushaff.agent.progress import ProgressConfig
from pushaff.core.errors import ConfigError
from pushaff.estimation.ekf import EKFConfig
from pushaff.estimation.estimators import GroundTruth, PerceivedEKF, PoseSensorEKF, Tracker
from pushaff.objects.shape import Shape
from pushaff.planning.planner import PLANNERS, Planner, PlannerConfig, register_planner
from pushaff.rig.base import Rig

ESTIMATORS = ("ground_truth", "ekf", "fixed_com", "tracker", "mhe", "perceived")


def build_affordance(planner_cfg, shape: Shape, radius: float):
    """`affordance: analytic | learned` (default by method: lrn* learned, else analytic)."""
    kind = planner_cfg.get("affordance") or (
        "learned" if str(planner_cfg.method).startswith("lrn") else "analytic")
    if kind == "learned":
        from pushaff.planning.learned import LearnedAffordance

        return LearnedAffordance(shape, planner_cfg.get("checkpoint"), pusher_radius=radius)
    if kind != "analytic":
        raise ConfigError(f"planner.affordance '{kind}' unknown; one of analytic, learned")
    from pushaff.dynamics.affordance import AnalyticalAffordance

    return AnalyticalAffordance(shape, radius)


@register_planner("contact_reasoning")
def contact_reasoning(planner_cfg, pcfg: PlannerConfig, shape: Shape, rng) -> Planner:
    """The paper's planner: a contact proposal and a push optimiser on affordances."""
    return Planner(pcfg, shape, build_affordance(planner_cfg, shape, pcfg.pusher_radius), rng)


def planner_config(cfg) -> PlannerConfig:
    """PlannerConfig from the `planner` group, `contacts` and `planning`."""
    p = cfg.planner
    return PlannerConfig(method=p.method, contacts=int(cfg.contacts),
                         proposal=p.get("proposal"), optimiser=p.get("optimiser"),
                         **dict(cfg.planning))


# planner kinds registered on import of their module (kept out of the import of this one:
# torch)
LAZY_PLANNERS = {"pushnet": "pushaff.planning.pushnet.planner", "policy": "pushaff.envs.harness"}


def build_planner(cfg, shape: Shape, rng):
    kind = cfg.planner.get("kind", "contact_reasoning")
    if kind not in PLANNERS and kind in LAZY_PLANNERS:
        importlib.import_module(LAZY_PLANNERS[kind])
    if kind not in PLANNERS:
        raise ConfigError(f"planner.kind '{kind}' unknown; registered: {sorted(PLANNERS)}")
    # another kind gets the shared `planning` keys (pusher radius, ...) only
    pcfg = (planner_config(cfg) if kind == "contact_reasoning"
            else PlannerConfig(**dict(cfg.planning)))
    return PLANNERS[kind](cfg.planner, pcfg, shape, rng)


def ekf_config(est_cfg) -> EKFConfig:
    return EKFConfig(**dict(est_cfg.ekf))


def build_estimator(est_cfg, shape: Shape | None, radius: float, perception=None,
                    truth=None, hide_truth: bool = False):
    """ground_truth: the oracle, handed `truth` (the rig's accessor); tracker: the rig's
    pose sensor with the known object and the model's l and mu; ekf / fixed_com: the EKF
    on perceived poses with perception, else on the rig's pose sensor; mhe: as ekf with
    the moving-horizon fit in place of the EKF; perceived: perception's pose of each frame,
    no filter."""
    name = est_cfg.name
    if name not in ESTIMATORS:
        raise ConfigError(f"estimation '{name}' unknown; one of {ESTIMATORS}")
    if name == "ground_truth":
        if perception is not None:
            raise ConfigError("perception in the loop needs estimation=ekf or fixed_com (the "
                             "ground-truth estimator ignores what perception sees)")
        if hide_truth or truth is None:
            raise ConfigError("estimation=ground_truth reads the rig's true state, which "
                             "rig.hide_truth=true withholds: use estimation=ekf")
        return GroundTruth(shape, truth)
    if name == "tracker":
        if perception is not None:
            raise ConfigError("estimation=tracker reads the rig's pose sensor (an external "
                              "tracker), not perception: use perception=none")
        return Tracker(shape, float(est_cfg.mu))
    if name == "perceived":  # perception's pose of each frame, no filter
        if perception is None:
            raise ConfigError("estimation=perceived is perception's pose of each frame: it "
                              "needs perception in the loop (a camera rig, rig=sim, with "
                              "perception=auto|cnn|oracle)")
        from pushaff.estimation.perceived import PerceivedPose

        return PerceivedPose(perception, float(est_cfg.mu))
    if name == "mhe":  # moving-horizon fit of c, l, mu (pushaff.estimation.mhe)
        from pushaff.estimation.mhe import MHEConfig
        from pushaff.estimation.mhe_estimators import PerceivedMHE, PoseSensorMHE

        mhe = MHEConfig(**dict(est_cfg.mhe))
        if perception is not None:
            return PerceivedMHE(perception, mhe, radius)
        return PoseSensorMHE(shape, mhe, radius)
    if perception is not None:
        return PerceivedEKF(perception, ekf_config(est_cfg), radius)
    return PoseSensorEKF(shape, ekf_config(est_cfg), radius)


def build_controller(cfg, shape: Shape | None, rng, perception=None, truth=None,
                     hide_truth: bool = False) -> Controller:
    """The controller of an eval config: estimator, planner (built on the shape the
    estimator knows) and the goal region."""
    est = build_estimator(cfg.estimation, shape, float(cfg.planning.pusher_radius),
                          perception, truth, hide_truth)

    def planner(shp, rng=rng):
        return build_planner(cfg, shp, rng)

    return Controller(est, planner, Region(float(cfg.goal.pos), float(cfg.goal.rot_deg)),
                      stop_sd=float(cfg.get("stop_sd", 0.0)),
                      progress=ProgressConfig(**dict(cfg.get("stall") or {})))


def make_rig(cfg) -> Rig:
    """The rig its config group's `_target_` names, built from its keys (conf/rig/*.yaml;
    a sim rig's `world` node is its SimConfig)."""
    from pushaff.core.config import instantiate

    if "_target_" not in cfg:
        raise ConfigError("rig: a rig config names its class or builder in _target_ "
                          "(conf/rig/*.yaml)")
    return instantiate(cfg)
