"""One writer per output directory: `OutputLock(dir)`, an exclusive lock file
`<dir>/.lock` independent of HDF5's own file locking (which is often off on NFS/Lustre,
`HDF5_USE_FILE_LOCKING=FALSE`).

    with OutputLock(output_dir, what="datagen"):
        ...  # the only writer of output_dir

The lock file holds the holder's pid, host, start time (and, on Linux, the boot id and the
process's start tick, so that a reused pid is not mistaken for the holder). It is created
atomically with its content (written to a private temporary file, then hard-linked to
`.lock`, which fails if it exists; O_CREAT|O_EXCL where links are not supported), so a
reader never sees a half-written lock. A second writer gets a one-line `LockedError`
(a `UserError`) naming the holder and how to clear a stale lock. A lock whose holder is
gone, on this same host, is stale and taken over; one from another host is never judged
(its pid means nothing here) and must be deleted by hand once that run is gone.
Released (the file removed, if it is still ours) on normal exit and on exceptions; a
SIGKILL leaves the file, which the next run on this host takes over.
"""

from __future__ import annotations

import datetime
import json
import os
import socket
from pathlib import Path

from pushaff.core.errors import UserError

LOCK_NAME = ".lock"


class LockedError(UserError):
    """The output is held by another writer; the message names it."""


def _boot_id() -> str | None:
    try:
        return Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        return None


def _start_tick(pid: int) -> int | None:
    """Start time of process `pid` in clock ticks since boot (Linux), None if unknown."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    try:  # the fields after the parenthesised command name; starttime is field 22
        return int(stat[stat.rindex(")") + 2:].split()[19])
    except (ValueError, IndexError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, someone else's
        return True
    except OSError:
        return True
    return True


def holder_info() -> dict:
    """What this process writes into a lock file."""
    pid = os.getpid()
    return dict(pid=pid, host=socket.gethostname(),
                since=datetime.datetime.now(datetime.timezone.utc).isoformat(
                    timespec="seconds"),
                boot_id=_boot_id(), start_tick=_start_tick(pid))


def is_stale(info: dict) -> bool:
    """True if the holder `info` is certainly gone: on this host, and its pid is dead, or
    alive but another process (other boot or start tick). A lock of another host: False."""
    if info.get("host") != socket.gethostname():
        return False
    try:
        pid = int(info["pid"])
    except (KeyError, TypeError, ValueError):
        return False
    boot = _boot_id()
    if info.get("boot_id") and boot and info["boot_id"] != boot:
        return True  # written before this host's last reboot
    if not _alive(pid):
        return True
    tick = info.get("start_tick")
    return tick is not None and _start_tick(pid) not in (None, int(tick))


def read_lock(path: Path) -> dict | None:
    """The holder recorded in lock file `path`; None if it is gone; {} if unreadable."""
    try:
        text = Path(path).read_text()
    except FileNotFoundError:
        return None
    except OSError:
        return {}
    try:
        info = json.loads(text)
    except ValueError:
        return {}
    return info if isinstance(info, dict) else {}


class OutputLock:
    """Exclusive lock of directory `path` (the file `<path>/.lock`); a context manager.
    `what` names the program in the refusal message."""

    def __init__(self, path: str | Path, what: str = "pushaff", name: str = LOCK_NAME) -> None:
        self.dir = Path(path)
        self.file = self.dir / name
        self.what = what
        self.info: dict | None = None

    # -- acquire / release ------------------------------------------------------------
    def _create(self, info: dict) -> bool:
        """Create the lock file with `info` atomically; False if it exists."""
        data = (json.dumps(info) + "\n").encode()
        tmp = self.dir / f"{self.file.name}.{info['host']}.{info['pid']}.tmp"
        fd = os.open(tmp, os.O_CREAT | os.O_TRUNC | os.O_WRONLY, 0o644)
        try:
            os.write(fd, data)
            os.fsync(fd)
        finally:
            os.close(fd)
        try:
            os.link(tmp, self.file)
            return True
        except FileExistsError:
            return False
        except OSError:  # no hard links on this file system: O_EXCL
            try:
                fd = os.open(self.file, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                return False
            try:
                os.write(fd, data)
                os.fsync(fd)
            finally:
                os.close(fd)
            return True
        finally:
            tmp.unlink(missing_ok=True)

    def acquire(self) -> OutputLock:
        self.dir.mkdir(parents=True, exist_ok=True)
        info = holder_info()
        for _ in range(5):
            if self._create(info):
                self.info = info
                self._clean_tmp()
                return self
            held = read_lock(self.file)
            if held is None:  # released meanwhile: try again
                continue
            if held and is_stale(held):
                # take over: remove it only if it is still the stale one we read
                if read_lock(self.file) == held:
                    self.file.unlink(missing_ok=True)
                continue
            raise LockedError(self.message(held))
        raise LockedError(self.message(read_lock(self.file) or {}))

    def _clean_tmp(self) -> None:
        """Temporaries of writers on this host killed while taking the lock."""
        host = socket.gethostname()
        for p in self.dir.glob(f"{self.file.name}.{host}.*.tmp"):
            pid = p.name[len(f"{self.file.name}.{host}."):-len(".tmp")]
            if pid.isdigit() and not _alive(int(pid)):
                p.unlink(missing_ok=True)

    def message(self, held: dict) -> str:
        if held:
            who = (f"pid {held.get('pid')} on host {held.get('host')} since "
                   f"{held.get('since')}")
        else:
            who = "an unknown process (unreadable lock file)"
        return (f"{self.what}: {self.dir} is in use by another writer: {who}; wait for it "
                f"to finish, or if that process is gone (another host, or killed), delete "
                f"the lock file {self.file}")

    def release(self) -> None:
        if self.info is not None:
            if read_lock(self.file) == json.loads(json.dumps(self.info)):  # still ours
                self.file.unlink(missing_ok=True)
            self.info = None

    @property
    def held(self) -> bool:
        return self.info is not None

    def __enter__(self) -> OutputLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()
