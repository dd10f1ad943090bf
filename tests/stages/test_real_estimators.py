"""The EKF and MHE over real pushes in sequence (evaluation.real_estimators): the frame of
an offset prior, the COM they reach on the shared butter pushes from a prior 2 cm off the
centroid, and the run's config errors."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from evaluation.real_estimators import (
    pose_sensor_noise,
    prior_offsets,
    run,
    run_sequence,
    shifted,
    to_shifted,
)
from evaluation.real_models import Params, make_case, predict_rollout
from evaluation.real_pushes import errors
from pushaff.core.errors import ConfigError
from pushaff.data.mitpush import TIP_RADIUS, mit_shapes, read_pushes
from pushaff.dynamics.quasistatic import rollout
from tests.conftest import REAL_PUSHES, needs_real_pushes

ROOT = Path(__file__).resolve().parents[2]


def stage_cfg(tmp_path, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("real_estimators", overrides=[f"data={REAL_PUSHES}", *overrides])
    with open_dict(cfg):
        cfg.output_dir = str(tmp_path)
    return cfg


@pytest.fixture(scope="module")
def butter_cases():
    """Butter's pushes in the run's first order (orders=1, seed 0)."""
    pushes, _ = read_pushes(REAL_PUSHES / "abs/butter", mit_shapes())
    cases = sorted((make_case(p) for p in pushes), key=lambda c: c.push.path.name)
    return [cases[i] for i in np.random.default_rng(0).permutation(len(cases))[:11]]


def test_an_offset_frame_moves_the_object_as_the_object_frame_does():
    shape = mit_shapes()["butter"]
    offset = np.array([0.02, -0.01])
    pose = np.array([0.3, -0.1, 0.7])
    start, u = np.array([[0.3, -0.2]]), np.array([[0.0, 0.05]])
    com = np.array([0.004, 0.01])
    a = rollout(shape, pose, com, 0.04, 0.3, start, u, radius=TIP_RADIUS)
    b = rollout(shifted(shape, offset), to_shifted(pose, offset), com - offset, 0.04, 0.3,
                start, u, radius=TIP_RADIUS)
    moved = np.linalg.norm(a.poses[0, -1, :2] - pose[:2])
    assert moved > 0.01  # the push moves it, so the comparison means something
    np.testing.assert_allclose(b.poses[0, -1], to_shifted(a.poses[0, -1], offset), atol=1e-9)


@needs_real_pushes
@pytest.mark.parametrize("kind", ["mhe", "ekf"])
def test_estimate_from_an_offset_prior_moves_to_the_centroid(butter_cases, kind, tmp_path):
    """Butter from a prior 20 mm off the centroid, Vicon as recorded: measured MHE 2.2 mm
    and EKF 1.9 mm from the centroid after 10 pushes; the bound leaves room."""
    cfg = stage_cfg(tmp_path)
    shape = butter_cases[0].shape
    rows = run_sequence(butter_cases, kind, shape.centroid + [0.0, 0.02],
                        pose_sensor_noise("none"), cfg, 0, 10)
    assert len(rows) == 11 and rows[0]["com_err_mm"] == pytest.approx(20.0)
    assert rows[10]["com_err_mm"] < 8.0
    # what it learnt predicts the later pushes better than the prior it started from
    late = rows[5:]
    assert (np.mean([r["next_pos_estimate_mm"] for r in late])
            < np.mean([r["next_pos_prior_mm"] for r in late]))


def test_config_errors(tmp_path):
    shape = mit_shapes()["rect1"]
    with pytest.raises(ConfigError, match="not at least 2 mm inside"):
        prior_offsets(stage_cfg(tmp_path, "priors=[[50,0]]"), shape)
    with pytest.raises(ConfigError, match="is not \\[dx, dy\\]"):
        prior_offsets(stage_cfg(tmp_path, "priors=[[5,0,0]]"), shape)
    with pytest.raises(ConfigError, match="no rig config"):
        pose_sensor_noise("camera")
    assert pose_sensor_noise("analytic") == pytest.approx((0.002, np.radians(1.0)))
    with pytest.raises(ConfigError, match="choose from"):
        run(stage_cfg(tmp_path, "estimators=[ukf]"))


@needs_real_pushes
def test_run_writes_one_row_per_push_and_scores_next_pushes_as_real_pushes(tmp_path):
    cfg = stage_cfg(tmp_path, f"data={REAL_PUSHES / 'abs/ellip1'}", "estimators=[ekf]", "orders=2",
                    "pushes=2", "priors=[[0,0],[0,15]]", "noise=[none]")
    run(cfg)
    table = pd.read_csv(tmp_path / "estimates.csv")
    assert len(table) == 2 * 2 * 3  # orders x priors x (0, 1, 2 pushes fed)
    assert (tmp_path / "report.md").read_text().count("| ekf | none |") >= 4
    start = table[table.pushes == 0]
    assert sorted(start.com_err_mm.round(6)) == [0.0, 0.0, 15.0, 15.0]
    # the nominal prediction of a next push is evaluation.real_pushes' nominal rollout
    pushes, _ = read_pushes(REAL_PUSHES / "abs/ellip1", mit_shapes())
    cases = {p.path.name: make_case(p) for p in pushes}
    row = table[table.pushes == 1].iloc[0]
    pos, _ = errors(predict_rollout(cases[row.next_file], Params(), 0.001),
                    cases[row.next_file])
    assert row.next_pos_nominal_mm == pytest.approx(pos[-1], rel=1e-9)
    # the two orders differ (seeded permutations)
    assert table[(table.order == 0)].next_file.iloc[0] != table[
        (table.order == 1)].next_file.iloc[0]


@needs_real_pushes
def test_the_done_line_counts_every_object_s_pushes(tmp_path):
    """Two objects in one run: the line counts the pushes of both, not the last one's."""
    cfg = stage_cfg(tmp_path, f"data={REAL_PUSHES / 'abs'}", "estimators=[ekf]", "orders=1",
                    "pushes=2", "priors=[[0,0],[0,15]]", "noise=[none]")
    line = run(cfg)
    n = sum(len(read_pushes(REAL_PUSHES / "abs" / o, mit_shapes())[0])
            for o in ("butter", "ellip1"))
    assert line.startswith(f"{n} pushes read, ")
    assert set(pd.read_csv(tmp_path / "estimates.csv").object) == {"butter", "ellip1"}
