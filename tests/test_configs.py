"""Every option of every config group composes and builds what it names.

The groups of a primary config are read from its defaults list (conf/<primary>.yaml) and
their options from conf/<group>/*.yaml, so a new option file is covered without an edit
here. Each primary config has one parametrised test and a class of builders, one
`build_<group>(cfg, node)` per group (`node`: the group's config where it is mounted, e.g.
cfg.sim for `rig@sim`); a group without a builder fails the test. To cover another primary
config (e.g. eval): a class `Eval` with its `build_<group>` functions and
`test_eval = config_test("eval", Eval)`.
"""

import tempfile
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pushaff.core.errors import ConfigError

ROOT = Path(__file__).resolve().parents[1]
CONF = ROOT / "conf"


def groups(primary: str) -> list[tuple[str, str]]:
    """(override key, group) of each config group in conf/<primary>.yaml's defaults,
    e.g. ("rig@sim", "rig")."""
    out = []
    for entry in OmegaConf.load(CONF / f"{primary}.yaml").get("defaults", []):
        if isinstance(entry, str) or not hasattr(entry, "keys"):
            continue  # _self_
        for key in entry:
            key = str(key).removeprefix("override ").removeprefix("optional ")
            out.append((key, key.split("@")[0]))
    return out


def options(group: str) -> list[str]:
    return sorted(p.stem for p in (CONF / group).glob("*.yaml"))


def is_global(group: str, option: str) -> bool:
    """The option file is `# @package _global_` (it sets top-level keys)."""
    head = (CONF / group / f"{option}.yaml").read_text().lstrip().splitlines()[:1]
    return bool(head) and head[0].replace(" ", "") == "#@package_global_"


def cases(primary: str) -> list:
    return [pytest.param(key, group, opt, id=f"{key}={opt}")
            for key, group in groups(primary) for opt in options(group)]


def compose_cfg(primary: str, *overrides):
    with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
        return compose(primary, overrides=list(overrides))


# options a primary config does not take, with the error building them gives
NOT_FOR = {
    # pybullet only: a sim rig config's world (hardware_sim nests one under `sim`)
    ("datagen", "rig@sim", "analytic"): (ConfigError, "datagen needs a pybullet world"),
    ("datagen", "rig@sim", "hardware"): (ConfigError, "datagen needs a pybullet world"),
    ("datagen", "rig@sim", "hardware_sim"): (ConfigError, "datagen needs a pybullet world"),
    # the real rig needs its calibration file (the rest of it: tests/hardware/test_hardware.py)
    ("eval", "rig", "hardware"): (FileNotFoundError, "calibration file not found"),
    # perception's pose of each frame: needs a camera rig (tests/stages/test_goal_sizes.py)
    ("eval", "estimation", "perceived"): (ConfigError, "needs perception"),
    # a policy's plans come from planner.target or the environment (tests/envs/test_envs.py)
    ("eval", "planner", "policy"): (ConfigError, r"needs \+planner\.policy\._target_"),
}


def config_test(primary: str, builders: type):
    """The parametrised test of `primary`: compose each option, build it."""

    @pytest.mark.parametrize("key, group, option", cases(primary))
    def test(key, group, option):
        cfg = compose_cfg(primary, f"{key}={option}", *getattr(builders, "overrides", ()))
        build = getattr(builders, f"build_{group}", None)
        assert build is not None, f"{builders.__name__}.build_{group} missing"
        node = cfg if is_global(group, option) else OmegaConf.select(cfg, key.split("@")[-1])
        assert node is not None, f"{primary}: {key}={option} composes to nothing"
        builders.option = option  # for builders of global packages (experiments)
        if (primary, key, option) in NOT_FOR:
            err, match = NOT_FOR[(primary, key, option)]
            with pytest.raises(err, match=match):
                build(cfg, node)
        else:
            build(cfg, node)

    return test


