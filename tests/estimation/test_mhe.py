"""The moving-horizon estimator (pushaff.estimation.mhe): recovers off-centre COMs where the EKF
lags, gates outlier frames, keeps the COM inside the outline."""

import numpy as np
import pandas as pd
import pytest

from pushaff.core.errors import ConfigError
from pushaff.dynamics.quasistatic import rollout
from pushaff.estimation.ekf import EKFConfig, PushEKF
from pushaff.estimation.mhe import MHEConfig, PushMHE

NOISE = (0.002, 0.002, np.radians(1.0))


def edge_com(shape, seed, depth=0.006):
    """A COM `depth` inside the outline: an extreme one (the EKF's divergent cases)."""
    pts = shape.interior_samples(300, seed=seed)
    return pts[np.argmin(np.abs(shape.signed_distance(pts) + depth))]


def run_pushes(push_at, shape, filters, com, n=5, seed=0, outlier_at=None, com_l=None):
    """Push the true object (the substep rollout, finer than the filters') n times at
    random contacts and feed every filter the noisy observed pose."""
    rng = np.random.default_rng(seed)
    pose = np.array([0.0, 0.0, 0.3])
    l_true = com_l or shape.limit_surface_ratio(com)
    for k in range(n):
        start, u = push_at(shape, pose, rng.integers(len(shape.points)),
                           angle=rng.uniform(-0.5, 0.5))
        pose = rollout(shape, pose, com, l_true, 0.5, start, u, substep=0.001).poses[0, -1]
        z = pose + rng.normal(0, NOISE)
        if k == outlier_at:
            z = z + [0.03, -0.02, 0.4]  # a mis-read frame: 3.6 cm, 23 degrees off
        for f in filters:
            f.predict(start, u)
            f.update(z)
    return pose


def test_recovers_extreme_com_where_the_ekf_lags(test_shapes, push_at):
    errs = {"ekf": [], "mhe": []}
    for name in ("tri1", "butter", "hex"):
        shape = test_shapes[name]
        for seed in range(2):
            com = edge_com(shape, seed)
            ekf = PushEKF(shape, EKFConfig.from_conf(), [0.0, 0.0, 0.3])
            mhe = PushMHE(shape, MHEConfig.from_conf(), [0.0, 0.0, 0.3])
            run_pushes(push_at, shape, [ekf, mhe], com, seed=seed)
            errs["ekf"].append(np.linalg.norm(ekf.x[3:5] - com))
            errs["mhe"].append(np.linalg.norm(mhe.x[3:5] - com))
    ekf, mhe = np.median(errs["ekf"]), np.median(errs["mhe"])
    assert mhe < 0.012, errs  # after 5 pushes, COMs 24-73 mm from the origin
    assert mhe < 0.6 * ekf, errs


def test_gating_rejects_an_injected_outlier(test_shapes, push_at):
    shape = test_shapes["tri1"]
    errs = []
    for seed in range(4):
        com = edge_com(shape, seed)
        gated = PushMHE(shape, MHEConfig.from_conf(), [0.0, 0.0, 0.3])
        ungated = PushMHE(shape, MHEConfig.from_conf(gate=1e9), [0.0, 0.0, 0.3])
        run_pushes(push_at, shape, [gated, ungated], com, n=6, seed=seed, outlier_at=2)
        # the bad frame ends push 2 and starts push 3: both out of the fit
        out = set(np.flatnonzero(~gated.inliers))
        assert {2, 3} <= out and len(out) <= 3, out
        assert ungated.inliers.all() and gated.rejected_frames >= 1
        errs.append([np.linalg.norm(f.x[3:5] - com) for f in (gated, ungated)])
    gated_err, ungated_err = np.median(errs, axis=0)
    assert gated_err < 0.7 * ungated_err, errs


def test_com_kept_inside_the_outline(square, push_at):
    # motions that a COM outside the square would cause: the estimate stays inside
    mhe = PushMHE(square, MHEConfig.from_conf(), [0.0, 0.0, 0.3])
    run_pushes(push_at, square, [mhe], np.array([0.07, 0.0]), n=4, com_l=0.04)
    assert square.signed_distance(mhe.x[3:5]) <= -0.002 + 1e-9
    assert 0.005 <= mhe.x[5] <= 0.1 and 0.05 <= mhe.x[6] <= 1.5


def test_pose_tracks_the_observations(test_shapes, push_at):
    shape = test_shapes["hex"]
    mhe = PushMHE(shape, MHEConfig.from_conf(), [0.0, 0.0, 0.3])
    pose = run_pushes(push_at, shape, [mhe], edge_com(shape, 0), n=6, seed=2)
    assert np.linalg.norm(mhe.x[:2] - pose[:2]) < 0.004
    assert mhe.P.shape == (7, 7) and np.all(np.linalg.eigvalsh(mhe.P) >= -1e-12)


@pytest.mark.parametrize("bad", [{"window": 0}, {"gate": -1.0}, {"l_range": (0.1, 0.01)},
                                 {"l0": 0.0}])
def test_bad_config_refused(bad):
    with pytest.raises(ConfigError):
        MHEConfig.from_conf(**bad)


def test_mhe_in_the_loop(tmp_path, cfg_for):
    from evaluation.run import evaluate

    over = ["trials=3", "only=[tri1]", "task=mixed", "contacts=3", "com=random"]
    evaluate(cfg_for(tmp_path, [*over, "estimation=mhe"], "mhe"))
    t = pd.read_csv(tmp_path / "mhe/trials.csv")
    assert (t.estimation == "mhe").all() and t.success.all()
    assert (t.com_err_mm < np.hypot(t.com_x, t.com_y) * 1e3).all()  # moved towards the truth
    assert (t.com_err5_mm.notna() == (t.steps >= 5)).all()  # after push 5, where there was one
