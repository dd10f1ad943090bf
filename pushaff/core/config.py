"""From config to object, the one way: a config node with `_target_` names the class or
function that takes its keys (Hydra's `instantiate`). `check_targets` runs when the
config is composed, before any work, so a mistyped key fails then, naming the key."""

from __future__ import annotations

import difflib
import importlib
import inspect
from typing import Any

from pushaff.core.errors import ConfigError

# keys Hydra's instantiate reads itself
HYDRA_KEYS = {"_target_", "_partial_", "_recursive_", "_convert_", "_args_"}


def locate(path: str) -> Any:
    """The object a `_target_` string names (module.attr or module.Class.attr)."""
    parts = path.split(".")
    for cut in range(len(parts) - 1, 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:cut]))
        except ModuleNotFoundError:
            continue
        try:
            for name in parts[cut:]:
                obj = getattr(obj, name)
        except AttributeError:
            break
        return obj
    raise ConfigError(f"_target_ '{path}' names nothing importable")


def instantiate(node: Any, **kwargs: Any) -> Any:
    """`hydra.utils.instantiate(node, **kwargs)`, an error of the target raised as itself:
    Hydra wraps it in its InstantiationException, which would turn a ConfigError (one line,
    exit 2: core.entry) into a traceback and hide its type from callers."""
    from hydra.errors import InstantiationException
    from hydra.utils import instantiate as hydra_instantiate

    try:
        return hydra_instantiate(node, **kwargs)
    except InstantiationException as e:
        cause = e.__cause__
        while isinstance(cause, InstantiationException) and cause.__cause__ is not None:
            cause = cause.__cause__
        if cause is None:
            raise
        raise cause from None


def accepted_keys(target: Any) -> set[str] | None:
    """The keyword arguments `target` takes (None: any: it has **kwargs, or no signature
    Python can read, as some builtins)."""
    try:
        params = inspect.signature(target).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    return {p.name for p in params if p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                                  inspect.Parameter.KEYWORD_ONLY)}


def check_targets(cfg: Any, where: str = "") -> None:
    """Every `_target_` node's keys against its target's arguments, recursively; raises
    ConfigError naming the first unknown key (with the closest known one)."""
    from omegaconf import DictConfig, ListConfig

    if isinstance(cfg, ListConfig):
        for i, item in enumerate(cfg):
            check_targets(item, f"{where}[{i}]")
        return
    if not isinstance(cfg, DictConfig):
        return
    keys = [str(k) for k in cfg.keys()]
    if "_target_" in keys:
        target = str(cfg._target_)
        known = accepted_keys(locate(target))
        if known is not None:
            for key in keys:
                if key not in known and key not in HYDRA_KEYS:
                    near = difflib.get_close_matches(key, sorted(known), n=1)
                    hint = f"; did you mean '{near[0]}'?" if near else ""
                    takes = (f"one of {', '.join(sorted(known))}" if known
                             else "it takes no keys")
                    raise ConfigError(f"{where + '.' if where else ''}{key}: not a key of "
                                      f"{target} ({takes}){hint}")
    for key in keys:
        node = cfg._get_node(key)
        if key.startswith("_") or (node is not None and node._is_interpolation()):
            continue
        check_targets(cfg[key], f"{where}.{key}" if where else key)


def node_kwargs(node: Any) -> dict:
    """A `_target_` node's keys as plain resolved values, less Hydra's own: the keyword
    arguments of its target, for a caller that adds or replaces some before building."""
    from omegaconf import OmegaConf

    values: dict = OmegaConf.to_container(node, resolve=True)  # type: ignore[assignment]
    return {k: v for k, v in values.items() if k not in HYDRA_KEYS}


def conf_defaults(file: str, key: str) -> dict:
    """The settings that node `key` (dotted; "": the whole file) of conf/`file` states:
    its literal values, its interpolations (resolved only in a composed config) and
    Hydra's keys left out. Where
    a yaml is the one place a setting's default is written, code outside a composed
    config (tests, benchmarks) takes it from there."""
    from omegaconf import OmegaConf

    from pushaff.core.paths import PROJECT_ROOT

    path = PROJECT_ROOT / "conf" / file
    if not path.is_file():
        raise ConfigError(f"conf/{file}: no such config file")
    root = OmegaConf.load(path)
    node: Any = OmegaConf.select(root, key) if key else root
    if node is None:
        raise ConfigError(f"conf/{file} has no node '{key}'")
    return {str(k): OmegaConf.to_object(node[k]) if OmegaConf.is_config(node[k]) else node[k]
            for k in node.keys()
            if str(k) not in HYDRA_KEYS and not node._get_node(k)._is_interpolation()}


def full_key(node: Any) -> str:
    """A config node's dotted key in its root config ("" for a root or a plain dict)."""
    from omegaconf import DictConfig

    return str(node._get_full_key(None)) if isinstance(node, DictConfig) else ""


def build(node: Any, **runtime: Any) -> Any:
    """The object a `_target_` node builds, its target also handed `runtime`: what only the
    caller has at build time (a shape, an rng, perception), passed to the target as it is
    (instantiate's own keyword arguments would go through OmegaConf, which copies a
    dataclass into a config). The node's keys are checked first (`check_targets`); an
    error of the target comes out as itself (`instantiate`)."""
    check_targets(node, full_key(node))
    if not runtime:
        return instantiate(node)
    return instantiate(node, _partial_=True)(**runtime)
