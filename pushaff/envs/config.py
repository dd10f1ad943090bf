"""The environment's configuration: the evaluation config (conf/eval.yaml) composed with
the same groups the harness takes, so an environment episode is a harness trial."""

from __future__ import annotations

from collections.abc import Iterable

from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from omegaconf import DictConfig, open_dict

from pushaff.core.entry import CONF_DIR
from pushaff.core.errors import ConfigError


def compose_eval(overrides: Iterable[str]) -> DictConfig:
    """conf/eval.yaml with Hydra `overrides`, outside any Hydra app (no output directory,
    no progress bars, nothing recorded)."""
    if GlobalHydra.instance().is_initialized():
        raise ConfigError("inside a Hydra app the environment cannot compose conf/eval.yaml "
                          "itself: give PushEnv(cfg=<the composed evaluation config>)")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose("eval", overrides=["progress=false", "record=false", *overrides])
    with open_dict(cfg):
        cfg.output_dir = None
    return cfg


def env_overrides(rig: str = "analytic", objects: str = "test",
                  only: str | Iterable[str] | None = None, task: str = "translation",
                  goal: str = "small", com: str = "centred",
                  estimation: str = "ground_truth", planner: str = "policy",
                  contacts: int = 1, extra: Iterable[str] = ()) -> list[str]:
    """Hydra overrides of the environment's options (each a config group's option, as on
    the `python -m evaluation` command line; `extra`: any further overrides)."""
    out = [f"rig={rig}", f"objects={objects}", f"task={task}", f"goal={goal}", f"com={com}",
           f"estimation={estimation}", f"planner={planner}", f"contacts={int(contacts)}"]
    if only is not None:
        names = [only] if isinstance(only, str) else list(only)
        out.append(f"only=[{','.join(names)}]")
    return out + list(extra)
