"""The rig group from config to object: `_target_` nodes with the simulator's settings
nested under `world` (a SimConfig), a mistyped key named at startup, user overrides
reaching the objects, the pusher radius from one key, and each default in one place."""

import inspect
import re

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import DictConfig, OmegaConf

from pushaff.core.config import check_targets, locate
from pushaff.core.errors import ConfigError
from pushaff.core.paths import PROJECT_ROOT
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.sim import SimConfig

CONF = PROJECT_ROOT / "conf"
FINE_TUNED = "pushaff/assets/checkpoints/segmentation_sim_real.pt"
PLAIN = "pushaff/assets/checkpoints/segmentation.pt"


def composed(primary: str, *overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        cfg = compose(primary, overrides=["output_dir=unused", *overrides])
    check_targets(cfg)  # as every Hydra entry point does before any work
    return cfg


@pytest.mark.parametrize("override, named", [
    ("+rig.world.time_stpe=0.01", r"rig\.world\.time_stpe: .*did you mean 'time_step'"),
    ("+rig.retrcat=false", r"rig\.retrcat: .*SimRig.*did you mean 'retract'"),
    ("+rig.reload=true", None),  # a known key the yaml leaves to its default passes
])
def test_a_mistyped_rig_key_fails_at_startup_naming_it(override, named):
    if named is None:
        composed("eval", "rig=sim_real", override)
        return
    with pytest.raises(ConfigError, match=named):
        composed("eval", "rig=sim", override)


def test_a_mistyped_world_key_fails_in_datagen_and_under_hardware_sim():
    with pytest.raises(ConfigError, match=r"sim\.world\.n_fet: .*did you mean 'n_feet'"):
        composed("datagen", "+sim.world.n_fet=9")
    with pytest.raises(ConfigError, match=r"rig\.sim\.world\.camera_fv: .*'camera_fov'"):
        composed("eval", "rig=hardware_sim", "+rig.sim.world.camera_fv=30")


def test_a_user_override_of_a_sim_setting_reaches_sim_config():
    from datagen.generate import sim_config
    from pushaff.agent.build import make_rig

    cfg = composed("eval", "rig=sim_real", "+rig.world.time_step=0.005",
                   "rig.world.camera_fov=25", "rig.realism.only=pressure")
    with make_rig(cfg.rig) as rig:
        assert rig.cfg.time_step == 0.005 and rig.cfg.camera_fov == 25.0
        assert rig.world.cfg.time_step == 0.005  # the world it simulates
        assert rig.cfg.pressure == "mass"  # the realism knob's world field, on top
        assert rig.cfg.camera_target == (0.08, 0.0)  # sim.yaml's, through sim_shifted
        assert rig.cfg.table_texture == "noise"  # sim_shifted's look
    assert sim_config(composed("datagen", "+sim.world.solver_iterations=10")
                      ).solver_iterations == 10
    assert sim_config(composed("datagen")).push_speed == 0.04  # datagen.yaml's own
    with make_rig(composed("eval", "rig=hardware_sim", "estimation=ekf",
                           "+rig.sim.world.light_ambient=0.3").rig) as rig:
        assert rig.arm.bench.world.cfg.light_ambient == 0.3


def test_hardware_sim_refuses_a_world_push_speed_other_than_its_arms():
    from pushaff.agent.build import make_rig

    with pytest.raises(ConfigError, match=r"rig\.sim\.world\.push_speed=0\.03: .*rig\.push_"):
        make_rig(composed("eval", "rig=hardware_sim", "estimation=ekf",
                          "+rig.sim.world.push_speed=0.03").rig)


@pytest.mark.parametrize("rig", ["analytic", "sim", "sim_real", "hardware_sim"])
def test_the_pusher_radius_override_reaches_the_rig_planner_and_estimator(rig, test_shapes):
    from datagen.generate import sim_config
    from pushaff.agent.build import build_controller, build_planner, make_rig
    from pushaff.perception.pipeline import make_perception

    assert composed("eval").planning.pusher_radius == PUSHER_RADIUS  # conf = code
    cfg = composed("eval", f"rig={rig}", "estimation=ekf", "perception=oracle",
                   "planning.pusher_radius=0.006")
    shape = test_shapes["tri1"]
    with make_rig(cfg.rig) as r:
        assert r.pusher_radius == 0.006
        world = getattr(r, "cfg", None) or getattr(getattr(r, "arm", None), "bench", None)
        if world is not None:  # the simulated pusher itself
            world = world if isinstance(world, SimConfig) else world.world.cfg
            assert world.pusher_radius == 0.006
    planner = build_planner(cfg, shape, np.random.default_rng(0))
    assert planner.cfg.pusher_radius == 0.006
    perception = make_perception(cfg.perception)  # oracle: no nets to load
    ctl = build_controller(cfg, shape, np.random.default_rng(0), perception=perception)
    assert ctl.estimator.radius == 0.006
    assert sim_config(composed("datagen", "planning.pusher_radius=0.006")
                      ).pusher_radius == 0.006


@pytest.mark.parametrize("overrides, checkpoint", [
    (["rig=sim"], PLAIN),
    (["rig=sim_real"], FINE_TUNED),
    (["rig=sim_real_v1"], FINE_TUNED),
    (["rig=hardware_sim", "+rig@rig.sim=sim_real"], FINE_TUNED),
    (["rig=hardware_sim"], PLAIN),
    (["rig=sim_real", f"perception.segmentation={PLAIN}"], PLAIN),
])
def test_the_segmentation_checkpoint_is_perceptions_by_the_rigs_look(overrides, checkpoint):
    cfg = composed("eval", "estimation=ekf", "perception=cnn", *overrides)
    assert cfg.perception.segmentation == checkpoint
    assert "segmentation" not in cfg.rig and "segmentation" not in (cfg.rig.get("sim") or {})
    assert composed("replay").perception.segmentation == PLAIN  # no rig: the plain one


# ---- each default in one place --------------------------------------------------------------
def _defaults(target) -> dict:
    return {k: p.default for k, p in inspect.signature(target).parameters.items()
            if p.default is not inspect.Parameter.empty}


def _read_by_interpolation() -> set[str]:
    """The `world` keys another config interpolates (${...rig.world.<key>...}): stated for
    it."""
    text = "".join(p.read_text() for p in CONF.rglob("*.yaml"))
    return set(re.findall(r"(?:\$\{|oc\.select:)rig\.world\.(\w+)", text))


def _restated(node: DictConfig, target, where: str, exempt=frozenset()) -> list[str]:
    defaults = _defaults(target)
    out = []
    for key in node:
        if key in exempt or key not in defaults or node._get_node(key)._is_interpolation():
            continue
        value = node._get_node(key)
        value = value._value() if not OmegaConf.is_config(value) else value
        if OmegaConf.is_config(value):
            value = OmegaConf.to_container(value, resolve=False)
        default = defaults[key]
        if isinstance(default, tuple) and isinstance(value, list):
            value = tuple(value)
        if value == default and type(value) is type(default):
            out.append(f"{where}.{key}: {value!r}")
    return out


def _nodes(cfg, where=""):
    """(path, node) of every mapping in a raw yaml."""
    if isinstance(cfg, DictConfig):
        yield where, cfg
        for key in cfg:
            child = cfg._get_node(key)
            if isinstance(child, DictConfig) and not child._is_interpolation():
                yield from _nodes(child, f"{where}.{key}" if where else str(key))


def test_no_rig_or_world_yaml_restates_a_default_of_its_class():
    """SimConfig (and each rig's class or builder) holds the defaults; a yaml states what
    differs, or what another config interpolates (planning.approach: the world's
    clearance)."""
    exempt = _read_by_interpolation()
    assert exempt == {"clearance"}
    files = [*sorted((CONF / "rig").glob("*.yaml")), CONF / "datagen.yaml",
             CONF / "real_pushes.yaml"]
    found = []
    for path in files:
        for where, node in _nodes(OmegaConf.load(path)):
            name = f"{path.name}:{where or '(top)'}"
            if where.endswith("world"):
                found += _restated(node, SimConfig, name, exempt)
            elif "_target_" in node:
                found += _restated(node, locate(str(node._target_)), name)
    assert not found, found


def test_the_restated_default_check_catches_one():
    node = OmegaConf.create({"time_step": 1.0 / 120.0, "camera_fov": 20.0,
                             "camera_target": [0.0, 0.0], "pusher_radius": "${x}"})
    assert _restated(node, SimConfig, "w") == ["w.time_step: 0.008333333333333333",
                                               "w.camera_target: (0.0, 0.0)"]
