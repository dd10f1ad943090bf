from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape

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


# A handful of annotated samples, shared by the learned-affordance tests.
TINY_DATASET = ["progress=false", "n_train=8", "n_val=2", "n_test=1", "contacts.n=4",
                "+sim.world.image_width=64", "+sim.world.image_height=64", "flush_every=4"]


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory) -> Path:
    from datagen.generate import generate

    out = tmp_path_factory.mktemp("aff_data")
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        cfg = compose("datagen", overrides=[*TINY_DATASET, f"output_dir={out}"])
    return generate(cfg)


def train_cfg(out: Path, *overrides):
    """A `train` config writing into `out`, single-process, quiet."""
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose("train", overrides=[f"output_dir={out}", "num_workers=0",
                                           "trainer.enable_progress_bar=false", *overrides])
