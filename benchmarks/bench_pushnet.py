"""Push-Net's planning step on one core against the target of a median <= 5 ms for 1000
candidates (the released code recomputes the CNN per candidate: seconds on a CPU).

python benchmarks/bench_pushnet.py [--repeats N] [--candidates N] [--checkpoint PT ...]

Times `PushNetPlanner.plan` (mask, sub-goal image, sampling, the two image features once,
1000 candidates scored, the memory stepped) on the test objects, and for reference the
naive scoring that runs the CNN on the current and goal image for every candidate (on 50
candidates, scaled to the count). Without a checkpoint: the committed net and, where the
shared data has it, the authors' released push_net.pth.tar (the same layers, so the same
time up to noise).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")  # the target is per core

import numpy as np  # noqa: E402
import torch  # noqa: E402
from omegaconf import OmegaConf  # noqa: E402

from pushaff.core.paths import PROJECT_ROOT
from pushaff.dynamics.affordance import State
from pushaff.objects.sets import load_object_set
from pushaff.planning.pushnet import images
from pushaff.planning.pushnet.net import PushNet
from pushaff.planning.pushnet.planner import (
    DEFAULT_CHECKPOINT,
    PushNetConfig,
    PushNetPlanner,
    load_net,
)
from pushaff.planning.pushnet.released import RELEASED_DIR

TARGET_MS = 5.0  # median


def naive_ms(net: PushNet, mask, n: int) -> float:
    """Per-step time of scoring n candidates with both images re-encoded per candidate."""
    x = torch.from_numpy(mask[None, None].astype(np.float32))
    a = torch.rand(1, 4)
    t0 = time.perf_counter()
    with torch.no_grad():
        for _ in range(n):
            net.score(net.features(x), net.features(x), a, None)
    return (time.perf_counter() - t0) * 1e3


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--candidates", type=int, default=1000)
    ap.add_argument("--checkpoint", action="append", default=None,
                    help="a Push-Net checkpoint (repeatable; default: see above)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    ckpts = args.checkpoint or [c for c in (DEFAULT_CHECKPOINT, RELEASED_DIR / "push_net.pth.tar")
                                if c.is_file()]
    worst = max([bench(load_net(c), str(c), args) for c in ckpts]
                or [bench(PushNet().eval(), "random weights", args)])
    print(f"worst median {worst:.1f} ms: {'within' if worst <= TARGET_MS else 'OVER'} the "
          f"{TARGET_MS:.0f} ms target")
    return 0


def bench(net: PushNet, what: str, args) -> float:
    """Prints the per-object times of `net`; returns the worst median (ms)."""
    shapes = load_object_set(OmegaConf.load(PROJECT_ROOT / "conf/objects/test.yaml").shapes)
    print(f"Push-Net planning step, {args.candidates} candidates, 1 thread ({what})")
    print(f"{'object':8s} {'median':>8s} {'p90':>8s} {'naive (est.)':>13s}  ms")
    worst = 0.0
    for name, shape in shapes.items():
        p = PushNetPlanner(shape, net, PushNetConfig(candidates=args.candidates),
                           np.random.default_rng(0))
        st = State(np.zeros(3), shape.centroid, 0.05, 0.3)
        goal = np.array([0.12, 0.03, 0.8])
        p.plan(st, goal)
        t = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            p.plan(st, goal)
            t.append((time.perf_counter() - t0) * 1e3)
        mask, _ = images.mask_of(shape, st.pose)
        naive = naive_ms(net, mask, 50) * args.candidates / 50
        med, p90 = np.median(t), np.percentile(t, 90)
        worst = max(worst, med)
        print(f"{name:8s} {med:8.1f} {p90:8.1f} {naive:13.0f}")
    return worst


if __name__ == "__main__":
    raise SystemExit(main())
