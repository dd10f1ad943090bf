"""The estimation, planner and stall groups are built by their `_target_`: a mistyped key
or target fails when the config is composed, naming it; each default is written once;
the interfaces the controller relies on are enforced."""

import dataclasses

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from pushaff.agent.build import build_estimator, build_planner, progress_config
from pushaff.agent.progress import ProgressConfig
from pushaff.core.config import check_targets, conf_defaults
from pushaff.core.errors import ConfigError
from pushaff.estimation.ekf import EKFConfig
from pushaff.estimation.estimators import Estimator, PoseSensorEKF
from pushaff.estimation.mhe import MHEConfig
from pushaff.estimation.mhe_estimators import PoseSensorMHE
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.planning.planner import OPTIMISERS, PROPOSALS, ContactPlanner, PlannerConfig
from tests.conftest import ROOT


def eval_cfg(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("eval", overrides=list(overrides))


@pytest.mark.parametrize("override, named, near", [
    ("+estimation.ekf.q_poss=1", r"estimation\.ekf\.q_poss", "q_pos"),
    ("+estimation.windw=3", r"estimation\.windw", None),
    ("+planner.proposl=eq1", r"planner\.proposl", "proposal"),
    ("+stall.patiense=2", r"stall\.patiense", "patience"),
])
def test_a_mistyped_key_fails_at_startup_naming_it(override, named, near):
    group = "estimation=mhe" if "windw" in override else "estimation=ekf"
    cfg = eval_cfg(group, override)
    hint = f".*did you mean '{near}'" if near else ""
    with pytest.raises(ConfigError, match=named + ": not a key of" + hint):
        check_targets(cfg)
    check_targets(eval_cfg(group))  # the option as written passes


def test_an_unknown_target_fails_with_a_clear_message():
    cfg = eval_cfg("estimation=ekf", "estimation._target_=pushaff.agent.build.kalman")
    with pytest.raises(ConfigError, match="'pushaff.agent.build.kalman' names nothing"):
        check_targets(cfg)
    # the builders say so too, not Hydra's wrapped ImportError
    with pytest.raises(ConfigError, match="names nothing importable"):
        build_estimator(cfg.estimation, None, PUSHER_RADIUS)
    bad = eval_cfg("planner._target_=pushaff.planning.planner.NoPlanner")
    with pytest.raises(ConfigError, match="NoPlanner' names nothing importable"):
        build_planner(bad, None, np.random.default_rng(0))


def test_the_builders_checks_stay_config_errors(test_shapes):
    cfg = eval_cfg("estimation=ground_truth")
    with pytest.raises(ConfigError, match="perception in the loop needs"):
        build_estimator(cfg.estimation, test_shapes["tri1"], PUSHER_RADIUS, perception=object(),
                        truth=lambda: None)
    with pytest.raises(ConfigError, match="rig.hide_truth=true withholds"):
        build_estimator(cfg.estimation, test_shapes["tri1"], PUSHER_RADIUS, truth=lambda: None,
                        hide_truth=True)
    # a nested target's own check comes out as itself (not as InstantiationException)
    with pytest.raises(ConfigError, match=r"estimation\.ekf\.substep"):
        build_estimator(eval_cfg("estimation=ekf", "estimation.ekf.substep=0").estimation,
                        test_shapes["tri1"], PUSHER_RADIUS)
    with pytest.raises(ConfigError, match=r"stall\.min_gain"):
        progress_config(eval_cfg("stall.min_gain=1.5"))


def test_groups_build_what_their_targets_name(test_shapes):
    shape = test_shapes["tri1"]
    ekf = build_estimator(eval_cfg("estimation=fixed_com").estimation, shape, PUSHER_RADIUS)
    assert type(ekf) is PoseSensorEKF and ekf.ekf_cfg.estimate_com is False
    mhe = build_estimator(eval_cfg("estimation=mhe", "seed=7").estimation, shape, PUSHER_RADIUS)
    assert type(mhe) is PoseSensorMHE and mhe.mhe_cfg.seed == 7
    assert not isinstance(mhe, PoseSensorEKF)  # it holds a PushMHE, it is no EKF estimator
    planner = build_planner(eval_cfg("planner=geo", "contacts=4"), shape,
                            np.random.default_rng(0))
    assert isinstance(planner, ContactPlanner) and planner.cfg.contacts == 4
    assert (type(planner.proposal), type(planner.optimiser)) == (
        PROPOSALS["geometric"], OPTIMISERS["rollout"])
    assert progress_config(eval_cfg("stall.boost=5")).boost == 5


def _stated_twice(cls, file, key):
    """Fields of `cls` with a default that the yaml node states too, and fields without one
    that it does not state."""
    stated = set(conf_defaults(file, key))
    defaulted = {f.name for f in dataclasses.fields(cls)
                 if f.default is not dataclasses.MISSING
                 or f.default_factory is not dataclasses.MISSING}
    required = {f.name for f in dataclasses.fields(cls)} - defaulted
    return stated & defaulted, required - stated - {"seed"}


@pytest.mark.parametrize("cls, file, key", [
    (EKFConfig, "estimation/ekf.yaml", "ekf"),
    (MHEConfig, "estimation/mhe.yaml", "mhe"),
    (ProgressConfig, "eval.yaml", "stall"),
])
def test_each_default_is_written_in_one_place(cls, file, key):
    twice, missing = _stated_twice(cls, file, key)
    assert not twice, f"{cls.__name__} and conf/{file} both state {sorted(twice)}"
    assert not missing, f"conf/{file} lacks {sorted(missing)}"
    cls.from_conf()  # the yaml's settings make a whole config


@pytest.mark.parametrize("method", ["ana", "ana_direct", "geo", "lrn", "lrn_direct", "rdn"])
def test_a_methods_parts_are_written_only_in_its_yaml(method):
    fields = {f.name: f for f in dataclasses.fields(PlannerConfig)}
    for key in ("method", "proposal", "optimiser"):
        assert fields[key].default is dataclasses.MISSING, key
    d = conf_defaults(f"planner/{method}.yaml", "")
    cfg = PlannerConfig.from_conf(method)
    assert (cfg.method, cfg.proposal, cfg.optimiser) == (d["method"], d["proposal"],
                                                        d["optimiser"])


def test_the_estimator_abc_refuses_a_subclass_missing_a_method():
    class NoState(Estimator):
        def start(self, obs):
            pass

        def step(self, result, obs):
            pass

    with pytest.raises(TypeError, match="abstract.*state"):
        NoState()

    class Complete(NoState):
        @property
        def state(self):
            return None

    assert Complete().covariance is None and Complete().rot_observable
