"""One push execution path: every rig, the planner and datagen start a push alike."""

import numpy as np
import pytest

from pushaff.dynamics.push_path import approach, approach_start, back_off
from pushaff.dynamics.quasistatic import rollout
from pushaff.objects.params import PUSHER_RADIUS, ObjectParams
from pushaff.rig import Placement
from pushaff.rig.analytic import AnalyticRig
from pushaff.rig.sim_rig import SimRig
from pushaff.sim import SimConfig

R, CLR = PUSHER_RADIUS, 0.002


@pytest.mark.parametrize("angle_deg", [0.0, 25.0, -40.0])
def test_a_push_into_the_surface_touches_at_the_contact_after_the_clearance(angle_deg):
    contact, n = np.array([-0.045, 0.01]), np.array([1.0, 0.0])  # left face of a square
    a = np.radians(angle_deg)
    u = 0.03 * np.array([np.cos(a), np.sin(a)])
    start, move, d = approach(contact, n, u, R, CLR)
    # after `clearance` of travel along the push the pusher touches the contact point
    np.testing.assert_allclose(start + CLR * d, contact - R * n, atol=1e-15)
    np.testing.assert_allclose(start + move, contact - R * n + u, atol=1e-15)
    assert (contact - start) @ n == pytest.approx(R + CLR * np.cos(a))


def test_a_push_away_from_the_surface_backs_off_along_the_normal():
    contact, n = np.zeros(2), np.array([0.0, 1.0])
    start, move, _ = approach(contact, n, np.array([0.0, -0.01]), R, CLR)
    np.testing.assert_allclose(start, [0.0, -(R + CLR)])
    np.testing.assert_allclose(move, [0.0, -0.01])


def test_back_off_keeps_the_end_point_for_one_push_and_a_batch():
    d = np.array([1.0, 0.0])
    start, move, back = back_off(np.zeros(2), np.array([0.01, 0.0]), d,
                                 lambda s: s[0] <= -0.0035)
    assert back == pytest.approx(0.004) and start[0] == pytest.approx(-0.004)
    assert (start + move)[0] == pytest.approx(0.01)
    starts = np.zeros((3, 2))
    moves = np.tile([0.01, 0.0], (3, 1))
    s, m, b = back_off(starts, moves, d, lambda s: s[:, 0] <= -0.001 * np.arange(3))
    np.testing.assert_allclose(b, [0.0, 0.001, 0.002])
    np.testing.assert_allclose((s + m)[:, 0], 0.01)


def test_planner_rollouts_start_where_the_rig_starts(square):
    from pushaff.dynamics.affordance import AnalyticalAffordance
    from pushaff.planning.planner import ContactPlanner, PlannerConfig

    p = ContactPlanner(PlannerConfig.from_conf("ana", approach=CLR), square,
                       AnalyticalAffordance(square), None)
    contact, n = np.array([-0.045, 0.01]), np.array([1.0, 0.0])
    d = np.array([np.cos(0.3), np.sin(0.3)])
    rig_start, _, _ = approach(contact, n, 0.02 * d, R, CLR)
    np.testing.assert_array_equal(p._approach_starts(contact, n, d), rig_start)
    np.testing.assert_array_equal(approach_start(contact, n, d, R, CLR), rig_start)


def test_the_same_push_starts_and_touches_alike_in_the_analytic_and_the_sim_rig(square):
    """Same start in both rigs; the sim's pusher starts the clearance's normal component
    off the face; the analytic object starts moving once the pusher reached the contact."""
    pose = np.array([0.05, 0.0, 0.0])
    params = ObjectParams(square.centroid.copy())
    contact_o, n = np.array([-0.045, 0.01]), np.array([1.0, 0.0])
    contact = contact_o + pose[:2]
    a = np.radians(20.0)
    u = 0.02 * np.array([np.cos(a), np.sin(a)])
    ana = AnalyticRig(clearance=CLR, substep=0.0002)
    ana.reset(Placement(square, pose, params))
    ra = ana.push(contact, n, u)
    with SimRig(SimConfig(clearance=CLR), render=False) as sim:
        sim.reset(Placement(square, pose, params))
        rs = sim.push(contact, n, u)
        gap0 = sim.last.start_distance
    np.testing.assert_allclose(ra.start, rs.start, atol=1e-12)
    assert gap0 == pytest.approx(CLR * np.cos(a), abs=3e-4)  # Bullet's contact margin
    # analytic: the object starts moving where the pusher reaches the contact point
    # (pusher centre at contact - r n), within one substep
    ro = rollout(square, pose, params.com, ana.l, params.mu_pusher, ra.start[None],
                 (ra.end - ra.start)[None], substep=0.0002, radius=R)
    moved = np.abs(ro.poses[0] - pose).max(axis=1) > 1e-9
    touch = ro.pusher[0, int(np.argmax(moved)) - 1]
    assert np.linalg.norm(touch - (contact - R * n)) < 0.0003
    assert not moved[: int(CLR / 0.0002) - 1].any()
