"""An object's physical properties (centre of mass, mass and friction) and the pusher's
that touches it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# m: the pusher tip's radius, the MIT Push Dataset's (conf: conf/pusher.yaml)
PUSHER_RADIUS = 0.0047


@dataclass
class ObjectParams:
    """Physical properties of the object on the rig (SI units)."""

    com: np.ndarray  # (2,) centre of mass in the object (outline) frame, metres
    mass: float = 0.5  # kg
    mu_surface: float = 0.3  # object-table friction coefficient
    mu_pusher: float = 0.5  # pusher-object friction coefficient