# ---- train.yaml ---------------------------------------------------------------------------
def tiny_batch(name: str, b: int = 2, s: int = 32) -> dict:
    g = torch.Generator().manual_seed(0)
    if name == "affordance":
        k = 3
        return dict(encoding=torch.rand(b, 5, s, s, generator=g), com=torch.zeros(b, 2),
                    rows=torch.randint(0, s, (b, k), generator=g),
                    cols=torch.randint(0, s, (b, k), generator=g),
                    target=0.01 * torch.randn(b, k, 10, 3, generator=g),
                    valid=torch.ones(b, k, dtype=torch.bool))
    if name == "segmentation":
        return dict(rgb=torch.randint(0, 256, (b, s, s, 3), dtype=torch.uint8, generator=g),
                    depth=torch.full((b, s, s), 1.5), mask=(torch.rand(b, s, s, generator=g)
                                                           > 0.8).float())
    if name == "shape":
        return dict(encoding=torch.rand(b, s, s, 3, generator=g),
                    target=torch.rand(b, 3, s, s, generator=g))
    if name == "pushnet":  # 2 sequences of 2 pushes of 106 x 128 masks (pushaff.planning.pushnet)
        t = 2
        img = (torch.rand(b, t, 1, 106, 128, generator=g) > 0.9).float()
        return dict(cur=img, goal=img.flip(-1), action=torch.rand(b, t, 4, generator=g),
                    target=torch.rand(b, t, 3, generator=g), com=torch.rand(b, t, 2, generator=g))
    raise KeyError(f"no tiny batch for model={name} (tests/test_configs.py tiny_batch)")


def fit_step(cfg) -> torch.optim.Optimizer:
    """The module and optimizer of `cfg` (training.train.build_module), one step on a tiny
    batch: returns the optimizer."""
    from training.train import build_module

    module = build_module(cfg)
    opt = module.configure_optimizers()
    assert isinstance(opt, torch.optim.Optimizer)
    before = [p.detach().clone() for p in module.parameters()]
    loss = module._loss(tiny_batch(cfg.model.name))[0]
    assert torch.isfinite(loss)
    loss.backward()
    opt.step()
    assert any(not torch.equal(a, p) for a, p in zip(before, module.parameters()))
    return opt


class Train:
    overrides = ("num_workers=0", "output_dir=unused")

    @staticmethod
    def build_model(cfg, node):
        fit_step(cfg)

    @staticmethod
    def build_optimizer(cfg, node):
        from hydra.utils import get_class

        opt = fit_step(cfg)
        assert type(opt) is get_class(node._target_)
        for k, v in node.items():
            if not str(k).startswith("_"):
                assert opt.defaults[k] == v, k

    @staticmethod
    def build_trainer(cfg, node):
        from training.train import trainer_kwargs

        with tempfile.TemporaryDirectory() as tmp:
            trainer = L.Trainer(logger=False, enable_checkpointing=False,
                                default_root_dir=tmp, **trainer_kwargs(cfg))
        assert trainer.max_epochs == node.max_epochs


test_train = config_test("train", Train)


# ---- datagen.yaml -------------------------------------------------------------------------
def build_samples(cfg):
    """What generate derives from the sample counts: the shard's indices, the splits and
    the layout of the file."""
    from datagen.generate import layout
    from datagen.settings import fingerprint, n_total, shard_indices, split_table

    idx = shard_indices(cfg)
    assert len(idx) == n_total(cfg) > 0
    counts = np.bincount(split_table(int(cfg.n_train), int(cfg.n_val), int(cfg.n_test)),
                         minlength=3)
    assert counts.tolist() == [int(cfg.n_train), int(cfg.n_val), int(cfg.n_test)]
    assert layout(cfg)["samples/contacts/point"][0] == (int(cfg.contacts.n), 2)
    assert len(fingerprint(cfg)) == 16


