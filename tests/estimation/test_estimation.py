import numpy as np
import pytest

from pushaff.core.geometry import wrap
from pushaff.dynamics.quasistatic import rollout
from pushaff.estimation.ekf import EKFConfig, PushEKF


def test_forward_and_central_jacobians_agree(square, push_at):
    ekf = PushEKF(square, EKFConfig.from_conf(), [0.0, 0.0, 0.2])
    x = ekf.x.copy()
    x[3:5] = [0.005, -0.004]
    start, u = push_at(square, x[:3], 30, angle=0.1)
    _, fwd = ekf.linearise(x, start, u)
    _, cen = ekf.linearise(x, start, u, central=True)
    assert np.allclose(fwd, cen, rtol=0.1, atol=0.02 * np.abs(cen).max())
    assert np.abs(fwd[:3, 3:7]).max() > 1e-3  # the pose does depend on c, l, mu


def test_linearisation_predicts_small_perturbations(test_shapes, push_at):
    tri = test_shapes["tri1"]
    ekf = PushEKF(tri, EKFConfig.from_conf(), [0.0, 0.0, 0.0])
    x = ekf.x
    start, u = push_at(tri, x[:3], 40, angle=0.15)
    f0, F = ekf.linearise(x, start, u)
    rng = np.random.default_rng(0)
    for _ in range(5):
        dx = rng.normal(0, 1, 7) * np.array([5e-4, 5e-4, 5e-3, 2e-3, 2e-3, 1e-3, 2e-2])
        f = ekf.transition(x + dx, start, u)[0]
        lin_err = np.abs(f - (f0 + F @ dx))[:3]
        change = np.abs(f - f0)[:3]
        assert lin_err[:2].max() < 0.1 * change[:2].max() + 5e-5
        assert lin_err[2] < 0.1 * change[2] + 5e-4


NOISE = (0.002, 0.002, np.radians(1.0))


def simulate(push_at, shape, ekf, com, n=15, seed=0, noise=NOISE):
    rng = np.random.default_rng(seed)
    pose = ekf.x[:3].copy()
    l_true = shape.limit_surface_ratio(com)
    errs = []
    for _ in range(n):
        start, u = push_at(shape, pose, rng.integers(len(shape.points)),
                           angle=rng.uniform(-0.5, 0.5))
        pose = rollout(shape, pose, com, l_true, 0.5, start, u, substep=0.001).poses[0, -1]
        ekf.predict(start, u)
        ekf.update(pose + rng.normal(0, noise))
        errs.append(np.linalg.norm(ekf.x[3:5] - com))
    return np.array(errs), pose


def test_com_estimate_converges(test_shapes, push_at):
    tri = test_shapes["tri1"]
    com = tri.interior_samples(1, seed=3)[0]
    ekf = PushEKF(tri, EKFConfig.from_conf(), [0.0, 0.0, 0.3])
    e0 = np.linalg.norm(com)
    errs, pose = simulate(push_at, tri, ekf, com)
    assert errs[-1] < 0.3 * e0
    assert np.linalg.norm(ekf.x[:2] - pose[:2]) < 0.004
    assert tri.contains(ekf.x[3:5])


def test_fixed_com_ablation_keeps_com(test_shapes, push_at):
    tri = test_shapes["tri1"]
    ekf = PushEKF(tri, EKFConfig.from_conf(estimate_com=False), [0.0, 0.0, 0.3])
    simulate(push_at, tri, ekf, tri.interior_samples(1, seed=3)[0], n=5)
    assert np.allclose(ekf.x[3:5], 0.0)


def test_angle_innovation_wraps(square):
    ekf = PushEKF(square, EKFConfig.from_conf(), [0.0, 0.0, np.pi - 0.01])
    ekf.update([0.0, 0.0, -np.pi + 0.01])
    assert abs(wrap(ekf.x[2] - np.pi)) < 0.02
    assert -np.pi <= ekf.x[2] < np.pi


def test_state_kept_physical(square):
    ekf = PushEKF(square, EKFConfig.from_conf(), [0.0, 0.0, 0.0])
    ekf.ekf.x[3:7, 0] = [0.2, 0.0, 5.0, -1.0]  # c far outside, absurd l and mu
    ekf.update([0.0, 0.0, 0.0])
    x = ekf.x
    assert square.signed_distance(x[3:5]) <= -0.002 + 1e-9
    assert x[5] == pytest.approx(0.1) and x[6] == pytest.approx(0.05)
