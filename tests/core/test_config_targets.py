"""pushaff.core.config: a `_target_` node's keys are checked against its target when the
config is composed; a mistyped key fails naming itself and the closest known key."""

import pytest
from omegaconf import OmegaConf

from pushaff.core.config import accepted_keys, check_targets, locate
from pushaff.core.errors import ConfigError
from pushaff.objects.params import ObjectParams


def test_a_mistyped_key_is_named_with_its_nearest_known_key():
    cfg = OmegaConf.create({"a": {"b": {"_target_": "pushaff.objects.params.ObjectParams",
                                        "com": [0, 0], "mu_pushr": 0.3}}})
    with pytest.raises(ConfigError, match=r"a\.b\.mu_pushr: .*did you mean 'mu_pusher'"):
        check_targets(cfg)


def test_known_keys_nested_lists_and_kwargs_targets_pass():
    cfg = OmegaConf.create({
        "objs": [{"_target_": "pushaff.objects.params.ObjectParams", "com": [0, 0],
                  "mass": 1.0}],
        "free": {"_target_": "logging.basicConfig", "anything": 1},  # (**kwargs)
        "ref": "${objs}"})
    check_targets(cfg)
    bad = OmegaConf.create({"objs": [{"_target_": "pushaff.objects.params.ObjectParams",
                                      "weight": 1.0}]})
    with pytest.raises(ConfigError, match=r"objs\[0\]\.weight"):
        check_targets(bad)


def test_locate_and_accepted_keys():
    assert locate("pushaff.objects.params.ObjectParams") is ObjectParams
    assert accepted_keys(ObjectParams) == {"com", "mass", "mu_surface", "mu_pusher"}
    with pytest.raises(ConfigError, match="names nothing importable"):
        locate("pushaff.objects.nothing_here.Thing")
