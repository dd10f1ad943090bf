"""Replay evaluation: a rig=sim log replays to the online estimates exactly; bad logs are
reported by name and skipped while the others are replayed."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from evaluation.replay import replay
from evaluation.run import evaluate
from pushaff import logs
from pushaff.logs import read_episode
from pushaff.rig.base import Observation
from tests.conftest import ROOT


def compose_cfg(primary, overrides, out):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose(primary, overrides=["progress=false", *overrides])
    with open_dict(cfg):
        cfg.output_dir = str(out)
    return cfg


@pytest.fixture(scope="module")
def sim_logs(tmp_path_factory):
    """One short full-system episode on the pybullet rig (perception, EKF, ana k=3), its
    camera frames and the frames taken during its pushes logged."""
    out = tmp_path_factory.mktemp("sim_run")
    evaluate(compose_cfg("eval", ["rig=sim", "estimation=ekf", "contacts=3", "task=real_rig",
                                  "only=[hex]", "trials=1", "record=true"], out))
    return out / "logs"


def test_replay_reproduces_the_online_estimates_exactly(sim_logs, tmp_path):
    steps, episodes, skipped = replay(compose_cfg("replay", [f"logs={sim_logs}"], tmp_path))
    assert not skipped and len(episodes) == 1
    ep = read_episode(next(sim_logs.glob("*.mcap")))
    assert len(steps) == len(ep.steps) >= 2
    assert any(s.action.frames for s in ep.steps if s.action is not None)  # hex: tracked
    # the same inputs in the same order: the same numbers, bit for bit
    assert (steps.replay_vs_online == 0).all() and (steps.replay_cov_vs_online == 0).all()
    # the planner, given the trial's random stream, makes the logged choices
    planned = steps.dropna(subset=["plan_contact_dist_mm"])
    assert len(planned) == len(steps) - 1 and (planned.plan_contact_dist_mm == 0).all()
    np.testing.assert_array_equal(planned.plan_cost, planned.logged_cost)
    # errors against the logged truth, and each model's prediction of each push
    pushes = steps.dropna(subset=["rollout_pos_err_mm"])
    assert len(pushes) == len(steps) - 1 and (pushes.outcome == "truth").all()
    for m in ("one_step", "rollout", "lrn"):
        assert pushes[f"{m}_pos_err_mm"].between(0, 50).all()
    assert steps.est_pos_err_mm.between(0, 10).all()
    assert (tmp_path / "replay.csv").is_file() and (tmp_path / "replay.png").is_file()
    assert "Executed pushes" in (tmp_path / "report.md").read_text()
    # the replay log: originals and re-estimates side by side, same values
    rep = tmp_path / "logs" / "logs" / (next(sim_logs.glob("*.mcap")).stem + ".replay.mcap")
    recs, complete = logs.read_records(rep)
    online = [r.data["mean"] for r in recs if r.topic == "/pushaff/estimate"]
    again = [r.data["mean"] for r in recs if r.topic == "/replay/estimate"]
    assert complete and online == again and len(online) == len(steps)


def test_bad_logs_are_named_and_skipped(sim_logs, tmp_path, test_shapes, monkeypatch):
    good = next(sim_logs.glob("*.mcap"))
    bad = tmp_path / "bad"
    bad.mkdir()
    raw = good.read_bytes()
    (bad / "cut.mcap").write_bytes(raw[: len(raw) * 2 // 3])  # a crash mid-episode
    (bad / "random.mcap").write_bytes(np.random.default_rng(0).bytes(2000))
    shape = test_shapes["hex"]
    with logs.EpisodeRecorder(bad / "noframes.mcap", {}, shape, np.zeros(3)) as rec:
        rec.observation(Observation(time=0.0, pose=np.zeros(3)))  # no images, no sensor
    monkeypatch.setattr(logs.recorder, "FORMAT_VERSION", 7)
    with logs.EpisodeRecorder(bad / "v7.mcap", {}, shape, np.zeros(3)) as rec:
        rec.observation(Observation(time=0.0, pose=np.zeros(3)))
    monkeypatch.undo()
    steps, episodes, skipped = replay(compose_cfg(
        "replay", [f"logs=[{good},{bad}]", "write_mcap=false"], tmp_path / "out"))
    why = {s.split(": ")[0].rsplit("/", 1)[-1]: s for s in skipped}
    assert set(why) == {"random.mcap", "noframes.mcap", "v7.mcap"}
    assert "not a readable MCAP" in why["random.mcap"]
    assert "no camera frames" in why["noframes.mcap"]
    assert "log format version 7" in why["v7.mcap"]
    assert set(episodes.log) == {f"logs/{good.name}", "bad/cut.mcap"}  # cut: as far as it goes
    cut = steps[steps.log == "bad/cut.mcap"]
    assert 1 <= len(cut) < len(steps[steps.log == f"logs/{good.name}"])
    assert not cut.complete.any()
    report = (tmp_path / "out/report.md").read_text()
    assert "## Skipped" in report and "v7.mcap" in report
    assert pd.read_csv(tmp_path / "out/replay.csv").log.nunique() == 2


def test_cli_names_a_missing_log_directory(tmp_path):
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "evaluation.replay", f"logs={tmp_path}/none",
                        f"hydra.run.dir={tmp_path}/out"], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1] == (
        f"error: logs={tmp_path}/none: no such file or directory")


def test_a_sim_real_log_replays_with_the_checkpoint_it_was_recorded_with(tmp_path):
    """rig=hardware_sim over sim_real (the committed set's setting): the log names the
    fine-tuned segmentation and the start-frame goal; the replay takes both and reproduces
    the run; the default checkpoint (checkpoints=config) does not."""
    run = tmp_path / "run"
    evaluate(compose_cfg("eval", [
        "rig=hardware_sim", "+rig@rig.sim=sim_real", "objects=real_rig", "only=[butter]",
        "task=real_rig", "estimation=ekf", "contacts=3", "goal_frame=start", "trials=1",
        "record=true"], run))
    meta = read_episode(next((run / "logs").glob("*.mcap"))).metadata
    assert meta["segmentation"].endswith("segmentation_sim_real.pt")
    assert meta["goal_frame"] == "start" and len(meta["goal_delta"]) == 3
    steps, _, skipped = replay(compose_cfg("replay", [f"logs={run / 'logs'}",
                                                      "write_mcap=false"], tmp_path / "a"))
    assert not skipped and len(steps) >= 2 and (steps.replay_vs_online == 0).all()
    planned = steps.dropna(subset=["plan_contact_dist_mm"])
    assert len(planned) == len(steps) - 1 and (planned.plan_contact_dist_mm == 0).all()
    other, _, _ = replay(compose_cfg("replay", [f"logs={run / 'logs'}", "write_mcap=false",
                                                "checkpoints=config"], tmp_path / "b"))
    assert (other.replay_vs_online > 0).any()


def test_the_committed_symmetric_log_replays_to_its_online_estimates(tmp_path):
    """The hexagon of the logged rig set (symmetric: followed through the frames of each
    push) replays to the estimates it was recorded with; a log recorded by another version
    of the estimator would not (make sample-logs records the set again)."""
    log = ROOT / "pushaff/assets/logs/hardware_sim-sim/hex_real_rig_ana_k3_t000.mcap"
    steps, _, skipped = replay(compose_cfg("replay", [f"logs={log}", "write_mcap=false"],
                                           tmp_path))
    assert not skipped and len(steps) >= 2
    assert steps.replay_vs_online.max() < 1e-9
