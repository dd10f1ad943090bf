from pathlib import Path

import pytest
from omegaconf import OmegaConf

from pushaff.shapes import Shape, load_object_set

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def test_shapes() -> dict[str, Shape]:
    return load_object_set(OmegaConf.load(ROOT / "conf/objects/test.yaml").shapes)


@pytest.fixture(scope="session")
def square() -> Shape:
    return Shape("square", [[-0.045, -0.045], [0.045, -0.045], [0.045, 0.045], [-0.045, 0.045]])


@pytest.fixture(scope="session")
def ushape() -> Shape:
    return Shape("ushape", [[-0.05, -0.04], [0.05, -0.04], [0.05, 0.04], [0.02, 0.04],
                            [0.02, -0.01], [-0.02, -0.01], [-0.02, 0.04], [-0.05, 0.04]])
