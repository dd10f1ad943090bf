"""pushaff.envs: the Gymnasium environment, its actions, and policies both ways."""

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
from gymnasium.utils.env_checker import check_env

import pushaff.envs  # noqa: F401 (registers pushaff/Push-v0)
from evaluation.report import report
from evaluation.run import evaluate
from pushaff.core.geometry import to_object
from pushaff.envs import ActionError, PlannerPolicy, PushEnv, RandomPolicy, actions

ROW_COLS = ["success", "steps", "end_pos_err_mm", "end_rot_err_deg", "seed", "true_success"]


def run_policy(env, policy, **reset):
    obs, info = env.reset(**reset)
    rewards, done = [], False
    while not done:
        obs, r, term, trunc, info = env.step(policy(obs))
        rewards.append(r)
        done = term or trunc
    return info, rewards


@pytest.mark.parametrize("mode,privileged", [("state", False), ("state", True),
                                             ("mask", False)])
def test_check_env_analytic(mode, privileged):
    env = gym.make("pushaff/Push-v0", obs_mode=mode, privileged=privileged,
                   render_mode="rgb_array", max_steps=5)
    check_env(env.unwrapped, skip_render_check=False)
    env.close()


def test_check_env_pixels_on_sim():
    env = PushEnv(rig="sim", obs_mode="pixels", render_mode="rgb_array", max_steps=3)
    check_env(env, skip_render_check=False)
    obs, _ = env.reset(seed=1)
    assert obs["rgb"].shape == (128, 128, 3) and obs["rgb"].std() > 0
    assert 1.0 < float(np.median(obs["depth"])) < 2.0  # the table 1.5 m below the camera
    env.close()


def test_same_seed_same_episode_and_reward_is_cost_decrease():
    env = PushEnv(max_steps=6)
    a_info, a_rew = run_policy(env, RandomPolicy(env.action_space, seed=3), seed=11)
    b_info, b_rew = run_policy(env, RandomPolicy(env.action_space, seed=3), seed=11)
    assert a_rew == b_rew and a_info["trial_row"]["end_pos_err_mm"] == \
        b_info["trial_row"]["end_pos_err_mm"]
    _, c_rew = run_policy(env, RandomPolicy(env.action_space, seed=4), seed=11)
    assert c_rew != a_rew
    # rewards sum to the decrease of the true goal cost (mm + lam deg) over the episode
    row = a_info["trial_row"]
    start_cost = 200.0  # translation: 20 cm, no rotation
    end_cost = row["end_pos_err_mm"] + 2.0 * row["end_rot_err_deg"]
    assert sum(a_rew) == pytest.approx(start_cost - end_cost, abs=1e-6)
    assert row["planner"] == "policy" and row["steps"] == 6


@pytest.mark.parametrize("estimation", ["ground_truth", "ekf"])
def test_planner_policy_matches_harness_trial_for_trial(tmp_path, estimation, cfg_for):
    over = ["only=[hex,tri1]", "trial_ids=[0,25]", "contacts=3", "task=mixed",
            f"estimation={estimation}"]
    evaluate(cfg_for(tmp_path, over))
    harness = pd.read_csv(tmp_path / "run/trials.csv").set_index(["object", "trial"])
    # the environment starts as the built-in default (planner=policy, ground truth)
    env = PushEnv(cfg=cfg_for(tmp_path, ["only=[hex,tri1]", "task=mixed"], "env"))
    policy = PlannerPolicy(planner="ana", estimation=estimation, contacts=3, env=env)
    for (name, trial), want in harness.iterrows():
        info, _ = run_policy(env, policy, options={"object": name, "trial": int(trial)})
        got = info["trial_row"]
        assert got["planner"] == "ana" and got["contacts"] == 3
        assert got["estimation"] == estimation
        for col in ROW_COLS + ["est_pos_err_mm", "com_err_mm"]:
            assert got[col] == pytest.approx(want[col], rel=1e-9), (name, trial, col)
    assert harness.success.sum() >= 3  # ana k=3 reaches most of these goals


def test_plan_action_round_trip(test_shapes):
    rng = np.random.default_rng(0)
    space = actions.action_space(type("P", (), {"min_length": 0.01, "max_length": 0.05}))
    for shape in test_shapes.values():
        pose = np.array([0.1, -0.05, 0.7])
        for _ in range(20):
            a = rng.uniform(space.low, space.high)
            plan = actions.plan_of(a, shape, pose)
            back = actions.action_of(plan, shape, pose, space)
            again = actions.plan_of(back.astype(float), shape, pose)
            assert np.allclose(again.contact, plan.contact, atol=1e-6)
            assert np.allclose(again.push, plan.push, atol=1e-6)
            # the contact is on the outline, the normal points inside
            inside = plan.contact + 1e-3 * plan.normal
            local = to_object(pose, inside[None])
            assert shape.signed_distance(local)[0] < 0


