"""Rig backends behind one interface (`pushaff.rig.base.Rig`)."""

from pushaff.rig.base import (
    ObjectParams,
    Observation,
    Placement,
    PoseSensor,
    PushResult,
    Rig,
    Truth,
)


def make_rig(cfg) -> Rig:
    """Build the rig named by the `rig` config group (`name` plus backend kwargs; the
    hardware rigs read their nested groups themselves)."""
    kwargs = {k: v for k, v in dict(cfg).items() if k != "name"}
    if cfg.name == "analytic":
        from pushaff.rig.analytic import AnalyticRig

        return AnalyticRig(**kwargs)
    if cfg.name in ("sim", "sim_real", "sim_real_v1"):
        from pushaff.rig.sim_rig import SimRig

        return SimRig(**kwargs)
    if cfg.name in ("hardware", "hardware_sim"):
        from pushaff.rig.hardware import make_hardware_rig

        return make_hardware_rig(cfg)
    raise ValueError(
        f"rig '{cfg.name}' unknown; one of analytic, sim, sim_real, sim_real_v1, hardware, "
        "hardware_sim")


__all__ = ["ObjectParams", "Observation", "Placement", "PoseSensor", "PushResult", "Rig",
           "Truth", "make_rig"]
