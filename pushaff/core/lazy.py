"""Package exports resolved on first use (PEP 562), so that importing one light module of
a package (`pushaff.estimation.ekf`) does not import its heavy siblings (torch)."""

from __future__ import annotations

import importlib
from typing import Any, Callable


def exports(package: str, spec: str) -> tuple[Callable[[str], Any], Callable[[], list[str]],
                                              list[str]]:
    """`__getattr__`, `__dir__` and `__all__` for `package`; `spec` has a line
    `submodule: Name Name ...` per submodule, naming what it exports."""
    where = {name: module.strip() for line in spec.strip().splitlines()
             for module, names in [line.split(":", 1)] for name in names.split()}

    def __getattr__(name: str) -> Any:
        if name not in where:
            raise AttributeError(f"module '{package}' has no attribute '{name}'")
        value = getattr(importlib.import_module(f"{package}.{where[name]}"), name)
        globals_of_package = importlib.import_module(package).__dict__
        globals_of_package[name] = value  # later lookups skip this function
        return value

    def __dir__() -> list[str]:
        return sorted(where)

    return __getattr__, __dir__, sorted(where)
