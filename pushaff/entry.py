"""The Hydra entry points of the project (`python -m datagen | training | evaluation`):
`hydra_entry(config_name, run, package)` is `main()` of `<package>/__main__.py`."""

from __future__ import annotations

from typing import Callable

from pushaff.shapes import PROJECT_ROOT

CONF_DIR = PROJECT_ROOT / "conf"


def hydra_entry(config_name: str, run: Callable, package: str) -> Callable:
    """The Hydra main of conf/<config_name>.yaml: composes the config from the command
    line, calls `run(cfg)` and prints what it returns."""
    import hydra

    def main(cfg) -> None:
        print(run(cfg))

    # as a main defined in <package>/__main__.py: Hydra names the job (and its log file,
    # <output dir>/__main__.log) after that module
    main.__module__ = f"{package}.__main__"
    main.__qualname__ = main.__name__ = "main"
    return hydra.main(version_base="1.3", config_path=str(CONF_DIR),
                      config_name=config_name)(main)
