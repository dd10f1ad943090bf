import numpy as np
import pytest

from pushaff.dynamics.quasistatic import push_motion, rollout, sticks
from pushaff.objects.params import PUSHER_RADIUS

L, MU = 0.035, 0.5


def contact_velocity(r, dxy, dth):
    return dxy + dth * np.array([-r[1], r[0]])


def test_centred_normal_push_translates_without_rotation():
    rng = np.random.default_rng(0)
    for _ in range(50):
        a = rng.uniform(-np.pi, np.pi)
        n = np.array([np.cos(a), np.sin(a)])
        r = -rng.uniform(0.01, 0.08) * n  # contact on the line through the COM
        u = rng.uniform(0.001, 0.05) * n
        dxy, dth = push_motion(r, n, u, rng.uniform(0.01, 0.06), rng.uniform(0.1, 1.0))
        assert abs(dth) < 1e-12
        assert np.allclose(dxy, u)


def test_sticking_contact_moves_with_pusher():
    rng = np.random.default_rng(1)
    checked = 0
    for _ in range(300):
        n = np.array([1.0, 0.0])
        r = np.array([-0.04, rng.uniform(-0.05, 0.05)])
        u = 0.01 * np.array([1.0, rng.uniform(-1, 1)])
        if not sticks(r, n, u, L, MU):
            continue
        dxy, dth = push_motion(r, n, u, L, MU)
        assert np.allclose(contact_velocity(r, dxy, dth), u, atol=1e-12)
        checked += 1
    assert checked > 50


def test_sliding_keeps_normal_component_and_slips():
    r, n = np.array([-0.04, 0.0]), np.array([1.0, 0.0])
    u = np.array([0.01, 0.02])  # 63 deg off the normal, far outside a mu = 0.3 cone
    assert not sticks(r, n, u, L, 0.3)
    dxy, dth = push_motion(r, n, u, L, 0.3)
    vc = contact_velocity(r, dxy, dth)
    assert vc @ n == pytest.approx(u @ n)
    assert 0 < vc[1] < u[1]  # slips backwards relative to the pusher


def test_sliding_side_follows_cone_edges_not_normal_side():
    # Large offset skews the motion cone: u on the +tangent side of n can still lie
    # clockwise of the whole cone. The result must be continuous in u across the edge.
    r, n = np.array([-0.02, 0.06]), np.array([1.0, 0.0])
    angles = np.radians(np.linspace(-80, 80, 321))
    u = 0.01 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    dxy, dth = push_motion(r, n, u, L, MU)
    jumps = np.linalg.norm(np.diff(dxy, axis=0), axis=1)
    assert jumps.max() < 5 * np.median(jumps) + 1e-6


def test_zero_motion_when_pulling_away():
    dxy, dth = push_motion([-0.04, 0.01], [1, 0], [[-0.01, 0.0], [0.0, 0.01]], L, MU)
    assert np.allclose(dxy, 0) and np.allclose(dth, 0)


def test_linear_in_push_length_and_broadcasts():
    r = np.array([[-0.04, 0.02], [-0.03, -0.01]])
    n = np.array([1.0, 0.0])
    u = np.array([0.01, 0.004])
    d1, t1 = push_motion(r, n, u, L, MU)
    d3, t3 = push_motion(r, n, 3 * u, L, MU)
    assert d1.shape == (2, 2) and t1.shape == (2,)
    assert np.allclose(d3, 3 * d1) and np.allclose(t3, 3 * t1)
    d, t = push_motion(r[:, None], n, np.stack([u, 2 * u]), np.array([L, 2 * L]), MU)
    assert d.shape == (2, 2, 2)


