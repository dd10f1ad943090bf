"""One datagen sample in the pybullet world: the object built with its first workable COM,
one render, and each drawn contact pushed in the 5 representative directions (5 cm, the
1 cm outcome read on the way), started as the sim rig starts pushes; motions in the object
frame at the push start."""

from __future__ import annotations

import time

import numpy as np

from pushaff.core.geometry import pose_between, rotate, to_world
from pushaff.dynamics.affordance import N_PUSHES, representative_pushes
from pushaff.dynamics.push_path import approach_start, back_off
from pushaff.objects.params import ObjectParams
from pushaff.objects.shape import Shape, rasterise
from pushaff.sim import SimWorld

N_DIRS = N_PUSHES // 2
RETRY_BACKOFF = (0.0, 0.001, 0.002, 0.003, -0.001, -0.0015)  # m, added to the clearance


def push_starts(shape: Shape, point, normal, u, radius, clearance, min_gap):
    """Sim-rig starts (object frame) of pushes (..., 2) into the surface, placed as every
    rig places them (pushaff.dynamics.push_path): (start, move, distance behind the contact)."""
    d = u / np.linalg.norm(u, axis=-1, keepdims=True)
    start, move = approach_start(point, normal, d, radius, clearance), u + clearance * d
    start, move, back = back_off(
        start, move, d, lambda s: shape.signed_distance(s) - radius >= min_gap)
    return start, move, clearance + back


def build_object(world: SimWorld, draw: dict, stats: dict) -> np.ndarray:
    """Load the sample's object with its first COM the world accepts; returns that COM."""
    shape = draw["shape"]
    for t, com in enumerate(draw["coms"]):
        params = ObjectParams(com=com, mass=draw["mass"], mu_surface=draw["mu_surface"],
                              mu_pusher=draw["mu_pusher"])
        try:  # a safeguard: SimWorld refuses an object whose frame comes out wrong
            world.load_object(shape, params)
            return com
        except RuntimeError as e:
            if t == len(draw["coms"]) - 1:
                raise RuntimeError(f"datagen: cannot build '{shape.name}' for any of "
                                   f"{len(draw['coms'])} COMs: {e}") from e
            stats["com_redraws"] = stats.get("com_redraws", 0) + 1
    raise ValueError(f"datagen: sample of '{shape.name}' has no COM draws")


def simulate_sample(world: SimWorld, cfg, draw: dict, stats: dict) -> dict:
    shape, pose = draw["shape"], draw["pose"]
    draw["com"] = build_object(world, draw, stats)
    l_sim = world.limit_surface_ratio()  # of the feet as simulated (L_METHOD)
    world.set_object_pose(pose)
    img = world.render()
    pts, nrm = shape.points[draw["contacts"]], shape.normals[draw["contacts"]]
    pushes = representative_pushes(nrm)  # (K, 10, 2)
    long = pushes[:, 1::2]  # (K, 5, 2) the 5 cm pushes
    sc = world.cfg
    start, move, back = push_starts(shape, pts[:, None], nrm[:, None], long, sc.pusher_radius,
                                    sc.clearance, cfg.contacts.min_gap)
    k = len(pts)
    motion = np.zeros((k, N_PUSHES, 3))
    lost = np.zeros((k, N_PUSHES), bool)
    short = float(np.linalg.norm(pushes[0, 0]))
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(k):
        for j in range(N_DIRS):
            d = long[i, j] / np.linalg.norm(long[i, j])
            # the collision hull is off the outline by up to ~0.5 mm (simplified, shrunk
            # pieces): if pybullet finds the start inside it, back off along the push line,
            # then try closer starts
            for extra in RETRY_BACKOFF:
                world.set_object_pose(pose)
                p0 = world.object_pose()
                d1 = float(back[i, j] + extra) + short
                s0 = to_world(pose, start[i, j] - extra * d)
                try:
                    res = world.push(s0, rotate(move[i, j] + extra * d, pose[2]),
                                     record_at=(d1,), stop_on_lost=cfg.contacts.stop_on_lost)
                    break
                except ValueError as e:  # starts inside the hull
                    if extra == RETRY_BACKOFF[-1]:
                        raise ValueError(f"datagen: no pusher start outside '{shape.name}' "
                                         f"for contact {pts[i]}, push {long[i, j]}: {e}"
                                         ) from e
            stats["retries"] = stats.get("retries", 0) + int(extra != 0)
            motion[i, 2 * j] = pose_between(p0, res.poses_at[0])
            motion[i, 2 * j + 1] = pose_between(p0, res.pose)
            lost[i, 2 * j + 1] = res.contact_lost
            if not res.touched:
                lost[i, 2 * j] = True
            elif res.stopped_early:  # stopped lost_distance after the last contact
                travel = float(np.dot(res.path[-1] - s0, rotate(d, pose[2]))
                               ) if len(res.path) else 0.0
                lost[i, 2 * j] = travel < d1
    stats["push_s"] += time.perf_counter() - t0
    stats["push_cpu_s"] = stats.get("push_cpu_s", 0.0) + time.process_time() - c0
    stats["pushes"] += k * N_DIRS
    world.set_object_pose(pose)
    return dict(
        pose=pose, com=draw["com"], mass=draw["mass"], mu_surface=draw["mu_surface"],
        mu_pusher=draw["mu_pusher"], l=l_sim,
        camera_T_world=img["camera_T_world"], rgb=img["rgb"], depth=img["depth"],
        mask=img["mask"], K=img["K"],
        topdown=rasterise(shape, size=cfg.topdown.size, extent=cfg.topdown.extent,
                          theta=pose[2]),
        point=pts, normal=nrm, push=pushes, motion=motion, lost=lost)


def image_sample(world: SimWorld, cfg, draw: dict, stats: dict) -> dict:
    """An images-only sample (contacts.n=0): the scene and its one render, no pushes;
    contact arrays with a 0-size contact axis. Same object build (COM redraws) as
    `simulate_sample`, so its images equal those of a sample with pushes."""
    shape, pose = draw["shape"], draw["pose"]
    com = build_object(world, draw, stats)
    world.set_object_pose(pose)
    img = world.render()
    return dict(
        pose=pose, com=com, mass=draw["mass"], mu_surface=draw["mu_surface"],
        mu_pusher=draw["mu_pusher"], l=world.limit_surface_ratio(),
        camera_T_world=img["camera_T_world"], rgb=img["rgb"], depth=img["depth"],
        mask=img["mask"], K=img["K"],
        topdown=rasterise(shape, size=cfg.topdown.size, extent=cfg.topdown.extent,
                          theta=pose[2]),
        point=np.zeros((0, 2)), normal=np.zeros((0, 2)), push=np.zeros((0, N_PUSHES, 2)),
        motion=np.zeros((0, N_PUSHES, 3)), lost=np.zeros((0, N_PUSHES), bool))


def main_sample(world: SimWorld, cfg, draw: dict, index: int, stats: dict) -> dict:
    world.seed_render(int(cfg.seed), index)  # sensor noise: per sample
    sample = simulate_sample if int(cfg.contacts.n) > 0 else image_sample
    return sample(world, cfg, draw, stats)
