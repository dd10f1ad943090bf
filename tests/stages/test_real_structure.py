"""Structural variants of the rollout on real pushes (evaluation.real_structure): the rim
pressure's l, the measured slide-off, and the disk tip against a point tip on the
held-out shared pushes."""

from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import open_dict

from evaluation.real_models import Params, make_case
from evaluation.real_structure import (
    measured_slide_off,
    model_slide_off,
    rim_l_scale,
    run,
    score_group,
    variant_parts,
)
from pushaff.core.errors import ConfigError
from pushaff.data.mitpush import mit_shapes, read_pushes
from tests.conftest import REAL_PUSHES, needs_real_pushes

ROOT = Path(__file__).resolve().parents[2]
RECT1 = "plywood/rect1/motion_surface=plywood_shape=rect1_a=0_v=100_i={}_s={}_t={}.json"


def stage_cfg(tmp_path, *overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("real_structure", overrides=[f"data={REAL_PUSHES}", *overrides])
    with open_dict(cfg):
        cfg.output_dir = str(tmp_path)
    return cfg


def test_rim_pressure_of_a_square(square):
    # mean distance of a square's outline to its centre over that of its area: both are
    # a (sqrt 2 + asinh 1) times 1/2 and 1/3, so 3/2
    assert rim_l_scale(square) == pytest.approx(1.5, rel=5e-3)


def test_variant_keys_are_checked():
    assert variant_parts("v", {"radius": 0, "pressure": "rim"}) == ({"radius": 0.0}, "rim")
    with pytest.raises(ConfigError, match="variants.v: keys are"):
        variant_parts("v", {"radius_mm": 4.75})
    with pytest.raises(ConfigError, match="variants.v: keys are"):
        variant_parts("v", {"pressure": "elastic"})


@needs_real_pushes
def test_slide_off_measured_and_modelled():
    shapes = mit_shapes()
    off, on = (make_case(read_pushes(REAL_PUSHES / RECT1.format(*k), shapes)[0][0])
               for k in (("1.000", "0.900", "-1.396"), ("0.000", "0.000", "0.000")))
    # 80 deg off the normal near a corner the tip slides off (34 mm off the outline at
    # the end); straight at the middle of a side it stays in contact
    assert measured_slide_off(off, 0.002) and not measured_slide_off(on, 0.002)
    assert model_slide_off(off, Params(), {}, 0.001)
    assert not model_slide_off(on, Params(), {}, 0.001)


@needs_real_pushes
def test_the_disk_tip_beats_a_point_tip_on_held_out_pushes(tmp_path):
    """Measured, nominal parameters, butter's 7 held-out pushes: median end error 2.88 mm
    with the 4.75 mm disk, 6.16 mm with a point (all 17 held-out: 2.11 and 5.74)."""
    cfg = stage_cfg(tmp_path, "fits=[nominal]")
    pushes, _ = read_pushes(REAL_PUSHES / "abs/butter", mit_shapes())
    cases = [make_case(p) for p in pushes]
    err = {}
    for name in ("today", "point_tip"):
        rows = [r for r in score_group(cases, name, cfg.variants[name], cfg)
                if r["split"] == "holdout"]
        assert len(rows) == 7
        err[name] = np.median([r["end_pos_err_mm"] for r in rows])
    assert err["today"] < 0.7 * err["point_tip"]


def test_unknown_fit_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="fits"):
        run(stage_cfg(tmp_path, "fits=[cv]"))