class Datagen:
    overrides = ("output_dir=unused",)

    @staticmethod
    def build_objects(cfg, node):
        from pushaff.core.paths import PROJECT_ROOT
        from pushaff.objects.sets import load_object_set

        assert load_object_set(node.shapes, PROJECT_ROOT)

    @staticmethod
    def build_rig(cfg, node):
        from datagen.settings import sim_config
        from pushaff.sim import SimWorld

        sc = sim_config(cfg)
        world = SimWorld(sc)
        try:
            img = world.render()
            assert img["rgb"].shape == (sc.image_height, sc.image_width, 3)
        finally:
            world.close()

    @staticmethod
    def build_scale(cfg, node):
        build_samples(cfg)

    @staticmethod
    def build_datagen_scale(cfg, node):
        build_samples(cfg)

    @staticmethod
    def build_dataset(cfg, node):  # dataset=pushnet (datagen.pushnet)
        from datagen.pushnet import layout

        build_samples(cfg)
        s = int(cfg.pushnet.steps)
        assert layout(cfg)["samples/pushnet/masks"][0] == (s + 1, 106, 128)


test_datagen = config_test("datagen", Datagen)


# ---- eval.yaml ----------------------------------------------------------------------------
def eval_shape(cfg):
    from pushaff.objects.sets import load_object_set

    shapes = load_object_set(cfg.objects.shapes)
    return shapes.get("tri1", next(iter(shapes.values())))


def placed_rig(cfg, shape):
    """An analytic rig (cheap) holding `shape`, for builders that need the truth."""
    from pushaff.objects.params import ObjectParams
    from pushaff.rig import Placement
    from pushaff.rig.analytic import AnalyticRig

    rig = AnalyticRig()
    obs = rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid),
                              sensor_rng=np.random.default_rng(0)))
    return rig, obs


class Eval:
    overrides = ("output_dir=unused",)

    @staticmethod
    def build_objects(cfg, node):
        from pushaff.objects.sets import load_object_set

        assert load_object_set(node.shapes)

    @staticmethod
    def build_planner(cfg, node):
        from pushaff.agent import build_planner
        from pushaff.dynamics.affordance import State

        shape = eval_shape(cfg)
        planner = build_planner(cfg, shape, np.random.default_rng(0))
        state = State(np.zeros(3), shape.centroid, shape.limit_surface_ratio(), 0.5)
        plan = planner.plan(state, np.array([0.05, 0.0, 0.2]))
        assert np.isfinite(plan.push).all() and np.linalg.norm(plan.push) > 0

    @staticmethod
    def build_task(cfg, node):
        from evaluation.run import trial_setup

        start, goal, *_ = trial_setup(cfg, eval_shape(cfg), 0)
        assert np.linalg.norm(goal - start) > 0 and int(node.max_steps) > 0

    @staticmethod
    def build_goal(cfg, node):
        from pushaff.agent import Region

        r = Region(float(node.pos), float(node.rot_deg))
        assert r.reached(np.zeros(3), np.zeros(3))

    @staticmethod
    def build_estimation(cfg, node):
        from pushaff.agent import Goal, build_estimator

        shape = eval_shape(cfg)
        rig, obs = placed_rig(cfg, shape)
        est = build_estimator(node, shape, float(cfg.planning.pusher_radius), truth=rig.truth)
        est.start(obs)
        assert est.state.pose.shape == (3,)
        assert Goal(np.zeros(3), frame="start").resolve(est).shape == (3,)

    @staticmethod
    def build_perception(cfg, node):
        from evaluation.run import perception_config
        from pushaff.perception.pipeline import Perception, make_perception

        per = make_perception(perception_config(cfg))
        # auto resolves to none with the default ground-truth estimation
        assert (per is None) == (node.name in ("none", "auto"))
        assert per is None or isinstance(per, Perception)

    @staticmethod
    def build_com(cfg, node):
        from evaluation.run import trial_setup

        shape = eval_shape(cfg)
        params = trial_setup(cfg, shape, 0)[2]
        assert shape.contains(np.asarray(params.com)[None])[0]

    @staticmethod
    def build_rig(cfg, node):
        from pushaff.agent.build import make_rig
        from pushaff.objects.params import ObjectParams
        from pushaff.rig import Placement

        shape = eval_shape(cfg)
        with make_rig(node) as rig:
            obs = rig.reset(Placement(shape, np.zeros(3), ObjectParams(shape.centroid)))
            assert obs.time == 0.0 and rig.truth().pose.shape == (3,)

    @staticmethod
    def build_scale(cfg, node):
        from evaluation.run import trial_ids

        assert len(trial_ids(cfg)) == int(cfg.trials) > 0

    @staticmethod
    def build_viz(cfg, node):
        from pushaff import logs

        if cfg.viz.name == "live":  # a free loopback port: the test starts no fixed server
            cfg.viz.port = 0
        opts = logs.recorder_options(cfg)
        assert (opts["live"] is not None) == (cfg.viz.name == "live") and (
            cfg.record or cfg.viz.name == "none")
        if opts["live"] is not None:
            logs.LIVE_VIEWS.pop(("127.0.0.1", 0)).close()

    @staticmethod
    def build_experiment(cfg, node):
        """Every value the sweep names is an option of its group; its first point builds."""
        params = OmegaConf.load(CONF / "experiment" / f"{Eval.option}.yaml").hydra.sweeper.params
        first = []
        for key, values in dict(params).items():
            vals = [v.strip() for v in str(values).split(",")]
            if (CONF / key).is_dir():
                missing = [v for v in vals if v not in options(key)]
                assert not missing, f"experiment sweeps {key}={missing}: no such option"
            first.append(f"{key}={vals[0]}")
        sub = compose_cfg("eval", *Eval.overrides, f"experiment={Eval.option}", *first)
        Eval.build_planner(sub, sub.planner)


