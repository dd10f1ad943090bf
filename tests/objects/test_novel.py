"""The novel-shape generator (pushaff.objects.novel, objects=novel)."""

import numpy as np
import pytest
from hydra import compose, initialize_config_dir

from pushaff.core.errors import ConfigError
from pushaff.objects.novel import NovelConfig, _corner_angles, novel_outline, novel_shapes
from pushaff.objects.polygon import signed_area
from pushaff.objects.sets import load_object_set
from tests.conftest import ROOT


@pytest.fixture(scope="module")
def shapes():
    return novel_shapes(NovelConfig(n=30, seed=3))


def test_simple_ccw_in_range(shapes):
    cfg = NovelConfig()
    for s in shapes.values():  # Shape() refuses self-intersecting outlines
        assert signed_area(s.outline) > 0
        assert cfg.area_cm2[0] <= s.area * 1e4 <= cfg.area_cm2[1]
        assert s.radius <= cfg.max_radius and np.allclose(s.centroid, 0, atol=1e-9)
        edges = np.linalg.norm(np.roll(s.outline, -1, axis=0) - s.outline, axis=1)
        ang = np.degrees(_corner_angles(s.outline))
        assert edges.min() >= cfg.min_edge and 30 <= ang.min() and ang.max() <= 330


def test_convex_and_concave(shapes):
    convex = [s.is_convex for s in shapes.values()]
    assert 8 <= sum(convex) <= 22  # about half of each (concave=0.5)
    none = novel_shapes(NovelConfig(n=6, concave=0.0))
    assert all(s.is_convex for s in none.values())
    allc = novel_shapes(NovelConfig(n=6, concave=1.0))
    assert not any(s.is_convex for s in allc.values())


def test_deterministic_per_seed_and_index():
    a, b = NovelConfig(n=5, seed=1), NovelConfig(n=12, seed=1)
    assert np.array_equal(novel_outline(a, 3), novel_outline(b, 3))  # n only adds shapes
    assert not np.array_equal(novel_outline(a, 3), novel_outline(NovelConfig(seed=2), 3))
    assert not np.array_equal(novel_outline(a, 3), novel_outline(a, 4))


@pytest.mark.parametrize("bad", [{"n": 0}, {"area_cm2": (150, 30)}, {"area_cm2": (0, 30)},
                                 {"aspect": (0.5, 1.0)}, {"vertices": (2, 5)},
                                 {"concave": 1.5}, {"min_edge": 0.0}])
def test_degenerate_parameters_refused(bad):
    with pytest.raises(ConfigError):
        NovelConfig(**bad)


def test_impossible_constraints_refused():
    with pytest.raises(ConfigError, match="no acceptable polygon"):
        novel_outline(NovelConfig(min_angle_deg=170.0), 0, tries=20)


def test_object_set_from_config():
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("eval", overrides=["objects=novel", "objects.generator.n=4", "seed=7"])
    shapes = load_object_set(cfg.objects.shapes)
    assert list(shapes) == ["novel00", "novel01", "novel02", "novel03"]
    direct = novel_shapes(NovelConfig(n=4, seed=7))
    assert all(np.allclose(shapes[k].outline, direct[k].outline, atol=1e-6) for k in direct)
