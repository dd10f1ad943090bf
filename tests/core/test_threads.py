"""Thread pinning per process (pushaff.core.threads; conf/eval.yaml `threads`)."""

import os
import subprocess
import sys

import pytest
import torch

from pushaff.core.errors import ConfigError
from pushaff.core.paths import PROJECT_ROOT
from pushaff.core.threads import ENV, limit_threads


def test_limit_threads_sets_the_pools_of_later_and_loaded_libraries(monkeypatch):
    for var in ENV:
        monkeypatch.delenv(var, raising=False)
    before = torch.get_num_threads()
    try:
        limit_threads(2)  # torch is loaded: its pool changes now
        assert torch.get_num_threads() == 2
        assert all(os.environ[v] == "2" for v in ENV)
    finally:
        torch.set_num_threads(before)


def test_limit_threads_reaches_torch_imported_afterwards():
    """As in an evaluation: numpy loaded, then the limit, then torch (lrn, perception)."""
    code = ("import os; [os.environ.pop(v, None) for v in ('OMP_NUM_THREADS', "
            "'MKL_NUM_THREADS')]; import numpy; from pushaff.core.threads import limit_threads; "
            "limit_threads(1); import torch; print(torch.get_num_threads())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=PROJECT_ROOT)
    assert out.stdout.strip() == "1"


def test_limit_threads_none_leaves_the_defaults(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "7")
    limit_threads(None)
    assert os.environ["OMP_NUM_THREADS"] == "7"


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True])
def test_bad_thread_counts_are_config_errors(bad):
    with pytest.raises(ConfigError, match="threads="):
        limit_threads(bad)
