"""Real-rig devices behind two small interfaces (docs/guide/hardware.md): a `Camera` (RGB-D
frames) and an `Arm` (straight-line pushes), plus safety limits and the pybullet-backed
devices that run the hardware path in CI. Vendor SDKs are imported only when chosen."""

from pushaff.hardware.devices import (
    Arm,
    Camera,
    ConsolePrompt,
    DeviceError,
    Frame,
    Move,
    Operator,
    SafetyError,
    Tracker,
)
from pushaff.hardware.safety import DryRunArm, SafetyLimits

__all__ = ["Arm", "Camera", "ConsolePrompt", "DeviceError", "DryRunArm", "Frame", "Move",
           "Operator", "SafetyError", "SafetyLimits", "Tracker"]
