import numpy as np
import pytest

from pushaff.dynamics.affordance import (
    ANGLES_DEG,
    N_PUSHES,
    AnalyticalAffordance,
    State,
    origin_motion,
    representative_pushes,
)
from pushaff.dynamics.quasistatic import push_motion, rollout
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.planning.planner import ContactPlanner, PlannerConfig, Scorer


def state_of(shape, pose=(0, 0, 0), mu=0.5):
    return State(np.array(pose, float), shape.centroid.copy(), shape.limit_surface_ratio(), mu)


def test_representative_pushes():
    n = np.array([[1.0, 0.0], [0.0, 1.0]])
    p = representative_pushes(n)
    assert p.shape == (2, N_PUSHES, 2)
    lengths = np.linalg.norm(p, axis=-1)
    assert np.allclose(sorted(set(lengths.round(6).ravel())), [0.01, 0.05])
    ang = np.degrees(np.arctan2(p[0, :, 1], p[0, :, 0]))
    assert np.allclose(ang[::2], ANGLES_DEG)


def test_affordance_map_matches_one_step_model(test_shapes):
    tri = test_shapes["tri1"]
    st = state_of(tri)
    amap = AnalyticalAffordance(tri).predict(st)
    m = len(tri.points)
    assert amap.motion.shape == (m, N_PUSHES, 3)
    i, j = m // 3, 7
    dxy, dth = push_motion(tri.points[i] - st.com, tri.normals[i], amap.pushes[i, j], st.l, st.mu)
    assert np.allclose(amap.motion[i, j], origin_motion(dxy, np.array(dth), st.com))


def test_origin_motion_of_pure_rotation_about_offset_com():
    com = np.array([0.02, 0.0])
    m = origin_motion(np.zeros(2), np.array(np.pi / 2), com)
    # the origin swings around the COM: (0,0) -> com + R(90)(-com) = (0.02, -0.02)
    assert np.allclose(m, [0.02, -0.02, np.pi / 2])


def test_pusher_must_fit_in_concave_notch(ushape):
    aff = AnalyticalAffordance(ushape)
    pts = ushape.points
    notch_floor = (np.abs(pts[:, 1] + 0.01) < 1e-9) & (np.abs(pts[:, 0]) < 0.02)
    near_wall = notch_floor & (np.abs(pts[:, 0]) > 0.02 - 0.004)
    assert not aff.feasible[near_wall].any()
    assert aff.feasible[notch_floor & (np.abs(pts[:, 0]) < 0.01)].all()


def test_contact_scores_prefer_face_behind_the_goal(square):
    st = state_of(square)
    amap = AnalyticalAffordance(square).predict(st)
    scorer = Scorer(np.array([0.05, 0.0]), 0.0, 2.0, "mm")
    s = ContactPlanner.contact_scores(amap, scorer)
    best = amap.points[np.argmin(s)]
    assert best[0] == pytest.approx(-0.045) and abs(best[1]) < 0.003
    assert s.min() < 1.0  # a centred 5 cm push does it exactly


def make(shape, method="ana", k=1, seed=0, **kw):
    cfg = PlannerConfig.from_conf(method, contacts=k, **kw)
    return ContactPlanner(cfg, shape, AnalyticalAffordance(shape), np.random.default_rng(seed))


@pytest.mark.parametrize("method", ["ana", "ana_direct"])
def test_plan_straight_push_to_nearby_goal(square, method):
    st = state_of(square)
    goal = np.array([0.05, 0.0, 0.0])  # a representative length: the centre scores best
    plan = make(square, method, k=3).plan(st, goal)
    assert plan.contact[0] == pytest.approx(-0.045)
    assert abs(plan.contact[1]) < 0.01
    assert np.linalg.norm(plan.push - [0.05, 0]) < 0.004
    assert np.linalg.norm(plan.predicted[:2] - goal[:2]) < 0.004
    assert plan.candidates.shape == (3, 2)


def test_optimised_plan_rotates_the_right_way(test_shapes):
    hexagon = test_shapes["hex"]
    st = state_of(hexagon, pose=(0.1, 0.2, 0.3))
    plan = make(hexagon, "ana", k=3).plan(st, np.array([0.1, 0.2, 0.3 + 0.3]))
    assert plan.predicted[2] > np.radians(5)  # counter-clockwise, as asked
    assert plan.score < 2.0 * 17  # better than doing nothing (2 * 17.2 deg)


def test_sampling_is_seeded_and_distinct(test_shapes):
    butter = test_shapes["butter"]
    st = state_of(butter)
    goal = np.array([0.2, 0.0, 0.0])
    a = make(butter, "ana", k=5, seed=3).plan(st, goal)
    b = make(butter, "ana", k=5, seed=3).plan(st, goal)
    assert np.array_equal(a.candidates, b.candidates)
    assert len(np.unique(a.candidates, axis=0)) == 5


