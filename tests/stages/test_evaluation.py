import numpy as np
import pandas as pd
import pytest
from hydra.errors import ConfigCompositionException

from evaluation.report import report
from evaluation.run import evaluate

TRIAL_COLS = ["object", "task", "planner", "contacts", "goal", "estimation", "trial", "seed",
              "success", "steps", "end_pos_err_mm", "end_rot_err_deg", "mean_plan_ms"]
SUMMARY_COLS = ["object", "task", "planner", "contacts", "goal", "estimation", "trials",
                "success_rate", "steps_mean", "steps_std", "end_pos_err_mm_mean",
                "end_pos_err_mm_std", "end_rot_err_deg_mean", "end_rot_err_deg_std"]


def test_evaluation_writes_contract_tables(tmp_path, cfg_for):
    cfg = cfg_for(tmp_path, ["trials=4", "only=[hex,tri1]", "task=mixed", "contacts=3"])
    summary = evaluate(cfg)
    trials = pd.read_csv(tmp_path / "run/trials.csv")
    assert list(trials.columns[: len(TRIAL_COLS)]) == TRIAL_COLS
    assert len(trials) == 8 and set(trials.object) == {"hex", "tri1"}
    assert set(trials.success) <= {0, 1} and (trials.contacts == 3).all()
    on_disk = pd.read_csv(tmp_path / "run/summary.csv")
    assert set(SUMMARY_COLS) <= set(on_disk.columns) and len(on_disk) == 2
    ok = trials[trials.success == 1]
    assert (ok.end_pos_err_mm < 7.5).all() and (ok.end_rot_err_deg < 5).all()
    assert summary.trials.sum() == 8
    # the controller's time per push (no camera here: no perception time)
    assert (trials.perceive_ms == 0).all() and (trials.estimate_ms >= 0).all()
    assert (trials.plan_ms > 0).all() and (trials.first_plan_ms > 0).all()
    assert (trials.step_ms >= trials.plan_ms).all()


def test_step_timings_are_medians_over_the_pushes():
    from types import SimpleNamespace

    from evaluation.trial import step_timings

    log = SimpleNamespace(act_ms=[5.0, 1.0, 3.0], update_ms=[2.0, 2.0, 2.0],
                          perceive_ms=[1.0, 1.0, 1.5], track_ms=[0.0, 4.0, 6.0])
    assert step_timings(log) == dict(perceive_ms=1.0, estimate_ms=1.0, plan_ms=3.0,
                                     step_ms=5.0, track_ms=4.0, first_plan_ms=5.0)
    none = step_timings(SimpleNamespace(act_ms=[], update_ms=[], perceive_ms=[],
                                        track_ms=[]))
    assert all(np.isnan(v) for v in none.values())


def test_same_config_same_results(tmp_path, cfg_for):
    a = evaluate(cfg_for(tmp_path, ["trials=3", "only=[butter]", "planner=geo"], "a"))
    b = evaluate(cfg_for(tmp_path, ["trials=3", "only=[butter]", "planner=geo"], "b"))
    pd.testing.assert_frame_equal(a.drop(columns=["mean_plan_ms", "rig_s_total"]),
                                  b.drop(columns=["mean_plan_ms", "rig_s_total"]))
    ta = pd.read_csv(tmp_path / "a/trials.csv")
    tb = pd.read_csv(tmp_path / "b/trials.csv")
    assert ta.end_pos_err_mm.tolist() == tb.end_pos_err_mm.tolist()


