"""The compiled rollout returns the bits of the numpy reference (docs/design.md §8)."""

import numpy as np
import pytest

from pushaff.core.geometry import rotate, to_world
from pushaff.dynamics.quasistatic import rollout, rollout_reference
from pushaff.objects.params import PUSHER_RADIUS


def random_pushes(shape, rng, b=48):
    """Pushes at random outline points: touching, approaching from up to 4 mm back, or
    starting 2 mm inside; directions up to 70 deg off the normal, some pulling away."""
    i = rng.integers(len(shape.points), size=b)
    pose = np.array([*rng.uniform(-0.05, 0.05, 2), rng.uniform(-np.pi, np.pi)])
    n = rotate(shape.normals[i], pose[2])
    d = rotate(n, rng.uniform(-1.2, 1.2, b))
    d[: b // 8] *= -1  # away from the surface: the object must stay put
    back = rng.uniform(-0.002, 0.004, b)[:, None]
    start = to_world(pose, shape.points[i]) - PUSHER_RADIUS * n - back * d
    u = d * rng.uniform(0.005, 0.06, b)[:, None]
    com = shape.centroid + rng.normal(0.0, 0.005, (b, 2))
    return pose, com, rng.uniform(0.01, 0.06, b), rng.uniform(0.05, 1.2, b), start, u


@pytest.mark.parametrize("seed", range(3))
def test_compiled_rollout_is_bit_identical(test_shapes, square, ushape, seed):
    rng = np.random.default_rng(seed)
    moved = 0
    for shape in [*test_shapes.values(), square, ushape]:
        args = random_pushes(shape, rng)
        for kw in ({}, {"substep": 0.001}, {"n_steps": 3, "radius": 0.003}):
            a, b = rollout(shape, *args, **kw), rollout_reference(shape, *args, **kw)
            assert np.array_equal(a.poses, b.poses)
            assert np.array_equal(a.lost, b.lost)
            assert np.array_equal(a.pusher, b.pusher)
            moved += np.count_nonzero(np.any(a.poses[:, -1] != a.poses[:, 0], axis=1))
    assert moved > 100  # most pushes move the object: the comparison is not vacuous


def test_compiled_rollout_broadcasts_like_the_reference(square):
    """One pose, com, l and mu for several pushes, as the planner calls it."""
    start = np.array([[-0.0547, 0.0], [-0.0547, 0.02], [0.0, -0.0547]])
    u = np.array([[0.05, 0.0], [0.05, 0.01], [0.0, 0.03]])
    a = rollout(square, [0, 0, 0.1], [0.0, 0.0], 0.035, 0.5, start, u)
    b = rollout_reference(square, [0, 0, 0.1], [0.0, 0.0], 0.035, 0.5, start, u)
    assert a.poses.shape == (3, 12, 3)  # 11 substeps of the longest push (5.1 cm)
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.lost, b.lost)


CACHE_PROBE = """
import json
import numpy as np
from pushaff.dynamics.quasistatic import rollout
from pushaff.dynamics.rollout_numba import rollout_kernel, warm
from pushaff.objects.shape import Shape

warm()
sq = Shape("sq", np.array([[-0.03, -0.03], [0.03, -0.03], [0.03, 0.03], [-0.03, 0.03]]))
start = np.broadcast_to([-0.04, 0.0], (4, 2))  # a read-only view, as planners pass
rollout(sq, np.zeros(3), sq.centroid, 0.02, 0.5, start, np.array([[0.03, 0.0]]))
s = rollout_kernel.stats
print(json.dumps(dict(hits=sum(s.cache_hits.values()), misses=sum(s.cache_misses.values()),
                      overloads=len(rollout_kernel.signatures), path=s.cache_path)))
"""


