"""One knob for the thread pools of torch, OpenMP and BLAS in this process.

torch (and the BLAS libraries) start a thread per core by default. Two evaluations on a
2-core machine then run four busy threads on two cores, and each torch call waits for its
slowest thread: a learned planning step went from 16-51 ms to 115-350 ms. Evaluation pins
each process (each sweep job) to `threads` (conf/eval.yaml, default 1; docs/design.md §8).
"""

from __future__ import annotations

import os
import sys

from pushaff.core.errors import ConfigError

ENV = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def limit_threads(n: int | None) -> None:
    """At most `n` threads per pool from now on (None: leave the libraries' defaults).

    Sets the environment the pools read when their library loads (torch is imported only
    by the runs that use it, after this) and torch's pool if it is loaded already."""
    if n is None:
        return
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ConfigError(f"threads={n!r} must be a whole number >= 1 or null")
    for var in ENV:
        os.environ[var] = str(n)
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(n)
