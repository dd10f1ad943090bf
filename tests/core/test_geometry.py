"""pushaff.core.geometry: properties of the planar helpers every module shares."""

import math

import numpy as np
import pytest

from pushaff.core.geometry import (
    cross,
    dot,
    pair,
    pose_between,
    pose_error,
    pose_mul,
    rotate,
    rotate_cs,
    to_object,
    to_world,
    turn,
    wrap,
)


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def test_wrap_lands_in_range_and_keeps_the_angle(rng):
    a = np.r_[rng.uniform(-50, 50, 2000), [0.0, np.pi, -np.pi, 2 * np.pi, -3 * np.pi, 1e3]]
    w = wrap(a)
    assert np.all(w >= -np.pi) and np.all(w < np.pi)
    turns = (a - w) / (2 * np.pi)
    np.testing.assert_allclose(turns, np.round(turns), atol=1e-9)
    assert float(wrap(np.pi)) == -np.pi  # the half-open end


def test_wrap_matches_the_python_float_formula(rng):
    """Modules replaced their own (a + pi) % 2pi - pi by wrap: same bits, scalar or array."""
    for a in rng.uniform(-20, 20, 500):
        assert float(wrap(a)) == (float(a) + math.pi) % (2 * math.pi) - math.pi


def test_pair_cross_dot(rng):
    x, y = rng.normal(size=(2, 5, 3))
    v = pair(x, y)
    assert v.shape == (5, 3, 2)
    np.testing.assert_array_equal(v, np.stack([x, y], axis=-1))
    assert pair(1.0, np.zeros(4)).shape == (4, 2)  # broadcasts
    a, b = rng.normal(size=(2, 50, 2))
    np.testing.assert_allclose(cross(a, b), np.cross(np.c_[a, np.zeros(50)],
                                                     np.c_[b, np.zeros(50)])[:, 2])
    np.testing.assert_allclose(dot(a, b), np.sum(a * b, axis=1))
    np.testing.assert_allclose(cross(a, a), 0.0)


def test_turn_is_positive_for_a_left_turn(rng):
    a, b, c = rng.normal(size=(3, 100, 2))
    np.testing.assert_allclose(turn(a, b, c), cross(b - a, c - b), atol=1e-12)
    assert turn(np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([1.0, 1.0])) > 0
    assert turn(np.array([0.0, 0.0]), np.array([1.0, 0.0]), np.array([1.0, -1.0])) < 0


def test_rotate_preserves_length_and_composes(rng):
    v = rng.normal(size=(200, 2))
    a, b = rng.uniform(-4, 4, (2, 200))
    r = rotate(v, a)
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), np.linalg.norm(v, axis=1))
    np.testing.assert_allclose(cross(v, r) / dot(v, v), np.sin(a), atol=1e-12)  # turns by a
    np.testing.assert_allclose(rotate(r, b), rotate(v, a + b), atol=1e-12)
    np.testing.assert_allclose(rotate(r, -a), v, atol=1e-12)
    np.testing.assert_array_equal(rotate(v, a), rotate_cs(v, np.cos(a), np.sin(a)))
    np.testing.assert_allclose(rotate(np.array([1.0, 0.0]), np.pi / 2), [0.0, 1.0], atol=1e-15)


def test_to_object_inverts_to_world(rng):
    poses = np.c_[rng.normal(size=(100, 2)), rng.uniform(-7, 7, 100)]
    pts = rng.normal(size=(100, 2))
    np.testing.assert_allclose(to_object(poses, to_world(poses, pts)), pts, atol=1e-12)
    np.testing.assert_allclose(to_world(poses, to_object(poses, pts)), pts, atol=1e-12)
    # the pose's origin is the frame's origin, its x axis the direction theta
    pose = np.array([0.3, -0.1, 0.5])
    np.testing.assert_allclose(to_world(pose, [0.0, 0.0]), pose[:2])
    np.testing.assert_allclose(to_world(pose, [1.0, 0.0]) - pose[:2],
                               [math.cos(0.5), math.sin(0.5)])


def test_pose_between_undoes_pose_mul(rng):
    for _ in range(100):
        a = np.r_[rng.normal(size=2), rng.uniform(-4, 4)]
        b = np.r_[rng.normal(size=2), rng.uniform(-np.pi, np.pi)]
        got = pose_between(a, pose_mul(a, b))
        np.testing.assert_allclose(got[:2], b[:2], atol=1e-12)
        assert abs(float(wrap(got[2] - b[2]))) < 1e-12
        assert -np.pi <= got[2] < np.pi
        # associativity: (a * b) * c == a * (b * c)
        c = np.r_[rng.normal(size=2), rng.uniform(-4, 4)]
        np.testing.assert_allclose(pose_mul(pose_mul(a, b), c), pose_mul(a, pose_mul(b, c)),
                                   atol=1e-12)


def test_pose_error():
    pos, rot = pose_error(np.array([0.0, 0.0, 3.1]), np.array([0.03, 0.04, -3.1]))
    assert isinstance(pos, float) and isinstance(rot, float)
    assert pos == pytest.approx(0.05)
    assert rot == pytest.approx(math.degrees(2 * math.pi - 6.2))  # the short way round
