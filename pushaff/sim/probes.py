"""Fidelity probes of a loaded `SimWorld` (tests, benchmarks): the simulated friction.

`sliding_friction_ratio` measures the friction force while a force at the COM slides the
object, `friction_torque_ratio` the friction torque while a torque spins it, each over
what the analytical model assumes (mu m g and mu m g l).
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from pushaff.sim.world import SimWorld


def sliding_friction_ratio(world: SimWorld, theta: float, direction: float,
                           n: int = 30) -> float:
    """Friction force / (mu m g) while a force of 2 mu m g at the COM slides the object
    (yaw `theta`) towards `direction`; from the acceleration after it is sliding."""
    prm, g, dt = world.params, world.cfg.gravity, world.cfg.time_step
    world.set_object_pose([0, 0, theta])
    f = 2 * prm.mu_surface * prm.mass * g * np.array([math.cos(direction),
                                                        math.sin(direction), 0])
    v = []
    for _ in range(n):
        com, _ = world.call(p.getBasePositionAndOrientation, world.obj)
        world.call(p.applyExternalForce, world.obj, -1, f.tolist(), com, p.WORLD_FRAME)
        world.step()
        v.append(world.object_velocity()[0][:2])
    acc = (v[-1] - v[9]) / (dt * (n - 10))
    return float(np.linalg.norm(f[:2] - prm.mass * acc) / (prm.mu_surface * prm.mass * g))


def friction_torque_ratio(world: SimWorld, theta: float, n: int = 30,
                          l: float | None = None) -> float:
    """Friction torque / (mu m g l) while a torque of 2 mu m g l spins the object from yaw
    `theta`; `l` defaults to shape.limit_surface_ratio(com) (uniform pressure; pass
    world.limit_surface_ratio() for the feet's own value)."""
    prm, g, dt = world.params, world.cfg.gravity, world.cfg.time_step
    l = world.shape.limit_surface_ratio(prm.com) if l is None else float(l)
    izz = world.call(p.getDynamicsInfo, world.obj, -1)[2][2]
    world.set_object_pose([0, 0, theta])
    tau = 2 * prm.mu_surface * prm.mass * g * l
    w = []
    for _ in range(n):
        world.call(p.applyExternalTorque, world.obj, -1, [0, 0, tau], p.WORLD_FRAME)
        world.step()
        w.append(world.object_velocity()[1][2])
    alpha = (w[-1] - w[9]) / (dt * (n - 10))
    return float((tau - izz * alpha) / (prm.mu_surface * prm.mass * g * l))
