from pathlib import Path

import numpy as np
import pytest
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf, open_dict

from pushaff.core.geometry import to_world
from pushaff.core.paths import SHARED_DATA
from pushaff.objects.params import PUSHER_RADIUS
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape

ROOT = Path(__file__).resolve().parent.parent
# the MIT Push Dataset's real pushes beside the checkout (CI has them); tests on them skip,
# naming the folder, where they are absent
REAL_PUSHES = SHARED_DATA / "mit_push_real"
needs_real_pushes = pytest.mark.skipif(not REAL_PUSHES.is_dir(),
                                       reason=f"no real pushes at {REAL_PUSHES}")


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


@pytest.fixture(scope="session")
def train_cfg():
    """train_cfg(out, *overrides): a `train` config writing into `out`, single-process,
    quiet."""
    def make(out: Path, *overrides):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            return compose("train", overrides=[f"output_dir={out}", "num_workers=0",
                                               "trainer.enable_progress_bar=false", *overrides])
    return make


@pytest.fixture(scope="session")
def cfg_for():
    """cfg_for(tmp_path, overrides, name="run"): an `eval` config writing into
    tmp_path/name, without progress bars."""
    def make(tmp_path: Path, overrides, name: str = "run"):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose("eval", overrides=["progress=false", *overrides])
        with open_dict(cfg):
            cfg.output_dir = str(tmp_path / name)
        return cfg
    return make


@pytest.fixture(scope="session")
def push_at():
    """push_at(shape, pose, i, angle=0, length=0.03, radius): the world start of the pusher
    and its displacement for a push into outline sample i."""
    def make(shape, pose, i, angle=0.0, length=0.03, radius=PUSHER_RADIUS):
        p = to_world(np.asarray(pose), shape.points[i])
        c, s = np.cos(pose[2]), np.sin(pose[2])
        n = np.array([[c, -s], [s, c]]) @ shape.normals[i]
        ca, sa = np.cos(angle), np.sin(angle)
        return p - radius * n, length * (np.array([[ca, -sa], [sa, ca]]) @ n)
    return make
