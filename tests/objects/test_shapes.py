import numpy as np
import pytest
from omegaconf import OmegaConf

from pushaff.objects.polygon import ShapeError, foot_loads
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape, rasterise
from tests.conftest import ROOT


def test_square_properties(square):
    assert square.area == pytest.approx(0.09**2)
    assert np.allclose(square.centroid, 0)
    # mean distance of a 9 cm square's area to its centre: 0.3826 * side
    assert square.limit_surface_ratio() == pytest.approx(0.3826 * 0.09, rel=0.01)


def test_triangle_centroid_is_vertex_mean():
    tri = Shape("t", [[0, 0], [0.1, 0], [0, 0.06]])
    assert np.allclose(tri.centroid, [0.1 / 3, 0.02])


def test_samples_spacing_and_normals(test_shapes):
    for shape in test_shapes.values():
        pts, nrm = shape.samples
        assert np.allclose(np.linalg.norm(nrm, axis=1), 1)
        _, dist, _, _ = shape.closest_point(pts)
        assert dist.max() < 1e-9  # on the outline
        gaps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        assert gaps.max() < 0.0031
        # a step along the inward normal lands inside, a step outward outside
        assert shape.contains(pts + 1e-4 * nrm).all()
        assert not shape.contains(pts - 1e-4 * nrm).any()


def test_contains_and_signed_distance(ushape):
    assert ushape.contains(np.array([0.0, -0.03]))
    assert not ushape.contains(np.array([0.0, 0.02]))  # in the notch: outside
    assert ushape.signed_distance(np.array([0.0, 0.02])) == pytest.approx(0.02)
    assert ushape.signed_distance(np.array([0.0, -0.03])) == pytest.approx(-0.01)
    assert not ushape.is_convex


def test_corner_normal_is_bisector(square):
    n = square.normal_at(np.array(1), np.array(0.0))  # vertex (0.045, -0.045)
    assert np.allclose(n, [-np.sqrt(0.5), np.sqrt(0.5)])


@pytest.mark.parametrize("outline, message", [
    ([[0, 0], [1, 0]], "at least 3"),
    ([[0, 0], [1, 0], [2, 0]], "zero area"),
    ([[0, 0], [0.1, 0.1], [0.1, 0], [0, 0.1]], "intersects itself"),
    ([[0, 0], [0, 0.1], [0.1, 0]], "clockwise"),
    ([[0, 0], [0.1, float("nan")], [0, 0.1]], "non-finite"),
])
def test_degenerate_outlines_are_rejected_with_name(outline, message):
    with pytest.raises(ShapeError, match=message) as e:
        Shape("bad_one", outline, source="my.yaml")
    assert "bad_one" in str(e.value) and "my.yaml" in str(e.value)


def test_closing_vertex_is_dropped():
    s = Shape("closed", [[0, 0], [0.1, 0], [0, 0.1], [0, 0]])
    assert len(s.outline) == 3


def test_object_sets_ship_and_are_disjoint():
    test = load_object_set(OmegaConf.load(ROOT / "conf/objects/test.yaml").shapes)
    train = load_object_set(OmegaConf.load(ROOT / "conf/objects/train.yaml").shapes)
    assert set(test) == {"tri1", "butter", "hex"}
    assert len(train) == 18 and not set(train) & set(test)
    assert any(not s.is_convex for s in train.values())
    for s in [*test.values(), *train.values()]:
        assert 0.04 < np.ptp(s.outline, axis=0).max() < 0.2  # 4-20 cm across


def test_missing_csv_and_bad_entry_name_the_object(tmp_path):
    with pytest.raises(ShapeError, match="'ghost'.*not found"):
        load_object_set({"ghost": {"outline": str(tmp_path / "nope.csv")}})
    with pytest.raises(ShapeError, match="'noline'.*needs an 'outline'"):
        load_object_set({"noline": {"thickness": 0.01}})
    bad = tmp_path / "bad.csv"
    bad.write_text("x,y\n0,0\n0.1,zero\n")
    with pytest.raises(ShapeError, match="line 3"):
        load_object_set({"b": {"outline": str(bad)}})


def test_rasterised_encoding(test_shapes):
    hexagon = test_shapes["hex"]
    enc = rasterise(hexagon, size=100, extent=0.2)
    assert enc.shape == (100, 100, 6)
    px_area = (0.2 / 100) ** 2
    assert enc[..., 0].sum() * px_area == pytest.approx(hexagon.area, rel=0.03)
    ol = enc[..., 3] > 0
    n = enc[..., 4:6][ol]
    assert np.allclose(np.linalg.norm(n, axis=1), 1, atol=1e-5)
    # normals point inward: towards the centre of the image
    rows, cols = np.nonzero(ol)
    to_centre = np.stack([49.5 - cols, rows - 49.5], axis=1)
    assert (np.sum(n * to_centre, axis=1) > 0).mean() > 0.98
    # rotating the object by 90 deg rotates the mask
    enc90 = rasterise(hexagon, size=100, extent=0.2, theta=np.pi / 2)
    assert enc90[..., 0].sum() == pytest.approx(enc[..., 0].sum(), rel=0.02)


def test_elastic_table_pressure_is_centred_on_the_com(square):
    """A rigid object on an elastic table: linear, non-negative pressure whose centre is
    the COM; uniform (the same l) for the centred COM, a smaller l off centre."""
    assert square.limit_surface_ratio(pressure="elastic") == pytest.approx(
        square.limit_surface_ratio(), rel=1e-3)
    pts = square.interior_samples(4000, seed=3)
    for com in (square.centroid + [0.03, -0.01], square.centroid + [-0.04, 0.04]):
        w = foot_loads(pts, com)
        assert np.all(w >= 0) and w.sum() == pytest.approx(1.0)
        np.testing.assert_allclose(w @ pts, com, atol=1e-9)
        assert (square.limit_surface_ratio(com, pressure="elastic")
                < 0.95 * square.limit_surface_ratio(com))
    with pytest.raises(ValueError, match="pressure"):
        square.limit_surface_ratio(pressure="rigid")


def test_contains_of_many_points_is_the_crossing_rule(test_shapes):
    """The sorted sweep `contains` uses for many points on many vertices gives the small
    batches' crossing rule exactly: random points, vertices, edge midpoints, points level
    with vertices (horizontal edges included: a staircase outline)."""
    rng = np.random.default_rng(0)
    steps = [[0.1 - 0.005 * (i + j), 0.005 * (i + 1)] for i in range(10) for j in (0, 1)]
    stairs = Shape("stairs", [[0.0, 0.0], [0.1, 0.0], *steps, [0.0, 0.05]])
    shapes = [test_shapes["butter"], stairs]
    for shape in shapes:
        assert len(shape.outline) > 16
        o = shape.outline
        mid = (o + np.roll(o, -1, axis=0)) / 2
        level = np.column_stack([rng.uniform(o[:, 0].min(), o[:, 0].max(), len(o)), o[:, 1]])
        pts = np.concatenate([rng.uniform(o.min(0) - 0.01, o.max(0) + 0.01, (3000, 2)),
                              o, mid, level])
        ref = np.concatenate([shape.contains(chunk) for chunk in np.array_split(pts, 40)])
        got = shape.contains(pts)  # > 1000 points: the sweep
        assert np.array_equal(got, ref) and 0 < got.sum() < len(pts)
        assert np.array_equal(shape.contains(pts[:3000].reshape(-1, 4, 2)),
                              got[:3000].reshape(-1, 4))  # leading axes kept