def test_hand_computed_offset_push():
    # r = (-a, b), n = x, u = (v, 0) sticking: vx = (c^2 + a^2) v / (c^2 + a^2 + b^2),
    # vy = -a b v / (...), w = (rx vy - ry vx) / c^2
    a, b, c, v = 0.04, 0.02, 0.035, 0.01
    den = c**2 + a**2 + b**2
    vx, vy = (c**2 + a**2) * v / den, -a * b * v / den
    w = (-a * vy - b * vx) / c**2
    dxy, dth = push_motion([-a, b], [1, 0], [v, 0], c, 0.8)
    assert np.allclose(dxy, [vx, vy]) and dth == pytest.approx(w)
    assert dth < 0  # pushing above the COM in +x turns clockwise


def test_rollout_of_tiny_push_matches_one_step(square):
    r0 = np.array([-0.045, 0.02])
    start = r0 - [PUSHER_RADIUS, 0]
    ro = rollout(square, [0, 0, 0], [0, 0], L, MU, start, [0.001, 0], substep=0.0005)
    dxy, dth = push_motion(r0, [1, 0], [0.001, 0], L, MU)
    assert np.allclose(ro.poses[0, -1, :2], dxy, atol=2e-6)
    assert ro.poses[0, -1, 2] == pytest.approx(dth, rel=0.02)


def test_rollout_centred_push_is_straight(test_shapes):
    hexagon = test_shapes["hex"]
    mid = hexagon.outline[:2].mean(axis=0)  # edge midpoint: its normal passes the centroid
    n = hexagon.edge_normals[0]
    ro = rollout(hexagon, [0, 0, 0], hexagon.centroid, 0.037, MU, mid - PUSHER_RADIUS * n, 0.05 * n)
    assert abs(ro.poses[0, -1, 2]) < 2e-4  # < 0.01 deg
    assert np.allclose(ro.poses[0, -1, :2], 0.05 * n, atol=1e-4)
    assert not ro.lost.any()


def test_rollout_loses_contact_at_60_deg_near_corner(square):
    # 1 cm from the corner, pushing at 60 deg towards it: the pusher slides off the edge.
    r0 = np.array([-0.045, 0.035])
    u = 0.05 * np.array([np.cos(np.pi / 3), np.sin(np.pi / 3)])
    ro = rollout(square, [0, 0, 0], [0, 0], L, 0.3, r0 - [PUSHER_RADIUS, 0], u)
    assert ro.lost[0, -1] and not ro.lost[0, 0]
    # once lost, the object does not move
    k = np.argmax(ro.lost[0])
    assert np.allclose(ro.poses[0, k + 1:], ro.poses[0, k + 1])


def test_rollout_concave_finds_inner_face(ushape):
    # Push into the notch from the top along -y: the pusher enters the notch (no contact
    # with the hull) and only touches the bottom face at y = -0.01.
    start = np.array([0.0, 0.06])
    ro = rollout(ushape, [0, 0, 0], ushape.centroid, 0.035, MU, start, [0.0, -0.09],
                 substep=0.001)
    moved = np.abs(ro.poses[0, :, 1]) > 1e-6
    first = np.argmax(moved)
    # first motion happens once the pusher centre is within its radius of y = -0.01
    assert ro.pusher[0, first - 1, 1] == pytest.approx(-0.01 + PUSHER_RADIUS, abs=0.0015)
    assert ro.poses[0, -1, 1] < -0.02


def test_rollout_approach_from_clearance_then_push(square):
    # starting 2 mm off the surface: free motion for 2 mm, then the object moves 3 cm
    ro = rollout(square, [0, 0, 0], [0, 0], L, MU, [-0.045 - PUSHER_RADIUS - 0.002, 0.0],
                 [0.032, 0.0], substep=0.001)
    assert ro.poses[0, -1, 0] == pytest.approx(0.030, abs=2e-4)
    assert not ro.lost[0, -1]
    # moving away never touches: no motion, reported lost
    ro = rollout(square, [0, 0, 0], [0, 0], L, MU, [-0.06, 0.0], [-0.02, 0.0])
    assert np.allclose(ro.poses[0, -1], 0) and ro.lost[0, -1]
