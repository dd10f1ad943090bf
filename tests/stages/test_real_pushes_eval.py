"""evaluation.real_pushes on the shared real pushes: the rollout's accuracy (it must not
fall behind the nominal figure measured when the stage was made), the identification,
and a directory of bad files."""

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from evaluation.real_fit import fit_params, trajectory_loss
from evaluation.real_models import Params, make_case, rollout_many
from evaluation.real_pushes import COLUMNS, run
from pushaff.data.mitpush import mit_shapes, read_pushes
from tests.conftest import REAL_PUSHES, needs_real_pushes
from tests.data.test_real_pushes import JSON_PUSH

ROOT = Path(__file__).resolve().parents[2]
pytestmark = needs_real_pushes
# The nominal rollout's median end error on the shared pushes, measured with
# `python -m evaluation.real_pushes data=../shared/data/mit_push_real` (2.77 mm, 4.28 deg)
NOMINAL_MEDIAN = (2.8, 4.3)


def stage_cfg(tmp_path, overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("real_pushes", overrides=overrides)
    with open_dict(cfg):
        cfg.output_dir = str(tmp_path / "out")
    return cfg


def test_rollout_is_no_worse_than_the_nominal_figure(tmp_path):
    run(stage_cfg(tmp_path, [f"data={REAL_PUSHES}", "models=[rollout,static]"]))
    t = pd.read_csv(tmp_path / "out/pushes.csv")
    assert list(t.columns[: len(COLUMNS)]) == COLUMNS
    roll = t[(t.model == "rollout") & t.error.isna()]
    assert len(roll) >= 70
    assert roll.end_pos_err_mm.median() <= NOMINAL_MEDIAN[0]
    assert roll.end_rot_err_deg.median() <= NOMINAL_MEDIAN[1]
    # the objects really move: the static reference is far worse
    static = t[(t.model == "static") & t.error.isna()]
    assert static.end_pos_err_mm.median() > 5 * roll.end_pos_err_mm.median()
    assert (tmp_path / "out/report.md").read_text().count("| rollout | nominal |") >= 2


def test_fit_recovers_known_parameters_from_trajectories():
    """Real starts and tip paths of ellip1, the poses replaced by the rollout's under
    known parameters: the fit from the nominal ones finds them again."""
    shapes = mit_shapes()
    pushes, _ = read_pushes(REAL_PUSHES / "abs/ellip1", shapes)
    cases = [make_case(p) for p in pushes]
    shape = cases[0].shape
    truth = Params(0.5, 0.7, tuple(shape.centroid + [0.008, -0.004]))
    for c, pred in zip(cases, rollout_many(cases, truth, 0.002)):
        c.measured = pred
    nominal = Params()
    assert trajectory_loss(cases, nominal, 0.002) > 1.0
    fit = fit_params(cases, nominal, 0.002, maxiter=200)
    assert trajectory_loss(cases, fit, 0.002) < 0.3
    assert np.linalg.norm(np.subtract(fit.com, truth.com)) < 0.003
    assert abs(fit.mu - truth.mu) < 0.15 and abs(fit.l_scale - truth.l_scale) < 0.15


def test_bad_files_are_named_in_the_error_column(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    good = data / Path(JSON_PUSH).name
    shutil.copy(REAL_PUSHES / JSON_PUSH, good)
    corrupt = data / good.name.replace("t=0.000", "t=0.001").replace(".json", ".h5")
    corrupt.write_bytes(np.random.default_rng(0).bytes(3000))
    empty = data / good.name.replace("t=0.000", "t=0.002")
    empty.write_bytes(b"")
    unknown = data / good.name.replace("shape=rect1", "shape=tri9")
    shutil.copy(good, unknown)
    run(stage_cfg(tmp_path, [f"data={data}", "models=[rollout,static]"]))
    t = pd.read_csv(tmp_path / "out/pushes.csv")
    t["error"] = t.error.fillna("")
    assert set(t.file) == {p.name for p in (good, corrupt, empty, unknown)}
    why = t.groupby("file").error.first()
    assert why[good.name] == ""
    assert "not a readable HDF5" in why[corrupt.name]
    assert "empty file" in why[empty.name]
    assert "unknown object 'tri9'" in why[unknown.name]
    assert t[t.file == good.name].end_pos_err_mm.astype(float).notna().all()


def test_mhe_identifier_recovers_known_parameters():
    """pushaff.estimation.mhe's fit over the 1 cm segments of real starts and tip paths whose poses
    are the rollout's under known parameters."""
    from evaluation.real_fit import fit_params_mhe
    from pushaff.core.config import conf_defaults

    pushes, _ = read_pushes(REAL_PUSHES / "abs/ellip1", mit_shapes())
    cases = [make_case(p) for p in pushes]
    shape = cases[0].shape
    truth = Params(0.5, 0.7, tuple(shape.centroid + [0.008, -0.004]))
    for c, pred in zip(cases, rollout_many(cases, truth, 0.002)):
        c.measured = pred
    mhe = conf_defaults("estimation/mhe.yaml", "mhe")
    fit = fit_params_mhe(cases, Params(), {**mhe, "seed": 0, "substep": 0.002})
    assert np.linalg.norm(np.subtract(fit.com, truth.com)) < 0.003
    assert abs(fit.mu - truth.mu) < 0.15 and abs(fit.l_scale - truth.l_scale) < 0.15


def test_record_writes_an_mcap_per_push_that_reads_back(tmp_path):
    """record=true: the measured outline, the tip, the force and the predicted outline
    over time; the logged end error is the one in pushes.csv."""
    from pushaff.logs import read_records

    data = tmp_path / "data"
    data.mkdir()
    shutil.copy(REAL_PUSHES / JSON_PUSH, data / Path(JSON_PUSH).name)
    run(stage_cfg(tmp_path, [f"data={data}", "models=[rollout,static]", "record=true"]))
    logs = list((tmp_path / "out/logs").glob("*.mcap"))
    assert [p.stem for p in logs] == [Path(JSON_PUSH).stem]
    records, complete = read_records(logs[0])
    assert complete
    topics = {r.topic for r in records}
    assert {"/tf", "/scene", "/pushaff/metrics", "/pushaff/summary"} <= topics
    ents = {e["id"] for r in records if r.topic == "/scene" for e in r.data["entities"]}
    assert {"object", "pusher", "force", "rollout_nominal", "static_nominal"} <= ents
    metrics = [r.data["values"] for r in records if r.topic == "/pushaff/metrics"]
    assert len(metrics) > 20 and max(m["force_N"] for m in metrics) > 0.5
    assert metrics[-1]["travel_mm"] == pytest.approx(50, abs=2)
    summary = next(r.data["summary"] for r in records if r.topic == "/pushaff/summary")
    t = pd.read_csv(tmp_path / "out/pushes.csv")
    want = t[(t.model == "rollout")].end_pos_err_mm.iloc[0]
    assert summary["rollout_nominal"]["end_pos_err_mm"] == pytest.approx(want, rel=1e-6)


def test_sim_calibration_finds_the_grid_point_that_made_the_poses():
    """Real starts and tip paths of two ellip1 pushes, the poses replaced by pybullet's
    at one grid point: the calibration picks that point, not the nominal one."""
    from datagen.settings import sim_config
    from evaluation.real_sim_fit import SimGrid, SimPoint

    cfg = stage_cfg(Path("/tmp"), [f"data={REAL_PUSHES}"])
    pushes, _ = read_pushes(REAL_PUSHES / "abs/ellip1", mit_shapes())
    cases = [make_case(p) for p in pushes if abs(p.name.angle) < 0.5][:2]
    grid = SimGrid(sim_config(cfg), {"ellip1": 0.8937}, dict(
        mu_pusher=[0.15, 0.5], mu_surface=[0.3], l_scale=[0.7, 1.0]))
    try:
        truth = SimPoint(0.5, 0.3, 0.7)
        for c in cases:
            c.measured = grid.predict(c, truth).copy()
        assert grid.fit(cases, SimPoint(0.25, 0.3, 1.0)) == truth
    finally:
        grid.close()


# The rollout identified per surface (pool=surface), held out, on the shared pushes,
# measured with `python -m evaluation.real_pushes data=../shared/data/mit_push_real
# fit=cv pool=surface` (2.48 mm, 2.14 deg)
SURFACE_MEDIAN = (2.5, 2.2)


def test_identified_rollout_is_no_worse_than_its_figure(tmp_path):
    run(stage_cfg(tmp_path, [f"data={REAL_PUSHES}", "models=[rollout]", "fit=cv", "pool=surface"]))
    t = pd.read_csv(tmp_path / "out/pushes.csv")
    ok = t[t.error.isna()]
    nominal, fitted = ok[ok.params == "nominal"], ok[ok.params == "identified"]
    assert len(fitted) == len(nominal) >= 70
    assert fitted.end_pos_err_mm.median() <= SURFACE_MEDIAN[0]
    assert fitted.end_rot_err_deg.median() <= SURFACE_MEDIAN[1]
    # each push was scored with a fit that did not see it
    assert set(fitted.fold) <= {f"fold{k}" for k in range(5)} | {"holdout"}


@pytest.mark.parametrize("overrides, match", [
    (["identifier=ekf"], "identifier='ekf'"),
    (["pool=object_set"], "pool='object_set'"),
    (["identifier=mhe", "pool=surface"], "one object at a time"),
])
def test_unknown_identifier_or_pool_is_a_config_error(tmp_path, overrides, match):
    from pushaff.core.errors import ConfigError

    with pytest.raises(ConfigError, match=match):
        run(stage_cfg(tmp_path, [f"data={REAL_PUSHES}", "fit=cv", *overrides]))


class _AnalyticalNet:
    """The analytical affordance map behind LearnedModel's interface (the net's stand-in)."""

    def __init__(self):
        self.maps = {}

    def __call__(self, shape):
        from pushaff.data.mitpush import TIP_RADIUS
        from pushaff.dynamics.affordance import AnalyticalAffordance

        if shape.name not in self.maps:
            self.maps[shape.name] = AnalyticalAffordance(shape, pusher_radius=TIP_RADIUS)
        return self.maps[shape.name]


def test_chained_learned_model_follows_the_rollout_and_starts_as_one_step():
    """lrn_rollout's machinery (nearest contact sample, angle interpolation, 1 cm steps)
    with the analytical map in place of the net stays near the rollout chained over 1 cm
    substeps, and its first centimetre is the one-step model's prediction."""
    from evaluation.real_models import LearnedModel, LearnedRollout

    pushes, _ = read_pushes(REAL_PUSHES / "abs/ellip1", mit_shapes())
    cases = [make_case(p) for p in pushes]
    chained, one = LearnedRollout(), LearnedModel()
    chained._net = one._net = _AnalyticalNet()
    rolled = rollout_many(cases, Params(), 0.01)
    gaps, scored = [], 0
    for c, r in zip(cases, rolled):
        try:
            got = chained(c, Params())
        except ValueError:  # more than 60 deg off the normal: not scored by either
            with pytest.raises(ValueError):
                one(c, Params())
            continue
        scored += 1
        assert np.array_equal(got[0], one(c, Params())[0])
        assert len(got) == len(c.marks)
        gaps.append(np.linalg.norm(got[-1, :2] - r[-1, :2]) * 1000)
    assert scored >= 8
    # the object moves tens of mm; the discretisation costs ~1 mm
    assert np.median(gaps) < 2.0, gaps
