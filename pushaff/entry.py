"""The Hydra entry points of the project (`python -m datagen | training | evaluation`):
`hydra_entry(config_name, run, package)` is `main()` of `<package>/__main__.py`."""

from __future__ import annotations

import os
import sys
from typing import Callable

from pushaff.errors import UserError
from pushaff.shapes import PROJECT_ROOT

CONF_DIR = PROJECT_ROOT / "conf"


def hydra_entry(config_name: str, run: Callable, package: str) -> Callable:
    """The Hydra main of conf/<config_name>.yaml: composes the config from the command
    line, calls `run(cfg)` and prints what it returns. A `UserError` is printed as one
    line on stderr (exit status 1; `HYDRA_FULL_ERROR=1` shows the traceback)."""
    import hydra

    def main(cfg) -> None:
        try:
            out = run(cfg)
        except UserError as e:
            if os.environ.get("HYDRA_FULL_ERROR") == "1":
                raise
            msg = str(e)
            print(msg if msg.startswith(package) else f"{package}: {msg}",
                  file=sys.stderr)
            sys.exit(1)
        print(out)

    # as a main defined in <package>/__main__.py: Hydra names the job (and its log file,
    # <output dir>/__main__.log) after that module
    main.__module__ = f"{package}.__main__"
    main.__qualname__ = main.__name__ = "main"
    return hydra.main(version_base="1.3", config_path=str(CONF_DIR),
                      config_name=config_name)(main)