def _probe(cache_dir):
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache_dir), PYTHONPATH=str(root))
    out = subprocess.run([sys.executable, "-c", CACHE_PROBE], env=env, cwd=root,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_a_new_process_loads_the_kernel_from_the_disk_cache(tmp_path):
    """The first process compiles into the (empty) cache directory; the next one finds the
    kernel there, and the warm-up and a planner's call share its one overload."""
    first = _probe(tmp_path)
    assert first["misses"] >= 1 and first["hits"] == 0  # a cold cache: compiled once
    assert first["path"].startswith(str(tmp_path))
    assert list(tmp_path.rglob("rollout_numba.rollout_kernel-*.nbi"))
    second = _probe(tmp_path)
    assert second == dict(first, hits=1, misses=0)
    assert second["overloads"] == 1


def _dense_square(per_side=40, half=0.04):
    """A square outline with `per_side` vertices on each side (blocks of edges that see
    the centre at exactly the same distance)."""
    from pushaff.objects.shape import Shape

    t = np.arange(per_side) / per_side * 2 * half - half
    one = np.ones(per_side) * half
    pts = np.concatenate([np.c_[t, -one], np.c_[one, t], np.c_[-t, one], np.c_[-one, -t]])
    return Shape("dense_square", pts)


def _queries(shape, rng):
    """Points at vertices, on edges, at the pusher's distance in and out, far off and at
    vertex heights (the crossing rule's boundary cases)."""
    a = shape.outline
    b = np.roll(a, -1, axis=0)
    mid = (a + b) / 2
    n = rng.normal(size=(len(a), 2))
    out = [a, mid, mid + 0.006 * n / np.linalg.norm(n, axis=1, keepdims=True),
           a + rng.normal(0.0, 0.003, a.shape), rng.uniform(-0.12, 0.12, (300, 2)),
           np.c_[rng.uniform(-0.1, 0.1, len(a)), a[:, 1]], np.zeros((1, 2)),
           shape.centroid[None]]
    return np.concatenate(out)


def test_block_search_finds_what_the_full_loop_finds(test_shapes, ushape):
    """The pruned closest point and crossing rule return the full loops' bits, on every
    kind of query, ties across blocks included (the dense square's centre)."""
    from pushaff.dynamics import rollout_numba as rn
    from pushaff.dynamics.quasistatic import kernel_terms

    rng = np.random.default_rng(0)
    ties = 0
    for shape in [*test_shapes.values(), ushape, _dense_square()]:
        a, e, ee, cr, blocks = kernel_terms(shape)
        assert len(blocks) == -(-len(a) // rn.BLOCK)
        lb = np.empty(len(blocks))
        args = (a[:, 0], a[:, 1], e[:, 0], e[:, 1], ee)
        for qx, qy in _queries(shape, rng):
            fast = rn._closest(qx, qy, *args, blocks, lb)
            d2, px, py = rn._closest_in(qx, qy, *args, 0, len(a), np.inf, 0.0, 0.0)
            assert fast == (px, py, d2)
            full = shape.contains(np.array([qx, qy]))
            assert rn._contains(qx, qy, *cr, blocks) == full
        centre = rn._closest(0.0, 0.0, *args, blocks, lb) if shape.name == "dense_square" \
            else None
        if centre is not None:  # four sides at 4 cm: the first one, as np.argmin
            point, _, idx, _ = shape.closest_point(np.zeros(2))
            assert centre[:2] == tuple(point) and idx < 40
            ties += 1
    assert ties == 1


def testkernel_terms_are_kept_per_shape(test_shapes, square):
    from pushaff.dynamics.quasistatic import kernel_terms

    butter = test_shapes["butter"]
    first = kernel_terms(butter)
    assert all(x is y for x, y in zip(kernel_terms(butter), first))  # computed once
    a, e, ee, _, blocks = kernel_terms(square)
    assert np.array_equal(a, square.outline) and len(blocks) == 1
    assert np.array_equal(e, np.roll(square.outline, -1, axis=0) - square.outline)
    assert np.array_equal(ee, square._edges[1])