def test_geo_candidates_behind_object_and_near_line(square):
    st = state_of(square)
    planner = make(square, "geo")
    amap = planner.affordance.predict(st)
    # pure translation along +x: behind (x < 0) and within 2 cm of the line y = 0
    mask = planner.geo_mask(amap, st, np.array([0.2, 0.0, 0.0]))
    pts = amap.points[mask]
    assert len(pts) > 0 and (pts[:, 0] < 0).all() and (np.abs(pts[:, 1]) < 0.02).all()
    # plus counter-clockwise rotation: right of the line (y < 0), still behind
    mask = planner.geo_mask(amap, st, np.array([0.2, 0.0, 0.3]))
    pts = amap.points[mask]
    assert (pts[:, 0] < 0).all() and (pts[:, 1] < 0).all()


def test_rdn_samples_uniformly(square):
    st = state_of(square)
    planner = make(square, "rdn", k=1, seed=0)
    amap = planner.affordance.predict(st)
    idx = np.concatenate([planner.propose(amap, None, st, np.zeros(3)) for _ in range(2000)])
    counts = np.bincount(idx // (len(amap.points) // 4), minlength=4)[:4]
    assert counts.min() > 400  # every face is sampled about equally


def test_bad_config_is_rejected(square):
    with pytest.raises(ValueError, match="no such config file"):
        PlannerConfig.from_conf("magic")
    with pytest.raises(ValueError, match="contacts"):
        PlannerConfig.from_conf("ana", contacts=0)
    with pytest.raises(ValueError, match="approach"):
        PlannerConfig.from_conf("ana", approach=-0.001)


def test_planned_motion_is_that_of_the_push_the_rig_executes(test_shapes):
    """With an approach, the prediction is the rollout from where the rig starts the push
    (contact - r n - a d) over the push plus the approach."""
    tri = test_shapes["tri1"]
    st = state_of(tri, pose=(0.05, 0.02, -0.4))
    a, r = 0.002, PUSHER_RADIUS
    planner = ContactPlanner(PlannerConfig.from_conf("ana", contacts=3, approach=a), tri,
                             AnalyticalAffordance(tri), np.random.default_rng(1))
    plan = planner.plan(st, np.array([0.2, 0.0, -0.4]))
    length = np.linalg.norm(plan.push)
    d = plan.push / length
    assert 0.01 - 1e-9 <= length <= 0.05 + 1e-9
    step = (0.05 + a) / 11  # 10 substeps of the 5 cm push + 1 for the approach
    n = int(round((length + a) / step))
    ro = rollout(tri, st.pose, st.com, st.l, st.mu, plan.contact - r * plan.normal - a * d,
                 plan.push + a * d, n_steps=n)
    np.testing.assert_allclose(ro.poses[0, -1] - st.pose, plan.predicted, atol=1e-9)


def test_pushing_an_acute_corner_along_its_edge_slides_off(test_shapes):
    """Why the rollouts start where the rig does: along a line 3 deg off the edge next to
    tri1's 45 deg corner, a pusher started touching the corner (normal = bisector) drives
    the object; one that approaches from 2 mm back touches the edge and slides along it."""
    tri = test_shapes["tri1"]
    corner, prev, nxt = tri.outline[1], tri.outline[0], tri.outline[2]
    along = (nxt - corner) / np.linalg.norm(nxt - corner)  # the hypotenuse
    inward_edge = np.array([-along[1], along[0]])  # counter-clockwise outline: left
    bis = along + (prev - corner) / np.linalg.norm(prev - corner)
    n = bis / np.linalg.norm(bis)  # the corner's inward normal
    t = np.radians(3.0)
    d = np.cos(t) * along + np.sin(t) * inward_edge
    com, l, mu, r = tri.centroid, tri.limit_surface_ratio(), 0.5, PUSHER_RADIUS
    touching = corner - r * n
    full = rollout(tri, np.zeros(3), com, l, mu, touching, 0.05 * d)
    slid = rollout(tri, np.zeros(3), com, l, mu, touching - 0.002 * d, 0.052 * d)
    moved = np.linalg.norm(full.poses[0, -1, :2])
    assert moved > 0.02
    assert np.linalg.norm(slid.poses[0, -1, :2]) < 0.25 * moved


def test_affordance_map_is_kept_while_com_l_and_mu_stay(test_shapes):
    """The map depends on com, l and mu only: a new pose returns the kept map; any other
    bits of the three (one ulp) a map computed anew, `compute`'s bits."""
    butter = test_shapes["butter"]
    aff = AnalyticalAffordance(butter)
    st = state_of(butter)
    first = aff.predict(st)
    assert not first.motion.flags.writeable  # shared between steps: read-only
    st.pose[:] = (0.1, -0.2, 2.0)
    assert aff.predict(st) is first
    for change, step in (("com", 0.002), ("l", 0.002), ("mu", 0.05)):
        for delta in ("ulp", step):
            st = state_of(butter)
            old = st.com[1] if change == "com" else getattr(st, change)
            new = np.nextafter(old, 1.0) if delta == "ulp" else old + delta
            if change == "com":
                st.com[1] = new
            else:
                setattr(st, change, float(new))
            amap = aff.predict(st)
            assert amap is not first and np.array_equal(amap.motion, aff.compute(st).motion)
            if delta != "ulp":
                assert not np.array_equal(amap.motion, first.motion)
            assert aff.predict(st) is amap
    hex_map = AnalyticalAffordance(test_shapes["hex"]).predict(state_of(butter))
    assert len(hex_map.motion) == len(test_shapes["hex"].points)  # one kept map per model


def _parabola_min_scalar(x, y):
    """The one-row formula that step 4 is defined by (reference for interp_angles)."""
    (x0, x1, x2), (y0, y1, y2) = x, y
    den = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / den
    b = (x2**2 * (y0 - y1) + x1**2 * (y2 - y0) + x0**2 * (y1 - y2)) / den
    best = x[int(np.argmin(y))]
    if not np.isfinite(a) or a <= 1e-12:
        return best
    return float(np.clip(-b / (2 * a), min(x), max(x)))


def _interp_angle_scalar(angles, row):
    b = int(np.argmin(row))
    idx = np.clip([b - 1, b, b + 1], 0, len(angles) - 1)
    if idx[0] == idx[1]:
        idx = np.array([0, 1, 2])
    elif idx[1] == idx[2]:
        idx = idx[-1] - np.array([2, 1, 0])
    return _parabola_min_scalar(angles[idx], row[idx])


def test_interp_angles_equal_the_one_row_formula(square):
    """All candidates at once give each row's bits: random rows, minima at either end,
    ties, flat and downward rows, infinite scores."""
    planner = ContactPlanner(PlannerConfig.from_conf("ana", contacts=3), square,
                             AnalyticalAffordance(square), np.random.default_rng(0))
    rng = np.random.default_rng(1)
    rows = [rng.uniform(0, 50, (400, 5)), np.round(rng.uniform(0, 4, (200, 5))),
            np.tile([1.0, 2.0, 3.0, 4.0, 5.0], (3, 1)), np.full((2, 5), 7.0),
            np.array([[5.0, 4.0, 3.0, 2.0, 1.0], [1.0, 3.0, 0.5, 3.0, 1.0],
                      [np.inf, 2.0, 1.0, 2.0, 3.0], [2.0, np.inf, 1.0, 0.5, 0.6]])]
    sbar = np.concatenate(rows)
    fast = planner.interp_angles(sbar)
    ref = np.array([_interp_angle_scalar(planner.angles, row) for row in sbar])
    assert np.array_equal(fast, ref)
    assert len(np.unique(fast)) > 200  # most rows interpolated, not a base angle


def test_scorer_gives_the_bits_of_numpy_norm():
    rng = np.random.default_rng(2)
    v_d = rng.normal(0, 0.05, 2)
    v_p = rng.normal(0, 0.05, (300, 10, 2)) * 10.0 ** rng.integers(-6, 1, (300, 10, 1))
    th_p = rng.normal(0, 0.3, (300, 10))
    s = Scorer(v_d, 0.2, 2.0, "mm")(v_p, th_p)
    ref = np.linalg.norm(v_d - v_p, axis=-1) * 1000.0 + 2.0 * np.degrees(np.abs(0.2 - th_p))
    assert np.array_equal(s, ref)

def _robust_planner(shape, samples, cov=None):
    from pushaff.planning.planner import PlannerConfig as Cfg

    cfg = Cfg.from_conf("ana", contacts=3, robust_samples=samples)
    p = ContactPlanner(cfg, shape, AnalyticalAffordance(shape), np.random.default_rng(5))
    p.latent_cov = cov
    return p


def test_robust_planning_without_spread_plans_as_the_estimate_alone(test_shapes):
    """Draws of a zero covariance are the estimate: the robust plan is the plain one, and
    with no covariance at all (an estimator without one) it plans as the paper."""
    butter = test_shapes["butter"]
    st, goal = state_of(butter), np.array([0.05, 0.02, 0.3])
    plain = _robust_planner(butter, 0).plan(st, goal)
    for p in (_robust_planner(butter, 6, np.zeros((4, 4))), _robust_planner(butter, 6)):
        got = p.plan(st, goal)
        assert np.array_equal(got.contact, plain.contact)
        assert np.allclose(got.push, plain.push) and got.score == pytest.approx(plain.score)


def test_latent_draws_follow_the_covariance_inside_the_outline(test_shapes):
    tri = test_shapes["tri1"]
    st = state_of(tri)
    cov = np.diag([0.01, 0.004, 0.002, 0.05]) ** 2
    draws = _robust_planner(tri, 400, cov).latent_draws(st)
    com = np.array([d[0] for d in draws])
    l, mu = np.array([d[1] for d in draws]), np.array([d[2] for d in draws])
    assert (tri.signed_distance(com) < 0).all() and (l > 0).all() and (mu > 0).all()
    assert abs(np.std(mu) - 0.05) < 0.01 and abs(np.mean(mu) - st.mu) < 0.01
    assert abs(np.std(l) - 0.002) < 5e-4
    assert np.std(com[:, 0]) > 2 * np.std(com[:, 1])  # the wider axis stays wider
    # the same draws every step: the plan moves with the estimate, not with the draw
    again = _robust_planner(tri, 400, cov).latent_draws(st)
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(draws, again))
    from pushaff.core.errors import ConfigError

    with pytest.raises(ConfigError, match="robust_samples=-1"):
        PlannerConfig.from_conf("ana", robust_samples=-1)


