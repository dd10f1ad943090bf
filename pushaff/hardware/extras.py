"""Optional vendor SDKs, imported only when a rig chooses them."""

from __future__ import annotations

import importlib
from types import ModuleType

from pushaff.core.errors import ConfigError

EXTRAS = {"pyrealsense2": "realsense", "rtde_control": "ur", "rtde_receive": "ur"}


def require_sdk(module: str, what: str) -> ModuleType:
    """The SDK module, or a ConfigError naming the pip extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        extra = EXTRAS.get(module, module)
        raise ConfigError(f"{what} needs the '{module}' package, which is not installed: "
                          f"pip install -e '.[{extra}]' ({type(e).__name__}: {e})") from None
