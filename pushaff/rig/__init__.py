"""Rig backends behind one interface (`pushaff.rig.base.Rig`)."""

from pushaff.rig.base import (
    Observation,
    Placement,
    PoseSensor,
    PushResult,
    Rig,
    Truth,
)

__all__ = ["Observation", "Placement", "PoseSensor", "PushResult", "Rig",
           "Truth"]
