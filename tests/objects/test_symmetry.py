"""Rotational symmetry from the first view (pushaff.perception.orientation.symmetry_order) and the
position-only task of an object whose orientation cannot be seen."""

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from pushaff.agent.controller import Region
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape, rasterise
from pushaff.perception.config import PerceptionConfig
from pushaff.perception.orientation import symmetry_order
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def symmetric():
    return load_object_set(OmegaConf.load(ROOT / "conf/objects/symmetric.yaml").shapes)


@pytest.mark.parametrize("theta", [0.0, 0.37, 2.0])
def test_symmetry_orders(test_shapes, symmetric, theta):
    rect = Shape("rect", [[-0.06, -0.03], [0.06, -0.03], [0.06, 0.03], [-0.06, 0.03]])
    expected = {"disc": 0, "eqtri": 3, "hex": 6, "tri1": 1, "rect": 2,
                "butter": 2}  # butter's outline is exactly symmetric under a half turn
    shapes = {**test_shapes, **symmetric, "rect": rect}
    got = {n: symmetry_order(rasterise(shapes[n], theta=theta)[..., 0]) for n in expected}
    assert got == expected


def test_no_continuous_symmetry_below_a_fine_polygon():
    # a regular octagon is not a disc: its orientation is visible (order 8)
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    octagon = Shape("oct", 0.05 * np.c_[np.cos(a), np.sin(a)])
    assert symmetry_order(rasterise(octagon, theta=0.37)[..., 0]) == 8
    assert symmetry_order(rasterise(octagon, theta=0.37)[..., 0],
                          PerceptionConfig(max_order=6)) == 4  # 8 not looked for


def test_position_only_region():
    full, pos_only = Region(0.0075, 5.0), Region(0.0075, 5.0, rotation=False)
    at = np.array([0.003, 0.0, 1.0])  # 3 mm, 57 degrees off
    assert not full.reached(at, np.zeros(3)) and pos_only.reached(at, np.zeros(3))
    assert not pos_only.reached(np.array([0.009, 0.0, 0.0]), np.zeros(3))


def test_disc_trial_is_judged_on_position(tmp_path, cfg_for):
    from evaluation.run import evaluate

    cfg = cfg_for(tmp_path, ["rig=sim", "estimation=ekf", "perception=oracle", "trials=2",
                             "objects=symmetric", "only=[disc,eqtri]", "task=mixed",
                             "contacts=3"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv").set_index("object")
    assert t.loc["disc", "rot_observable"].tolist() == [0, 0]
    assert t.loc["eqtri", "rot_observable"].tolist() == [1, 1]
    assert t.true_success.all()
    assert (t.end_pos_err_mm < 7.5).all()
    ok_rot = t.loc["eqtri", "end_rot_err_deg"] < 5.0
    assert ok_rot.all()  # the observable one is judged on its rotation too


def test_disc_rotation_task_is_reached_where_it_starts(tmp_path, cfg_for):
    """Turning a disc is not a task perception can judge: position-only, it starts at
    its goal (a 29 degree turn counted as a success on position)."""
    from evaluation.run import evaluate

    cfg = cfg_for(tmp_path, ["rig=sim", "estimation=ekf", "perception=oracle", "trials=1",
                             "objects=symmetric", "only=[disc]", "task=rotation"])
    evaluate(cfg)
    t = pd.read_csv(tmp_path / "run/trials.csv")
    assert t.steps[0] == 0 and t.true_success[0] == 1 and t.rot_observable[0] == 0
    assert t.end_rot_err_deg[0] > 25