def test_options_refused_at_construction():
    with pytest.raises(ValueError, match="hide_truth=true withholds: use estimation=ekf"):
        PushEnv(rig="sim_real")
    with pytest.raises(ValueError, match="obs_mode=pixels needs camera frames"):
        PushEnv(obs_mode="pixels")
    with pytest.raises(ValueError, match="obs_mode 'rgb' unknown"):
        PushEnv(obs_mode="rgb")


def test_wrong_actions_are_refused_or_clipped_and_the_world_goes_on():
    env = PushEnv(max_steps=4)
    obs, _ = env.reset(seed=2)
    before = env.rig.truth().pose.copy()
    for bad in ([np.nan, 0.0, 0.02], [0.5, 0.0], np.zeros((3, 1)), "push", [0.5, np.inf, 0.02],
                [[0.5, 0.0], [0.02]], None):
        with pytest.raises(ActionError, match=r"action space .*Box\("):
            env.step(bad)
    assert np.array_equal(env.rig.truth().pose, before)  # nothing moved
    _, _, _, _, info = env.step([2.0, -5.0, 1.0])  # clipped to (1, -60 deg, max_length)
    assert info["action_clipped"] and info["steps"] == 1
    _, _, _, _, info = env.step(env.action_space.sample())
    assert not info["action_clipped"] and info["steps"] == 2


def test_user_policy_in_harness_appears_in_report(tmp_path, monkeypatch, cfg_for):
    (tmp_path / "my_policies.py").write_text(
        "import numpy as np\n"
        "class Straight:\n"
        "    '''Pushes at the outline point of the given fraction, along the normal.'''\n"
        "    def __init__(self, fraction=0.5):\n"
        "        self.fraction = fraction\n"
        "    def __call__(self, obs):\n"
        "        return np.array([self.fraction, 0.0, 0.03], np.float32)\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    common = ["only=[hex]", "trials=2", "task=rotation"]
    evaluate(cfg_for(tmp_path, [*common, "planner=policy",
                                "+planner.policy._target_=my_policies.Straight",
                                "+planner.policy.fraction=0.25", "planner.method=straight"],
                     "sweep/straight"))
    evaluate(cfg_for(tmp_path, [*common, "planner=policy",
                                "+planner.policy._target_=pushaff.envs.RandomPolicy",
                                "planner.method=random"], "sweep/random"))
    evaluate(cfg_for(tmp_path, common, "sweep/ana"))
    t = pd.read_csv(tmp_path / "sweep/straight/trials.csv")
    assert (t.planner == "straight").all() and (t.mean_plan_ms > 0).all()
    table = report(tmp_path / "sweep")["table"].read_text()
    assert all(f"| {m} |" in table for m in ("straight", "random", "ana"))
    with pytest.raises(ValueError, match="_target_ 'nowhere.X' names nothing importable"):
        evaluate(cfg_for(tmp_path, [*common, "planner=policy",
                                    "+planner.policy._target_=nowhere.X"], "bad"))
    with pytest.raises(ValueError, match=r"planner\.policy\.fractoin: .*'fraction'"):
        evaluate(cfg_for(tmp_path, [*common, "planner=policy",
                                    "+planner.policy._target_=my_policies.Straight",
                                    "+planner.policy.fractoin=0.2"], "typo"))


def test_async_vector_env_of_two_processes():
    envs = gym.make_vec("pushaff/Push-v0", num_envs=2, vectorization_mode="async",
                        max_steps=3)
    try:
        obs, info = envs.reset(seed=[5, 6])
        assert obs.shape == (2, 6)
        for _ in range(3):
            obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
        assert trunc.all() or term.any()
    finally:
        envs.close()


def test_example_random_vs_ana(capsys):
    import runpy

    from tests.conftest import ROOT

    mod = runpy.run_path(str(ROOT / "examples/random_vs_ana.py"))
    mod["main"](["--trials", "1"])
    out = capsys.readouterr().out
    lines = {ln.split()[0]: ln.split() for ln in out.splitlines()[2:]}
    assert set(lines) == {"random", "ana"}
    assert float(lines["ana"][-3]) > float(lines["random"][-3])  # success rate


def test_policy_errors_in_harness(tmp_path, monkeypatch, cfg_for):
    (tmp_path / "bad_policies.py").write_text(
        "def nan_policy(obs):\n    return [float('nan'), 0.0, 0.02]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    common = ["only=[hex]", "trials=1", "planner=policy"]
    with pytest.raises(ValueError, match="planner=policy needs \\+planner.policy._target_"):
        evaluate(cfg_for(tmp_path, common, "none"))
    evaluate(cfg_for(tmp_path, [*common, "+planner.policy._target_=bad_policies.nan_policy",
                              "+planner.policy._partial_=true"], "nan"))
    t = pd.read_csv(tmp_path / "nan/trials.csv")
    assert t.success.tolist() == [0] and t.error[0].startswith("ActionError: action [nan")
