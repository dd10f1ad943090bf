"""COM error after a few pushes, EKF vs MHE, open loop (the COM error after 5
pushes): for each test object, COMs drawn as com=random does (uniform, 4 mm inside),
the same random pushes (contact, angle +-0.5 rad, 3 cm) fed to both filters with the
pose observed with Gaussian noise; the true motion is the analytical model at a 1 mm
substep (the filters' is 5 mm), l the uniform-pressure value, mu 0.5.

    python -m evaluation.com_error [--coms 20] [--pushes 5] [--pos-std 0.002] [--seed 0]
"""

from __future__ import annotations

import argparse

import numpy as np
import pandas as pd
from omegaconf import OmegaConf
from tqdm import tqdm

from evaluation.run import random_com
from pushaff.core.geometry import rotate, to_world
from pushaff.core.paths import PROJECT_ROOT
from pushaff.dynamics.quasistatic import rollout
from pushaff.estimation.ekf import EKFConfig, PushEKF
from pushaff.estimation.mhe import MHEConfig, PushMHE
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.sets import load_object_set


def random_push(shape, pose, rng, radius=PUSHER_RADIUS, length=0.03):
    i = rng.integers(len(shape.points))
    n = rotate(shape.normals[i], pose[2])
    start = to_world(pose, shape.points[i]) - radius * n
    return start, length * rotate(n, rng.uniform(-0.5, 0.5))


def com_errors(shape, com, pushes, noise, seed):
    """|c_hat - c| (mm) of fixed_com, ekf and mhe after `pushes` pushes."""
    rng = np.random.default_rng(seed)
    pose = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    filters = {"ekf": PushEKF(shape, EKFConfig.from_conf(r_pos=noise[0], r_rot_deg=noise[1]),
                              pose),
               "mhe": PushMHE(shape, MHEConfig.from_conf(r_pos=noise[0], r_rot_deg=noise[1]),
                              pose)}
    l_true = shape.limit_surface_ratio(com)
    std = np.array([noise[0], noise[0], np.radians(noise[1])])
    for _ in range(pushes):
        start, u = random_push(shape, pose, rng)
        pose = rollout(shape, pose, com, l_true, 0.5, start, u, substep=0.001).poses[0, -1]
        z = pose + rng.normal(0, std)
        for f in filters.values():
            f.predict(start, u)
            f.update(z)
    out = {k: float(np.linalg.norm(f.x[3:5] - com)) * 1e3 for k, f in filters.items()}
    return {"fixed_com": float(np.linalg.norm(com)) * 1e3, **out}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--coms", type=int, default=20, help="random COMs per object")
    ap.add_argument("--pushes", type=int, default=5)
    ap.add_argument("--pos-std", type=float, default=0.002, help="m (rig=analytic's sensor)")
    ap.add_argument("--rot-std-deg", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    shapes = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)
    rows = []
    jobs = [(n, s, k) for n, s in shapes.items() for k in range(a.coms)]
    for name, shape, k in tqdm(jobs, desc="COMs"):
        seed = a.seed * 100_003 + k
        com = random_com(shape, 0.004, seed)
        errs = com_errors(shape, com, a.pushes, (a.pos_std, a.rot_std_deg), seed)
        rows += [dict(object=name, k=k, estimator=e, com_err_mm=v) for e, v in errs.items()]
    t = pd.DataFrame(rows)
    q = t.groupby("estimator").com_err_mm
    print(pd.DataFrame({"median": q.median(), "p90": q.quantile(0.9), "max": q.max(),
                        "n": q.size()}).round(1).to_string())


if __name__ == "__main__":
    main()
