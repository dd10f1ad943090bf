"""The random draws of one datagen sample (everything but the simulation): object, pose,
COMs, mass, frictions and the contacts where the pusher fits. Sample `i` draws from its
own `SeedSequence([seed, i])`, so shards and resumed runs draw it identically."""

from __future__ import annotations

import math

import numpy as np

from datagen.settings import split_of
from pushaff.dynamics.affordance import pusher_fits, representative_pushes
from pushaff.dynamics.push_path import approach_start
from pushaff.objects.shape import Shape
from pushaff.sim import SimConfig

COM_TRIES = 8


def sample_rng(seed: int, index: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def draw_params(cfg, index: int, shapes: dict, train: list, test: list,
                world: SimConfig) -> dict:
    """The random draws of sample `index` (everything but the simulation) in `world`."""
    rng = sample_rng(cfg.seed, index)
    names = test if split_of(cfg, index) == 2 else train
    name = names[int(rng.integers(len(names)))]
    shape = shapes[name]
    s = cfg.sample
    xy = np.asarray(world.camera_target, float) + rng.uniform(-s.pose_xy, s.pose_xy, 2)
    pose = np.array([xy[0], xy[1], rng.uniform(-math.pi, math.pi)])
    # COM uniform inside the outline shrunk by com_margin; spare draws (own stream) in
    # case the world cannot build the object for one (simulate_sample)
    com_rng = np.random.default_rng(np.random.SeedSequence([int(cfg.seed), int(index), 1]))
    coms = []
    while len(coms) < COM_TRIES:
        c = com_rng.uniform(shape.outline.min(0), shape.outline.max(0))
        if shape.signed_distance(c) < -s.com_margin:
            coms.append(c)
    mass, mu_s, mu_p = (float(rng.uniform(*s[k])) for k in ("mass", "mu_surface", "mu_pusher"))
    fits = np.flatnonzero(feasible_contacts(shape, float(world.pusher_radius),
                                            float(world.clearance),
                                            float(cfg.contacts.min_gap)))
    if len(fits) == 0:
        raise ValueError(f"datagen: the pusher fits nowhere on '{name}'")
    k = int(cfg.contacts.n)
    pick = rng.choice(fits, size=k, replace=len(fits) < k)
    return dict(name=name, shape=shape, pose=pose, coms=coms, mass=mass, mu_surface=mu_s,
                mu_pusher=mu_p, contacts=pick)


_FEASIBLE: dict = {}


def feasible_contacts(shape: Shape, radius: float, clearance: float, min_gap: float):
    """Outline samples where the pusher fits (`pusher_fits`) and each of the 5
    representative directions can start `min_gap` clear of the outline (false next to
    inner corners, where a slanted push would have to come through the other face)."""
    key = (shape.name, shape.outline.tobytes(), radius, clearance, min_gap)
    if key not in _FEASIBLE:
        pts, nrm = shape.points, shape.normals
        u = representative_pushes(nrm)[:, 1::2]
        d = u / np.linalg.norm(u, axis=-1, keepdims=True)
        start = approach_start(pts[:, None], nrm[:, None], d, radius, clearance)
        ok = np.all(shape.signed_distance(start) - radius >= min_gap, axis=1)
        _FEASIBLE[key] = ok & pusher_fits(shape, radius, clearance)
    return _FEASIBLE[key]