def test_trial_layout_orientations_times_seeds(tmp_path, cfg_for):
    cfg = cfg_for(tmp_path, ["trials=6", "orientations=3", "only=[hex]", "task=rotation",
                             "seed=10"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert t.seed.tolist() == [10, 10, 10, 11, 11, 11]


def test_trial_ids_rerun_single_episodes_identically(tmp_path, cfg_for):
    evaluate(cfg_for(tmp_path, ["trials=5", "only=[hex]", "planner=geo"], "all"))
    evaluate(cfg_for(tmp_path, ["trial_ids=[4,1]", "only=[hex]", "planner=geo"], "some"))
    cols = ["seed", "success", "steps", "end_pos_err_mm", "end_rot_err_deg"]
    full = pd.read_csv(tmp_path / "all/trials.csv").set_index("trial").loc[[4, 1], cols]
    some = pd.read_csv(tmp_path / "some/trials.csv").set_index("trial")[cols]
    pd.testing.assert_frame_equal(full, some)
    with pytest.raises(ValueError, match="trial_ids"):
        evaluate(cfg_for(tmp_path, ["trial_ids=[-1]", "only=[hex]"], "bad"))


def test_users_own_object_set_without_code_change(tmp_path, cfg_for):
    conf = tmp_path / "myconf" / "objects"
    conf.mkdir(parents=True)
    (tmp_path / "tee.csv").write_text("x,y\n-0.05,0.02\n-0.015,0.02\n-0.015,-0.05\n"
                                      "0.015,-0.05\n0.015,0.02\n0.05,0.02\n0.05,0.05\n"
                                      "-0.05,0.05\n")
    (conf / "mine.yaml").write_text(
        "shapes:\n"
        "  wedge:\n    outline: [[-0.05, -0.03], [0.06, -0.03], [-0.05, 0.04]]\n"
        "    thickness: 0.0127\n"
        f"  tee:\n    outline: {tmp_path / 'tee.csv'}\n    thickness: 0.0127\n")
    cfg = cfg_for(tmp_path, ["objects=mine", f"hydra.searchpath=[file://{tmp_path}/myconf]",
                             "trials=3", "task=mixed"])
    summary = evaluate(cfg)
    assert set(summary.object) == {"wedge", "tee"}
    assert summary.success_rate.min() > 0


def test_bad_overrides_fail_clearly(tmp_path, cfg_for):
    with pytest.raises(ConfigCompositionException, match="planner"):
        cfg_for(tmp_path, ["planner=magic"])
    with pytest.raises(ConfigCompositionException, match="not_a_key"):
        cfg_for(tmp_path, ["not_a_key=1"])
    cfg = cfg_for(tmp_path, ["only=[ghost]"])
    with pytest.raises(ValueError, match="ghost"):
        evaluate(cfg)


def test_report_figure_and_table(tmp_path, cfg_for):
    for planner in ["ana", "rdn"]:
        evaluate(cfg_for(tmp_path, ["trials=2", "only=[hex]", f"planner={planner}"],
                         f"sweep/{planner}"))
    paths = report(tmp_path / "sweep")
    assert paths["figure"].stat().st_size > 10_000
    table = paths["table"].read_text()
    assert "| translation | rdn | 1 |" in table and "| translation | ana | 1 |" in table
    # pooled over everything but the planner: one row each, rates over all their trials
    trials = pd.concat([pd.read_csv(tmp_path / f"sweep/{p}/trials.csv") for p in ("ana", "rdn")])
    pooled = report(tmp_path / "sweep", by=("planner",), name="pooled")
    assert pooled["figure"] is None
    agg = pd.read_csv(tmp_path / "sweep/pooled.csv").set_index("planner")
    ok = trials[trials.success == 1]
    for p, g in trials.groupby("planner"):
        assert agg.trials[p] == len(g) and agg.success_rate[p] == pytest.approx(g.success.mean())
        assert agg.pos_err_mm[p] == pytest.approx(ok[ok.planner == p].end_pos_err_mm.mean())


def test_recorded_episode_reads_back(tmp_path, cfg_for):
    from pushaff.logs import read_episode

    cfg = cfg_for(tmp_path, ["trials=1", "only=[tri1]", "record=true", "task=rotation"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv")
    (log,) = (tmp_path / "run/logs").glob("*.mcap")
    ep = read_episode(log)
    assert len(ep.steps) == t.steps[0] + 1
    last = ep.steps[-1].observation.pose
    err = np.degrees(abs(ep.goal[2] - last[2]))
    assert err == pytest.approx(t.end_rot_err_deg[0], abs=1e-6)


def test_pybullet_rig_closed_loop_with_images_in_log(tmp_path, cfg_for):
    from pushaff.logs import read_episode

    cfg = cfg_for(tmp_path, ["rig=sim", "trials=2", "only=[hex]", "task=rotation",
                             "record=true", "record_limit=1", "+rig.world.image_width=64",
                             "+rig.world.image_height=48"])
    summary = evaluate(cfg)
    assert summary.success_rate[0] == 1.0
    logs = list((tmp_path / "run/logs").glob("*.mcap"))
    assert len(logs) == 1  # record_limit
    ep = read_episode(logs[0])
    obs = ep.steps[0].observation
    assert obs.rgb.shape == (48, 64, 3) and obs.depth.shape == (48, 64)
    assert obs.mask.sum() > 20  # the object is in view


def test_ekf_in_the_loop_and_fixed_com_ablation(tmp_path, cfg_for):
    over = ["trials=3", "only=[tri1]", "task=mixed", "contacts=3", "com=random"]
    evaluate(cfg_for(tmp_path, [*over, "estimation=ekf"], "ekf"))
    evaluate(cfg_for(tmp_path, [*over, "estimation=fixed_com"], "fixed"))
    ekf = pd.read_csv(tmp_path / "ekf/trials.csv")
    fixed = pd.read_csv(tmp_path / "fixed/trials.csv")
    assert (ekf.estimation == "ekf").all() and {"true_success", "com_err_mm"} <= set(ekf.columns)
    # same trials, same true COMs; fixed_com keeps c at the origin, the EKF moves towards it
    true_com = np.hypot(fixed.com_x, fixed.com_y) * 1e3
    assert np.allclose(fixed.com_err_mm, true_com, atol=1e-6)
    assert ekf.com_err_mm.mean() < fixed.com_err_mm.mean()
    assert ekf.success.mean() > 0.5


@pytest.mark.parametrize("planner", ["lrn", "lrn_direct"])
def test_learned_planner_with_committed_checkpoint(tmp_path, planner, cfg_for):
    summary = evaluate(cfg_for(tmp_path, [f"planner={planner}", "trials=2", "only=[hex]",
                                          "task=rotation", "contacts=3"]))
    assert summary.success_rate[0] == 1.0


def test_perception_in_the_loop_plans_in_the_perceived_frame(tmp_path, cfg_for):
    cfg = cfg_for(tmp_path, ["rig=sim", "estimation=ekf", "perception=oracle", "trials=3",
                             "only=[hex]", "task=mixed", "contacts=3"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert (t.perception == "oracle").all()
    # the estimate reaches the goal and so does the true object: the goal was mapped into
    # the perceived frame correctly (a wrong mapping leaves the true pose centimetres off)
    assert t.success.mean() == 1.0 and t.true_success.mean() >= 2 / 3
    assert (t.end_pos_err_mm < 12).all()
    # the perception spec: position within 3 mm, orientation within 2 deg
    assert (t.perc_pos_err_mm < 3.0).all() and (t.perc_rot_err_deg < 2.0).all()
    # perception's time is counted apart from the EKF's, and both within the step
    assert (t.perceive_ms > 0).all() and (t.estimate_ms > 0).all()
    assert (t.step_ms >= t.perceive_ms).all() and (t.step_ms >= t.plan_ms).all()


def test_perception_needs_a_camera(tmp_path, cfg_for):
    cfg = cfg_for(tmp_path, ["rig=analytic", "estimation=ekf", "perception=oracle"])
    with pytest.raises(ValueError, match="no camera"):
        evaluate(cfg)
    cfg = cfg_for(tmp_path, ["rig=sim", "estimation=ground_truth", "perception=oracle",
                             "trials=1", "only=[hex]"])
    with pytest.raises(ValueError, match="needs estimation=ekf"):
        evaluate(cfg)


def test_full_system_with_the_committed_perception_checkpoints(tmp_path, cfg_for):
    # estimation=ekf on the camera rig: perception=auto puts the CNNs in the loop
    cfg = cfg_for(tmp_path, ["rig=sim", "estimation=ekf", "trials=2", "only=[tri1]",
                             "task=rotation", "contacts=3"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert (t.perception == "cnn").all() and t.success.all()
    # the perception spec: position within 3 mm, orientation within 2 deg
    assert (t.perc_pos_err_mm < 3.0).all() and (t.perc_rot_err_deg < 2.0).all()
    # perception's time is counted apart from the EKF's, and both within the step
    assert (t.perceive_ms > 0).all() and (t.estimate_ms > 0).all()
    assert (t.step_ms >= t.perceive_ms).all() and (t.step_ms >= t.plan_ms).all()


def test_trial_ids_rerun_pybullet_episodes_identically_with_reload(tmp_path, cfg_for):
    """On a pybullet rig an episode starts from the state the previous one left; with
    rig.reload the object is rebuilt, so a trial rerun alone is the trial of the run."""
    base = ["rig=sim", "only=[butter]", "task=mixed", "contacts=3", "+rig.reload=true"]
    evaluate(cfg_for(tmp_path, [*base, "trials=3"], "all"))
    evaluate(cfg_for(tmp_path, [*base, "trial_ids=[2]"], "some"))
    cols = ["seed", "success", "steps", "end_pos_err_mm", "end_rot_err_deg"]
    full = pd.read_csv(tmp_path / "all/trials.csv").set_index("trial").loc[[2], cols]
    some = pd.read_csv(tmp_path / "some/trials.csv").set_index("trial")[cols]
    pd.testing.assert_frame_equal(full, some)


def test_hidden_truth_gives_the_same_trials(tmp_path, cfg_for):
    """The full system (perception + EKF) never reads the truth: hiding it from the
    observations changes no trial; what needs the truth is refused up front."""
    base = ["rig=sim", "estimation=ekf", "contacts=3", "task=mixed", "trials=2",
            "only=[tri1]", "orientations=2"]
    evaluate(cfg_for(tmp_path, base, "shown"))
    evaluate(cfg_for(tmp_path, [*base, "+rig.hide_truth=true"], "hidden"))
    a, b = (pd.read_csv(tmp_path / n / "trials.csv") for n in ("shown", "hidden"))
    cols = ["success", "steps", "end_pos_err_mm", "end_rot_err_deg", "com_err_mm",
            "perc_pos_err_mm", "true_success"]
    pd.testing.assert_frame_equal(a[cols], b[cols])
    for bad, msg in [("estimation=ground_truth", "ground_truth"),
                     ("perception=oracle", "true mask")]:
        with pytest.raises(ValueError, match=msg):
            evaluate(cfg_for(tmp_path, [*base, "+rig.hide_truth=true", bad], "bad"))


def test_a_trial_that_raises_is_recorded_and_the_run_goes_on(tmp_path, monkeypatch, cfg_for):
    import evaluation.run as run

    real = run.run_trial

    def flaky(cfg, rig, shape, trial, *a):
        if trial == 1:
            raise RuntimeError("simulated crash")
        return real(cfg, rig, shape, trial, *a)

    monkeypatch.setattr(run, "run_trial", flaky)
    evaluate(cfg_for(tmp_path, ["trials=3", "only=[hex]", "task=rotation"]))
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert list(t.trial) == [0, 1, 2]
    assert t.error.isna().tolist() == [True, False, True]
    assert "RuntimeError: simulated crash" in t.error[1] and t.success[1] == 0
    s = pd.read_csv(tmp_path / "run/summary.csv")
    assert s.trials[0] == 3 and s.success_rate[0] == pytest.approx(t.success.mean())


def test_an_interrupted_run_keeps_its_trials_and_resumes_to_the_same_table(tmp_path,
                                                                           monkeypatch, cfg_for):
    import evaluation.run as run

    over = ["trials=4", "only=[tri1]", "task=mixed", "contacts=3"]
    evaluate(cfg_for(tmp_path, over, "whole"))
    real = run.run_trial

    def interrupted(cfg, rig, shape, trial, *a):
        if trial == 2:
            raise KeyboardInterrupt
        return real(cfg, rig, shape, trial, *a)

    monkeypatch.setattr(run, "run_trial", interrupted)
    with pytest.raises(KeyboardInterrupt):
        evaluate(cfg_for(tmp_path, over, "cut"))
    cut = pd.read_csv(tmp_path / "cut/trials.csv")
    assert list(cut.trial) == [0, 1]  # the finished trials, on disk
    assert pd.read_csv(tmp_path / "cut/summary.csv").trials[0] == 2
    with pytest.raises(ValueError, match="resume=true"):
        evaluate(cfg_for(tmp_path, over, "cut"))  # never overwrites finished trials
    monkeypatch.setattr(run, "run_trial", real)
    evaluate(cfg_for(tmp_path, [*over, "resume=true"], "cut"))
    a, b = (pd.read_csv(tmp_path / n / "trials.csv") for n in ("whole", "cut"))
    cols = ["trial", "seed", "success", "steps", "end_pos_err_mm", "end_rot_err_deg"]
    pd.testing.assert_frame_equal(a[cols], b[cols])


def test_config_values_that_would_divide_by_zero_are_refused(tmp_path, cfg_for):
    for bad, key in [("trials=0", "trials"), ("orientations=0", "orientations"),
                     ("planning.substep=0", "substep"), ("planning.temperature=0",
                                                         "temperature"),
                     ("planning.min_length=0.06", "min_length"), ("goal.pos=-0.01", "goal"),
                     ("contacts=0", "contacts")]:
        with pytest.raises(ValueError, match=key):
            evaluate(cfg_for(tmp_path, [bad, "trials=1" if key != "trials" else bad,
                                        "only=[hex]"], f"bad_{key}"))


def test_resume_drops_a_row_cut_mid_write(tmp_path, cfg_for):
    evaluate(cfg_for(tmp_path, ["trials=3", "only=[hex]", "task=rotation"]))
    path = tmp_path / "run/trials.csv"
    whole = pd.read_csv(path)
    text = path.read_text()
    path.write_text(text[: text.rstrip("\n").rfind("\n") + 1] + "hex,rota")  # cut row
    evaluate(cfg_for(tmp_path, ["trials=3", "only=[hex]", "task=rotation", "resume=true"]))
    again = pd.read_csv(path)
    pd.testing.assert_frame_equal(whole[["trial", "steps"]], again[["trial", "steps"]])


def test_a_second_evaluation_on_the_same_output_is_refused(tmp_path, cfg_for):
    from pushaff.core.lock import OutputLock

    cfg = cfg_for(tmp_path, ["trials=1", "only=[hex]"])
    with OutputLock(tmp_path / "run", what="evaluation"):  # another run holds it
        with pytest.raises(ValueError, match="in use by another writer"):
            evaluate(cfg)
    assert not (tmp_path / "run/trials.csv").exists()
    evaluate(cfg)  # released: runs
    assert len(pd.read_csv(tmp_path / "run/trials.csv")) == 1


def test_compare_finds_identical_and_changed_trials(tmp_path, cfg_for):
    from evaluation.compare import compare

    over = ["trials=2", "only=[hex]", "task=rotation"]
    evaluate(cfg_for(tmp_path, over, "a/run"))
    evaluate(cfg_for(tmp_path, over, "b/run"))
    assert compare(tmp_path / "a", tmp_path / "b") == (2, [])
    t = pd.read_csv(tmp_path / "b/run/trials.csv")
    t.loc[1, "steps"] += 1
    t.to_csv(tmp_path / "b/run/trials.csv", index=False)
    n, lines = compare(tmp_path / "a", tmp_path / "b")
    assert n == 2 and lines == ["DIFF run/trials.csv: steps: 1"]


def test_resume_after_a_kill_while_the_header_was_written(tmp_path, cfg_for):
    (tmp_path / "run").mkdir()
    (tmp_path / "run/trials.csv").write_text("object,task,plan")  # cut, no newline
    evaluate(cfg_for(tmp_path, ["trials=2", "only=[hex]", "task=rotation", "resume=true"]))
    assert list(pd.read_csv(tmp_path / "run/trials.csv").trial) == [0, 1]