test_eval = config_test("eval", Eval)


def test_every_group_is_covered():
    """The defaults lists name groups that exist, each with options."""
    for primary in ("train", "datagen", "eval"):
        for key, group in groups(primary):
            assert options(group), f"{primary}: {key} has no conf/{group}/*.yaml"


# ---- system presets (conf/system/) --------------------------------------------------------
# what each preset sets: these keys with these values, nothing else but the estimation and
# perception groups it selects
PRESETS = {
    "paper": {"estimation.name": "ekf", "planner.method": "ana", "perception.name": "cnn",
              "contacts": 3, "stop_sd": 0.0, "stall.replan": False, "stall.avoid": False,
              "stall.enabled": False, "planning.angles_deg": [-60.0, -30.0, 0.0, 30.0, 60.0]},
    "best": {"estimation.name": "mhe", "planner.method": "ana", "perception.name": "cnn",
             "contacts": 3, "stop_sd": 2.0, "stall.replan": True, "stall.avoid": True,
             "stall.enabled": False, "planning.angles_deg": [-10.0, 0.0, 10.0]},
}
FULL_SYSTEM_EXPERIMENTS = ("full_system", "real_rig_full_system")


def flat(cfg) -> dict:
    """Dotted path -> leaf value of a config (interpolations unresolved)."""
    out = {}

    def walk(node, path):
        if isinstance(node, dict) and node:
            for k, v in node.items():
                walk(v, f"{path}.{k}" if path else str(k))
        else:
            out[path] = node

    walk(OmegaConf.to_container(cfg, resolve=False), "")
    return out


def build_system(cfg, node):
    """The preset's full system on the camera rig: perception with its nets, then the
    estimator and the planner it names."""
    from evaluation.run import perception_config
    from pushaff.perception import Perception, make_perception

    sim = compose_cfg("eval", *Eval.overrides, f"system={Eval.option}", "rig=sim")
    assert isinstance(make_perception(perception_config(sim)), Perception)
    assert perception_config(sim).segmentation and perception_config(sim).shape
    Eval.build_estimation(sim, sim.estimation)
    Eval.build_planner(sim, sim.planner)


