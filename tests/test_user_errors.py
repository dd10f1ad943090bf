"""Bad inputs a user can fix end in one line that names the file or value and what to do:
the error types (pushaff.core.errors.UserError), their messages, the output directories, and the
entry points (exit status 2, one `error:` line on stderr, no traceback)."""

import datetime
import os
import subprocess
import sys
import warnings
from pathlib import Path

import h5py
import numpy as np
import pytest
from omegaconf import OmegaConf

from pushaff.core.entry import one_line
from pushaff.core.errors import ConfigError, InputFileError, UserError
from pushaff.data.dataset import DatasetError
from pushaff.logs import CorruptLogError, read_records
from pushaff.logs.__main__ import main as logs_main
from pushaff.objects.polygon import ShapeError
from pushaff.objects.sets import shape_from_config
from pushaff.objects.shape import Shape
from pushaff.perception.config import PerceptionError
from pushaff.perception.nets import load_net
from pushaff.perception.pipeline import Perception, check_rgb
from pushaff.planning.learned import CHECKPOINT_FORMAT, load_checkpoint

ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "pushaff/assets/checkpoints"
PY = sys.executable


# ---- files a user might give ----------------------------------------------------------
@pytest.fixture(scope="module")
def bad(tmp_path_factory) -> dict[str, Path]:
    """Bad files: garbage and truncated HDF5 / torch files, an images-only dataset, MCAP
    logs cut, random and with flipped bytes, an outline CSV in millimetres."""
    d = tmp_path_factory.mktemp("bad")
    rng = np.random.default_rng(0)
    files = {}
    files["garbage.h5"] = d / "garbage.h5"
    files["garbage.h5"].write_bytes(rng.bytes(4000))
    with h5py.File(d / "images_only.h5", "w") as f:  # contacts.n=0: a 0-size contact axis
        f["samples/contacts/point"] = np.zeros((4, 0, 2))
        f["samples/topdown"] = rng.random((4, 8, 8, 6)).astype(np.float32)
        f["padding"] = rng.random(20000)
    files["images_only.h5"] = d / "images_only.h5"
    data = files["images_only.h5"].read_bytes()
    files["cut.h5"] = d / "cut.h5"
    files["cut.h5"].write_bytes(data[:len(data) // 2])
    files["garbage.pt"] = d / "garbage.pt"
    files["garbage.pt"].write_bytes(rng.bytes(3000))
    files["cut.pt"] = d / "cut.pt"
    files["cut.pt"].write_bytes((CKPT / "affordance.pt").read_bytes()[:20000])
    # a finished episode log, then damaged copies
    from test_logs import write_episode  # noqa: PLC0415 (tests/ is on the path)

    shape = Shape("box", [[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03], [-0.05, 0.03]])
    logdir = d / "logs"
    good = logdir / "good.mcap"
    write_episode(good, shape, n=3, flush_every=2)
    raw = good.read_bytes()
    files["good.mcap"] = good
    files["cut.mcap"] = logdir / "cut.mcap"
    files["cut.mcap"].write_bytes(raw[:len(raw) // 2])
    flipped = bytearray(raw)
    i = len(raw) // 2
    flipped[i:i + 8] = bytes(b ^ 0xFF for b in flipped[i:i + 8])
    files["flipped.mcap"] = logdir / "flipped.mcap"
    files["flipped.mcap"].write_bytes(bytes(flipped))
    files["random.mcap"] = logdir / "random.mcap"
    files["random.mcap"].write_bytes(rng.bytes(3000))
    files["logs"] = logdir
    files["mm.csv"] = d / "mm.csv"
    files["mm.csv"].write_text("x,y\n-55,-40\n55,-40\n55,40\n-55,40\n")
    files["empty_dir"] = d / "empty"
    files["empty_dir"].mkdir()
    return files


# ---- 1. the error types ------------------------------------------------------------------
def test_project_error_types_are_user_errors():
    from training.data import DataError

    for cls in (ShapeError, PerceptionError, DataError, ConfigError, InputFileError):
        assert issubclass(cls, UserError) and issubclass(cls, ValueError)
    assert issubclass(DataError, DatasetError)


def test_dataset_error_is_a_user_error():
    assert issubclass(DatasetError, InputFileError)


def test_bad_config_values_are_config_errors():
    from pushaff.perception.pipeline import make_perception
    from pushaff.sim.world import SimConfig

    with pytest.raises(ConfigError, match=r"nope: not a key of .*build_perception"):
        make_perception(OmegaConf.create({
            "_target_": "pushaff.perception.pipeline.build_perception", "name": "oracle",
            "nope": 1}))
    with pytest.raises(ConfigError, match="table_texture 'wood'"):
        SimConfig(table_texture="wood")
    with pytest.raises(ConfigError, match="pressure 'x'"):
        Shape("sq", [[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]]).limit_surface_ratio(
            pressure="x")


def test_one_line_of_hydra_messages():
    msg = ("In 'eval': Could not find 'planner/nope'\n\nAvailable options in 'planner':\n"
           "\tana\n\tgeo\nConfig search path:\n\tprovider=hydra, path=pkg://hydra.conf")
    assert one_line(msg) == ("In 'eval': Could not find 'planner/nope'; Available options "
                             "in 'planner': ana, geo")
    assert one_line("Key 'x' is not in struct\n    full_key: x\n    object_type=dict") == \
        "Key 'x' is not in struct"


# ---- 2. errors name the file -------------------------------------------------------------
@pytest.mark.parametrize("name", ["garbage.h5", "cut.h5"])
def test_training_refuses_unreadable_hdf5(bad, name):
    from training.data import DataError, check_dataset

    with pytest.raises(DataError, match=f"{name}: not a readable HDF5 dataset"):
        check_dataset(bad[name])


def test_affordance_training_refuses_images_only_dataset(bad):
    from training.data import check_dataset

    check_dataset(bad["images_only.h5"])  # fine for the image nets
    with pytest.raises(UserError, match=r"images_only.h5: the dataset has no contacts "
                                        r"\(contacts.n=0.*python -m datagen"):
        check_dataset(bad["images_only.h5"], contacts=True)


@pytest.mark.parametrize("name", ["garbage.pt", "cut.pt"])
def test_unreadable_checkpoints_name_the_file(bad, name):
    with pytest.raises(InputFileError, match=f"{name}: not a readable torch affordance"):
        load_checkpoint(bad[name])
    with pytest.raises(InputFileError, match=f"{name}: not a readable torch segmentation"):
        load_net(bad[name], expected="segmentation")
    from training.train import finetune

    with pytest.raises(InputFileError, match=f"finetune_from=.*{name}: not a readable"):
        finetune(None, bad[name], "affordance")


def test_wrong_model_checkpoint_checked_before_constructing(monkeypatch):
    import pushaff.planning.learned as la

    def never(*a, **k):
        raise AssertionError("constructed before the format check")

    monkeypatch.setattr(la, "AffordanceNet", never)
    with pytest.raises(InputFileError, match=r"segmentation.pt is not an exported affordance "
                                             r"checkpoint \(format 'pushaff.segmentation/1'; "
                                             f"expected '{CHECKPOINT_FORMAT}'"):
        load_checkpoint(CKPT / "segmentation.pt")
    with pytest.raises(InputFileError, match="affordance.pt is not an exported vision net"):
        load_net(CKPT / "affordance.pt", expected="segmentation")


def test_missing_checkpoint_is_a_user_error_and_file_not_found(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.pt") as e:
        load_checkpoint(tmp_path / "missing.pt")
    assert isinstance(e.value, UserError)


def test_mcap_cut_random_and_corrupt(bad):
    with pytest.warns(UserWarning, match="unfinished"):
        records, complete = read_records(bad["cut.mcap"])
    assert records and not complete
    with pytest.raises(InputFileError, match="random.mcap: not a readable MCAP episode log"):
        read_records(bad["random.mcap"])
    with pytest.raises(CorruptLogError, match="flipped.mcap: corrupt MCAP file"):
        read_records(bad["flipped.mcap"])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert read_records(bad["good.mcap"])[1]


def test_logs_cli_summarises_a_directory(bad, capsys):
    assert logs_main([str(bad["logs"])]) == 1  # some are corrupt
    out = capsys.readouterr().out.splitlines()
    status = {Path(line.split(":")[0]).name: line.split(": ")[1].split(",")[0].split()[0]
              for line in out}
    assert status == {"cut.mcap": "UNFINISHED", "flipped.mcap": "CORRUPT",
                      "good.mcap": "OK", "random.mcap": "UNREADABLE"}
    assert logs_main([str(bad["good.mcap"])]) == 0


# ---- 3. confident wrong results ----------------------------------------------------------
def test_outline_in_millimetres_is_refused(bad):
    with pytest.raises(ShapeError, match=r"mm.csv\): outline coordinates are metres; this "
                                         r"one is 110 m across.*millimetres\? divide by 1000"):
        shape_from_config("mm", {"outline": str(bad["mm.csv"])})
    with pytest.raises(ShapeError, match="smaller than the pusher"):
        shape_from_config("dot", {"outline": [[0, 0], [0.004, 0], [0, 0.004]]})
    shape_from_config("ok", {"outline": [[0, 0], [0.1, 0], [0, 0.1]]})


def test_float_rgb_is_refused():
    rgb = np.random.default_rng(0).random((16, 16, 3)).astype(np.float32)
    with pytest.raises(PerceptionError,
                       match=r"float32 with values 0\.0\d+\.\.1; perception needs uint8 0\.\.255"):
        check_rgb(rgb)
    check_rgb((rgb * 255).astype(np.uint8))

    class Obs:
        mask = depth = None

    Obs.rgb = rgb
    with pytest.raises(PerceptionError, match="float32"):
        Perception().segment(Obs)


def test_sim_refuses_an_object_larger_than_its_workspace():
    from pushaff.sim.world import SimConfig, SimWorld

    big = Shape("big", [[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]])
    with SimWorld(SimConfig()) as w:
        with pytest.raises(ShapeError, match=r"'big' .* is 1 m across, larger than the sim "
                                             r"rig's workspace"):
            w.load_object(big, None)
        w.check_fits(Shape("ok", [[-0.08, -0.05], [0.08, -0.05], [0.08, 0.05], [-0.08, 0.05]]))


# ---- 4. output directories ---------------------------------------------------------------
def test_output_dirs_have_sub_second_resolution():
    dirs = {}
    for name in ("eval", "train"):
        h = OmegaConf.to_container(OmegaConf.load(ROOT / f"conf/{name}.yaml").hydra)
        dirs[f"{name} run"], dirs[f"{name} sweep"] = h["run"]["dir"], h["sweep"]["dir"]
    for p in sorted((ROOT / "conf/experiment").glob("*.yaml")):
        dirs[p.stem] = OmegaConf.to_container(OmegaConf.load(p))["hydra"]["sweep"]["dir"]
    for what, d in dirs.items():
        assert "${now:" in d and "%f" in d, (what, d)
        pattern = d.split("${now:")[1].split("}")[0]
        a, b = (datetime.datetime(2024, 1, 2, 3, 4, 5, us).strftime(pattern) for us in (1, 2))
        assert a != b, (what, d)  # two runs in the same second
    # datagen's is deterministic (resume), no time in it
    datagen = OmegaConf.to_container(OmegaConf.load(ROOT / "conf/datagen.yaml"))["hydra"]
    assert "now:" not in datagen["run"]["dir"]


# ---- entry points: status 2, one `error:` line, no traceback ------------------------------
def _entry_commands(bad, tmp: Path) -> dict[str, list[str]]:
    return {
        "datagen": ["-m", "datagen", "nokey=1", f"hydra.run.dir={tmp}/dg"],
        "training": ["-m", "training", "model=affordance", f"data={bad['garbage.h5']}",
                     f"hydra.run.dir={tmp}/tr"],
        "evaluation": ["-m", "evaluation", "planner=nope", f"hydra.run.dir={tmp}/ev"],
        "evaluation.mistyped_key": ["-m", "evaluation", "estimation=ekf",
                                    "+estimation.ekf.q_poss=1", f"hydra.run.dir={tmp}/ek"],
        "evaluation.demo": ["-m", "evaluation.demo", "nokey=1", "--out", str(tmp / "demo")],
        "pushaff.logs": ["-m", "pushaff.logs", str(bad["flipped.mcap"])],
        "evaluation.report": ["-m", "evaluation.report", str(bad["empty_dir"])],
        "evaluation.affordance_eval": ["-m", "evaluation.affordance_eval", "--figure-only",
                                       "--checkpoint", str(CKPT / "segmentation.pt"),
                                       "--out", str(tmp / "ae")],
        "evaluation.perception_eval": ["-m", "evaluation.perception_eval",
                                       str(bad["garbage.h5"])],
    }


EXPECT = {  # what the one line must name
    "datagen": "nokey", "training": "garbage.h5", "evaluation": "planner/nope",
    "evaluation.mistyped_key": "estimation.ekf.q_poss: not a key of "
                               "pushaff.estimation.ekf.EKFConfig",
    "evaluation.demo": "nokey", "pushaff.logs": "flipped.mcap: corrupt",
    "evaluation.report": "empty", "evaluation.affordance_eval": "segmentation.pt",
    "evaluation.perception_eval": "garbage.h5",
}


@pytest.fixture(scope="module")
def entry_runs(bad, tmp_path_factory):
    """Every entry point with a bad input, run concurrently (seconds each, mostly imports),
    plus training again with PUSHAFF_TRACE=1."""
    tmp = tmp_path_factory.mktemp("entry")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    for v in ("HYDRA_FULL_ERROR", "PUSHAFF_TRACE"):
        env.pop(v, None)
    cmds = _entry_commands(bad, tmp)
    procs = {k: subprocess.Popen([PY, *c], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, text=True) for k, c in cmds.items()}
    procs["trace"] = subprocess.Popen([PY, *cmds["training"]], cwd=ROOT,
                                      env={**env, "PUSHAFF_TRACE": "1"},
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out = {}
    for k, p in procs.items():
        stdout, stderr = p.communicate(timeout=300)
        out[k] = (p.returncode, stdout, stderr)
    return out


@pytest.mark.parametrize("entry", list(EXPECT))
def test_entry_point_prints_one_error_line(entry_runs, entry):
    rc, _, stderr = entry_runs[entry]
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert rc == 2, stderr
    assert len(errors) == 1 and EXPECT[entry] in errors[0], stderr
    assert "Traceback" not in stderr and "HYDRA_FULL_ERROR" not in stderr, stderr


def test_trace_variable_shows_the_traceback(entry_runs):
    rc, _, stderr = entry_runs["trace"]
    assert rc != 0 and "Traceback" in stderr and "garbage.h5" in stderr


@pytest.mark.parametrize("target, kwargs, key", [
    ("pushaff.estimation.ekf:EKFConfig.from_conf", {"substep": 0}, "estimation.ekf.substep"),
    ("pushaff.estimation.ekf:EKFConfig.from_conf", {"l_range": (0.1, 0.01)},
     "estimation.ekf.l_range"),
    ("pushaff.perception.pipeline:PerceptionConfig", {"size": 0}, "perception.size"),
    ("pushaff.sim:SimConfig", {"time_step": 0}, "rig.world.time_step"),
    ("pushaff.sim:SimConfig", {"push_speed": -0.02}, "rig.world.push_speed"),
    ("pushaff.rig.analytic:AnalyticRig", {"substep": 0}, "rig.substep"),
    ("pushaff.rig.base:PoseSensor", {"pos_std": -1}, "rig.pose_sensor.pos_std"),
])
def test_config_values_that_divide_or_sample_are_checked_at_load(target, kwargs, key):
    import importlib

    from pushaff.core.errors import ConfigError

    module, name = target.split(":")
    make = importlib.import_module(module)
    for part in name.split("."):
        make = getattr(make, part)
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        make(**kwargs)
