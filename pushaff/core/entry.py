"""The entry points of the project: `hydra_entry(config_name, run, package)` is `main()` of
`<package>/__main__.py` (`python -m datagen | training | evaluation`), `cli(main)` runs the
`main(argv) -> int` of an argparse command (`python -m pushaff.logs`, evaluation.report, ...).

Both print an error the user can fix (`pushaff.core.errors.UserError`, Hydra's and OmegaConf's
config errors: a wrong key, option or override) as one line `error: <message>` on stderr and
exit with status 2; `HYDRA_FULL_ERROR=1` or `PUSHAFF_TRACE=1` shows the full traceback
instead. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import errno
import functools
import logging
import os
import re
import sys
from typing import Callable, NoReturn, TypeGuard

from pushaff.core.config import check_targets
from pushaff.core.errors import UserError
from pushaff.core.paths import PROJECT_ROOT

CONF_DIR = PROJECT_ROOT / "conf"
EXIT_USER_ERROR = 2
TRACE_VARS = ("HYDRA_FULL_ERROR", "PUSHAFF_TRACE")


_FORCED = "_PUSHAFF_FORCED_HYDRA_FULL_ERROR"  # set where hydra_entry set HYDRA_FULL_ERROR


def full_trace() -> bool:
    """Whether the user asked for tracebacks (HYDRA_FULL_ERROR=1 or PUSHAFF_TRACE=1)."""
    names = TRACE_VARS[1:] if os.environ.get(_FORCED) else TRACE_VARS
    return any(os.environ.get(v, "") not in ("", "0") for v in names)


def user_error_types() -> tuple[type[BaseException], ...]:
    """The exceptions printed as one line: UserError (pushaff.data.dataset.DatasetError among
    them) and Hydra's / OmegaConf's config errors (composition, missing config or option, override
    syntax, a missing mandatory value, a failed interpolation, a bad value's type)."""
    from hydra.errors import (
        ConfigCompositionException,
        MissingConfigException,
        OverrideParseException,
    )
    from omegaconf.errors import (
        ConfigKeyError,
        InterpolationResolutionError,
        MissingMandatoryValue,
        ValidationError,
    )

    return (UserError, ConfigCompositionException, MissingConfigException,
            OverrideParseException, MissingMandatoryValue, InterpolationResolutionError,
            ValidationError, ConfigKeyError)


def caught_errors() -> tuple[type[BaseException], ...]:
    """What the entry points catch: the user errors and OSError (a disk fault is printed as
    one line, any other OSError re-raised)."""
    return (*user_error_types(), OSError)


def one_line(message: str) -> str:
    """A multi-line message as one line: non-empty lines joined by spaces, the indented
    items under a line ending in ':' (Hydra's "Available options in 'planner':") by ', ',
    OmegaConf's context lines (full_key, object_type) left out."""
    parts: list[str] = []
    items: list[str] = []

    def flush() -> None:
        if items:
            parts[-1] = f"{parts[-1]} {', '.join(items)}"
            items.clear()

    for raw in str(message).split("\nConfig search path:")[0].splitlines():
        line = raw.strip()
        if not line or line.startswith(_CONTEXT_LINES):
            continue
        if raw[:1] in ("\t", " ") and parts and (items or parts[-1].endswith(":")):
            items.append(line)
            continue
        flush()
        if parts and not parts[-1].endswith((".", ":", ";", ",")):
            parts[-1] += ";"
        parts.append(line)
    flush()
    return " ".join(parts)


_CONTEXT_LINES = ("full_key:", "object_type=", "reference_type=")


def error_message(e: BaseException) -> str:
    """The one line of `e`: its message, and the cause's where Hydra wraps one (an override
    of a key that is not in the config: "Could not override 'x'" + "Key 'x' is not in
    struct")."""
    msg = one_line(str(e)) or type(e).__name__
    # a user error raised in a config resolver (objects=novel's generator): its own line
    msg = re.sub(r"^\w*Error raised while resolving interpolation: ", "", msg)
    cause = e.__cause__
    from hydra.errors import ConfigCompositionException

    if isinstance(e, ConfigCompositionException) and cause is not None:
        extra = one_line(str(cause))
        if extra and extra not in msg:
            msg = f"{msg} ({extra})"
    return msg


# OSErrors of the disk or the file system a user can fix: no permission, read-only, full
# (EFBIG: a file-size limit, `ulimit -f`, as a full disk reads to the writer)
DISK_ERRNOS = (errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOSPC, errno.EDQUOT,
               errno.EFBIG, errno.ENOTDIR, errno.EEXIST, errno.ENAMETOOLONG)


def is_disk_error(e: BaseException) -> TypeGuard[OSError]:
    return isinstance(e, OSError) and e.errno in DISK_ERRNOS


def one_line_error(e: BaseException) -> bool:
    """A user error or a disk fault (printed as one line); any other OSError is a bug."""
    return isinstance(e, user_error_types()) or is_disk_error(e)


def disk_message(e: OSError) -> str:
    """One line naming the path and what is kept (files are written whole and renamed, so
    what finished before the fault is on disk)."""
    why = one_line(str(e.strerror or e))
    named = re.search(r"filename = '([^']+)'", why)  # HDF5's message names the file
    path = e.filename or (named.group(1) if named else "(a file in the output directory)")
    why = re.sub(r" \(file write failed:.*", "", why)  # HDF5's details: one line
    return (f"cannot write {path}: {why}; what finished before is kept "
            "(evaluation: its trials.csv rows, resume=true continues; datagen: its whole "
            "parts, the same command continues): free space or give a writable output "
            "directory")


def exit_user_error(e: BaseException) -> NoReturn:
    """Print `error: <one line>` on stderr and exit with status 2."""
    sys.stdout.flush()
    msg = disk_message(e) if is_disk_error(e) else error_message(e)
    print(f"error: {msg}", file=sys.stderr)
    if is_disk_error(e):
        # HDF5 may still hold the half-written file it could not extend and crash on it at
        # interpreter exit (a segfault): what is kept is on disk and closed, so leave now
        logging.shutdown()  # the run's log file (Hydra's) complete first
        sys.stderr.flush()
        os._exit(EXIT_USER_ERROR)
    sys.exit(EXIT_USER_ERROR)


def cli(main: Callable[[list[str] | None], int | None], argv: list[str] | None = None) -> int:
    """`main(argv)`'s return value as the exit status, a user error as one line (status 2).
    Use as `sys.exit(cli(main))` under `if __name__ == "__main__":`."""
    try:
        return main(argv) or 0
    except caught_errors() as e:
        if full_trace() or not one_line_error(e):
            raise
        exit_user_error(e)


def hydra_entry(config_name: str, run: Callable, package: str) -> Callable:
    """The Hydra main of conf/<config_name>.yaml: composes the config from the command
    line, calls `run(cfg)` and prints what it returns if it is a string (otherwise returns
    it: the objective of a sweeper). User and config errors as one line (see the module)."""
    import hydra

    def main(cfg):
        # Hydra catches what the task raises and prints its traceback: catch user errors here
        try:
            check_targets(cfg)
            out = run(cfg)
        except caught_errors() as e:
            if full_trace() or not one_line_error(e):
                raise
            exit_user_error(e)
        if isinstance(out, str):
            print(out)
            return None
        return out

    # as a main defined in <package>/__main__.py: Hydra names the job (and its log file,
    # <output dir>/__main__.log) after that module
    main.__module__ = f"{package}.__main__"
    main.__qualname__ = main.__name__ = "main"
    task = hydra.main(version_base="1.3", config_path=str(CONF_DIR),
                      config_name=config_name)(main)

    @functools.wraps(task)
    def entry(*args, **kwargs):
        if full_trace():
            return task(*args, **kwargs)
        # Hydra prints a config error (a wrong key or option) itself, over several lines, and
        # exits 1; with HYDRA_FULL_ERROR set it raises it instead, to be printed here
        os.environ.update({"HYDRA_FULL_ERROR": "1", _FORCED: "1"})
        try:
            return task(*args, **kwargs)
        except caught_errors() as e:
            if not one_line_error(e):
                raise
            exit_user_error(e)
        finally:
            os.environ.pop("HYDRA_FULL_ERROR", None)
            os.environ.pop(_FORCED, None)

    return entry