Eval.build_system = staticmethod(build_system)


@pytest.mark.parametrize("system", sorted(PRESETS))
def test_system_preset_sets_exactly_its_keys(system):
    assert options("system") == sorted(PRESETS)
    plain = flat(compose_cfg("eval", "rig=sim"))
    preset = flat(compose_cfg("eval", "rig=sim", f"system={system}"))
    for key, value in PRESETS[system].items():
        assert OmegaConf.select(compose_cfg("eval", f"system={system}"), key) == value, key
    changed = {k for k in plain.keys() | preset.keys() if plain.get(k) != preset.get(k)}
    stated = set(PRESETS[system])
    assert changed - stated, "the preset changes nothing"  # the estimation group's fields
    assert all(k in stated or k.split(".")[0] in ("estimation", "perception")
               for k in changed), sorted(changed - stated)


def test_plain_evaluation_has_no_system():
    cfg = compose_cfg("eval")
    assert (cfg.estimation.name, cfg.perception.name, cfg.contacts, cfg.stop_sd,
            cfg.stall.replan, cfg.stall.avoid) == ("ground_truth", "auto", 1, 0.0, True, True)


def test_command_line_and_experiment_over_a_system():
    """Command-line values win over the preset; an experiment keeps the preset's."""
    cfg = compose_cfg("eval", "system=best", "contacts=5", "stall.avoid=false")
    assert (cfg.contacts, cfg.stall.avoid, cfg.estimation.name) == (5, False, "mhe")
    for exp in FULL_SYSTEM_EXPERIMENTS:
        for system, keys in PRESETS.items():
            cfg = compose_cfg("eval", f"experiment={exp}", f"system={system}")
            got = {k: OmegaConf.select(cfg, k) for k in keys}
            assert got == keys, (exp, system)


@pytest.mark.parametrize("experiment", FULL_SYSTEM_EXPERIMENTS)
def test_full_system_experiments_sweep_both_systems(experiment):
    """One job per system, each in a subdirectory named for it."""
    from hydra.core.hydra_config import HydraConfig

    exp = OmegaConf.load(CONF / "experiment" / f"{experiment}.yaml")
    values = [v.strip() for v in str(exp.hydra.sweeper.params.system).split(",")]
    assert values == ["paper", "best"]
    subdirs = set()
    for system in values:
        with initialize_config_dir(config_dir=str(CONF), version_base="1.3"):
            cfg = compose("eval", overrides=[f"experiment={experiment}",
                                             f"system={system}"], return_hydra_config=True)
        held = HydraConfig.instance().cfg  # the resolver reads the global one
        HydraConfig.instance().set_config(cfg)
        try:
            subdir = str(cfg.hydra.sweep.subdir)
        finally:
            HydraConfig.instance().cfg = held
        assert system in subdir.split("_") and cfg.estimation.name == \
            PRESETS[system]["estimation.name"]
        subdirs.add(subdir)
    assert len(subdirs) == 2


def test_unknown_system_fails_naming_it():
    from hydra.errors import MissingConfigException

    with pytest.raises(MissingConfigException, match=r"(?s)system/nope.*best.*paper"):
        compose_cfg("eval", "system=nope")


def test_demo_runs_the_recommended_system():
    from evaluation.demo import SYSTEMS, runs

    full = [over for name, over, _ in runs(("ana",), ("translation", "mixed"), SYSTEMS[0])
            if name.startswith("full_system")]
    assert SYSTEMS[0] == "best" and len(full) == 2
    for over in full:
        cfg = compose_cfg("eval", "scale=demo", "rig=sim", *over)
        assert {k: OmegaConf.select(cfg, k) for k in PRESETS["best"]} == PRESETS["best"]
