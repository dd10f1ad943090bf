"""pushaff.core.lock.OutputLock: one writer per output directory, stale locks taken over."""

import json
import os
import socket
import subprocess
import sys

import pytest

from pushaff.core.errors import UserError
from pushaff.core.lock import LockedError, OutputLock, holder_info, is_stale, read_lock


def dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_acquire_release(tmp_path):
    with OutputLock(tmp_path / "out", what="datagen") as lock:
        info = read_lock(tmp_path / "out/.lock")
        assert info["pid"] == os.getpid() and info["host"] == socket.gethostname()
        assert lock.held
    assert not (tmp_path / "out/.lock").exists()
    assert not list((tmp_path / "out").glob(".lock*"))  # no temporaries left


def test_second_writer_refused(tmp_path):
    with OutputLock(tmp_path, what="datagen"):
        with pytest.raises(LockedError) as e:
            OutputLock(tmp_path, what="datagen").acquire()
    msg = str(e.value)
    assert isinstance(e.value, UserError) and "\n" not in msg
    assert msg.startswith(f"datagen: {tmp_path} is in use by another writer: pid "
                          f"{os.getpid()} on host {socket.gethostname()} since ")
    assert f"delete the lock file {tmp_path / '.lock'}" in msg
    with OutputLock(tmp_path):  # released
        pass


def test_released_on_exception(tmp_path):
    with pytest.raises(RuntimeError), OutputLock(tmp_path):
        raise RuntimeError("boom")
    assert not (tmp_path / ".lock").exists()


def test_stale_lock_taken_over(tmp_path):
    info = dict(holder_info(), pid=dead_pid(), since="2020-01-01T00:00:00+00:00")
    (tmp_path / ".lock").write_text(json.dumps(info))
    (tmp_path / f".lock.{socket.gethostname()}.{info['pid']}.tmp").write_text("cut short")
    assert is_stale(info)
    with OutputLock(tmp_path):
        assert read_lock(tmp_path / ".lock")["pid"] == os.getpid()
        assert len(list(tmp_path.glob(".lock*"))) == 1
    # a live pid that is another process than the holder (pid reused): stale too
    me = holder_info()
    if me["start_tick"] is not None:
        assert is_stale(dict(me, start_tick=me["start_tick"] + 1))
        assert not is_stale(me)


def test_other_host_never_stale(tmp_path):
    info = dict(holder_info(), host="elsewhere.example", pid=dead_pid())
    (tmp_path / ".lock").write_text(json.dumps(info))
    assert not is_stale(info)
    with pytest.raises(LockedError, match=f"pid {info['pid']} on host elsewhere.example"):
        OutputLock(tmp_path).acquire()
    assert read_lock(tmp_path / ".lock") == info  # left alone