def test_robust_scores_average_the_draws_rollouts(test_shapes):
    tri = test_shapes["tri1"]
    st = state_of(tri)
    p = _robust_planner(tri, 3, np.diag([0.01, 0.01, 0.002, 0.05]) ** 2)
    scorer = Scorer(np.array([0.03, 0.0]), 0.2, 2.0, "mm")
    starts = np.array([[-0.06, 0.0], [-0.06, 0.01]])
    pushes = np.array([[0.05, 0.0], [0.05, 0.0]])
    got, d = p._rollout_scores(st, starts, pushes, scorer, 10)

    def one(com, l, mu):
        ro = rollout(tri, st.pose, com, l, mu, starts, pushes, substep=p.cfg.substep,
                     radius=p.cfg.pusher_radius, n_steps=10)
        m = ro.poses[:, 1:] - ro.poses[:, :1]
        return scorer(m[..., :2], m[..., 2]), m

    s0, m0 = one(st.com, st.l, st.mu)
    want = (s0 + sum(one(*dr)[0] for dr in p.latent_draws(st))) / 4
    assert np.allclose(got, want) and np.array_equal(d, m0)  # the estimate's motion kept
    assert not np.allclose(got, s0)


@pytest.mark.parametrize("angles", [(-20.0, 0.0, 20.0), (-10.0, -5.0, 0.0, 5.0, 10.0)])
def test_push_directions_stay_within_the_configured_angles(test_shapes, angles):
    """planning.angles_deg bounds every optimised push's angle to its contact normal (step
    4 interpolates between them, never beyond), while the paper's five let it turn to 60."""
    wide, narrow = [], []
    for shape in test_shapes.values():
        for i, goal in enumerate(([0.06, 0.03, 0.6], [0.0, 0.05, -0.9], [0.08, -0.02, 0.1])):
            st = state_of(shape)
            for cfg, out in ((PlannerConfig.from_conf("ana", contacts=5), wide),
                             (PlannerConfig.from_conf("ana", contacts=5, angles_deg=angles),
                              narrow)):
                plan = ContactPlanner(cfg, shape, AnalyticalAffordance(shape),
                                      np.random.default_rng(i)).plan(st, np.array(goal))
                n, u = plan.normal, plan.push
                out.append(abs(np.degrees(np.arctan2(n[0] * u[1] - n[1] * u[0], n @ u))))
    assert max(narrow) <= max(abs(a) for a in angles) + 1e-6
    assert max(wide) > max(abs(a) for a in angles) + 5  # the bound binds on these goals


def test_default_push_directions_are_the_representative_pushes(test_shapes):
    from pushaff.core.errors import ConfigError
    from pushaff.dynamics.affordance import ANGLES_DEG

    tri = test_shapes["tri1"]
    st, goal = state_of(tri), np.array([0.05, 0.02, 0.3])
    plans = [ContactPlanner(cfg, tri, AnalyticalAffordance(tri), np.random.default_rng(2)
                            ).plan(st, goal)
             for cfg in (PlannerConfig.from_conf("ana", contacts=3),
                         PlannerConfig.from_conf("ana", contacts=3,
                                                 angles_deg=list(ANGLES_DEG)))]
    assert np.array_equal(plans[0].push, plans[1].push)
    for bad in ([0.0, 10.0], [10.0, 0.0, -10.0], [-90.0, 0.0, 90.0]):
        with pytest.raises(ConfigError, match="angles_deg"):
            PlannerConfig.from_conf("ana", angles_deg=bad)
    with pytest.raises(ConfigError, match="direct"):
        PlannerConfig.from_conf("lrn_direct", angles_deg=[-20.0, 0.0, 20.0])
