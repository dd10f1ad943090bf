"""The project's error types: what a user can fix (a config value, a file, an input).

Entry points print a `UserError` as one line (`HYDRA_FULL_ERROR=1` shows the trace);
anything else is a bug and keeps its traceback. Each subclasses ValueError, so callers
that caught ValueError before still do.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from types import TracebackType
from typing import Any, Literal


class UserError(ValueError):
    """Bad input the user can fix; the message says what and how."""


class ConfigError(UserError):
    """A config value out of its range or inconsistent with another."""


class InputFileError(UserError):
    """A file that is missing, truncated, corrupt or of the wrong kind; names the file."""


class MissingFileError(InputFileError, FileNotFoundError):
    """A file the user named that does not exist (also a FileNotFoundError, as before)."""


def check_hdf5(path: str | Path, what: str = "dataset",
               hint: str = "make one with `python -m datagen`") -> Path:
    """`path` as a Path if h5py can open it; else MissingFileError or InputFileError naming
    it (h5py's own "file signature not found" does not say which file)."""
    import h5py

    p = Path(str(path)).expanduser()
    if not p.is_file():
        raise MissingFileError(f"{what} not found: {p} ({hint})")
    try:
        with h5py.File(p, "r"):
            pass
    except OSError as e:
        why = str(e).split("(")[-1].rstrip(")") if "(" in str(e) else str(e)
        raise InputFileError(f"{p}: not a readable HDF5 {what} ({p.stat().st_size} bytes; "
                             f"{why}): truncated or not a {what}? {hint}") from None
    return p


def require(obj: Any, prefix: str, positive: Iterable[str] = (),
            non_negative: Iterable[str] = ()) -> None:
    """ConfigError naming `<prefix>.<field>` unless each of `positive` is > 0 and each of
    `non_negative` is >= 0 (a zero that is divided by, or a negative spread, is refused
    before it can end in a ZeroDivisionError or NaN mid-run)."""
    for names, ok, what in ((positive, lambda v: v > 0, "> 0"),
                            (non_negative, lambda v: v >= 0, ">= 0")):
        for name in names:
            v = getattr(obj, name)
            if v is not None and not ok(v):
                raise ConfigError(f"{prefix}.{name}={v} must be {what}")


class blame:
    """`with blame("planner.checkpoint=x.pt"):` a UserError raised inside becomes a
    ConfigError that starts with the override that led to it (a file the config names is
    the config's fault, not the log's or the trial's); a ConfigError passes unchanged."""

    def __init__(self, what: str) -> None:
        self.what = what

    def __enter__(self) -> blame:
        return self

    def __exit__(self, kind: type[BaseException] | None, e: BaseException | None,
                 tb: TracebackType | None) -> Literal[False]:
        if e is None or isinstance(e, ConfigError) or not isinstance(e, UserError):
            return False
        raise ConfigError(f"{self.what}: {e}") from e
