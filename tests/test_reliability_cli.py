"""The input classes of docs/guide/reliability.md's command-line table, run as a user runs them:
each case's exit status and the line it prints. The table between the `cli-table` markers
of docs/guide/reliability.md is these runs' output (`PUSHAFF_WRITE_TABLE=1` rewrites it); a test
fails when the doc and the commands disagree.

Cheap by design: rig=analytic, one trial per object, the committed sample logs; the
commands that do not share an output directory run two at a time."""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs/guide/reliability.md"
PY = sys.executable
LOG = "pushaff/assets/logs/hardware_sim-sim/tri1_real_rig_ana_k3_t000.mcap"
SEG = "pushaff/assets/checkpoints/segmentation.pt"
EVAL = ["-m", "evaluation", "rig=analytic", "progress=false"]
REPLAY = ["-m", "evaluation.replay", "progress=false", "write_mcap=false"]
BASE = ["trials=2", "only=[hex,tri1]"]  # the run the resume cases continue


@dataclass
class Case:
    id: str
    input: str  # the input class, as docs/guide/reliability.md names it
    args: list  # after `python`; {tmp} is the module's directory
    rc: int
    line: str  # a regex the last line of stderr (or stdout, `stream`) must match
    stream: str = "stderr"
    resume: bool = False  # runs on a copy of the base run


CASES = [
    Case("lrn_checkpoint", "wrong checkpoint for planner=lrn",
         [*EVAL, "trials=1", "only=[hex]", "planner=lrn", f"planner.checkpoint={SEG}"], 2,
         r"error: planner=lrn planner\.checkpoint=.*segmentation\.pt: .* is not an exported "
         r"affordance checkpoint"),
    Case("pushnet_checkpoint", "wrong checkpoint for planner=pushnet",
         [*EVAL, "trials=1", "only=[hex]", "planner=pushnet", f"planner.checkpoint={SEG}"], 2,
         r"error: planner=pushnet planner\.checkpoint=.*: pushnet: .* is not a Push-Net "
         r"checkpoint \(format 'pushaff\.segmentation/1'"),
    Case("viz_port", "invalid viz.port",
         [*EVAL, "trials=1", "only=[hex]", "viz=live", "viz.port=99999"], 2,
         r"error: viz\.port=99999 must be a TCP port 0\.\.65535"),
    Case("nan_task", "a NaN task", [*EVAL, "trials=1", "only=[hex]", "task.rotation=nan"], 2,
         r"error: task\.translation=\[0\.2, 0\.0\], task\.rotation=nan: the task needs a "
         r"finite translation"),
    Case("absurd_count", "objects=novel objects.generator.n=100000000",
         [*EVAL, "trials=1", "objects=novel", "objects.generator.n=100000000"], 2,
         r"error: objects\.generator\.n=100000000: from 1 to 1000 shapes"),
    Case("unwritable_out", "an output directory that cannot be made",
         [*EVAL, "trials=1", "only=[hex]", "hydra.run.dir={tmp}/a_file/out"], 2,
         r"error: cannot write .*a_file/out: Not a directory; what finished before is kept"),
    Case("trial_fault", "a frame perception cannot read (a trial-level fault: a row)",
         [*EVAL, "trials=1", "only=[hex]", "rig=sim", "estimation=ekf", "perception=cnn",
          "rig.world.camera_target=[1.0,1.0]"], 0,
         r"warning: 1 of 1 trials failed on an error \(raised, or a frame perception could "
         r"not read\); their errors are in the error column of trials\.csv"),
    Case("resume_task", "resume=true with another task",
         [*EVAL, *BASE, "resume=true", "task=rotation"], 2,
         r"error: resume=true: .* was run with another config; differing keys: task\.name "
         r"\(translation -> rotation\)", resume=True),
    Case("resume_planner", "resume=true with another planner",
         [*EVAL, *BASE, "resume=true", "planner=geo"], 2,
         r"differing keys: planner\.method \(ana -> geo\)", resume=True),
    Case("resume_seed", "resume=true with another seed",
         [*EVAL, *BASE, "resume=true", "seed=1"], 2, r"differing keys: seed \(0 -> 1\)",
         resume=True),
    Case("resume_objects", "resume=true with another object set",
         [*EVAL, *BASE, "resume=true", "objects=train"], 2,
         r"differing keys: objects\.shapes\.\w+", resume=True),
    Case("resume_estimation", "resume=true with another estimator",
         [*EVAL, *BASE, "resume=true", "estimation=ekf"], 2,
         r"differing keys: .*estimation\.name \(ground_truth -> ekf\)", resume=True),
    Case("resume_fewer", "resume=true with fewer trials than kept",
         [*EVAL, "trials=1", "only=[hex,tri1]", "resume=true"], 0,
         r"trials\.csv and summary\.csv in ", stream="stdout", resume=True),
    Case("replay_all_bad", "replay where every log is skipped",
         [*REPLAY, "logs={tmp}/bad_logs"], 2,
         r"error: nothing replayed: all 2 logs were skipped \(first: .*\); the reasons are "
         r"in .*report\.md"),
    Case("replay_override", "replay with a bad checkpoint override",
         [*REPLAY, f"logs={LOG}", "planner=lrn", f"planner.checkpoint={SEG}"], 2,
         r"error: planner=lrn planner\.checkpoint=.*segmentation\.pt: .* is not an exported "
         r"affordance checkpoint"),
    Case("replay_truncated", "replay of a truncated log",
         [*REPLAY, "logs={tmp}/cut.mcap"], 0,
         r"warning: .*cut\.mcap: unfinished log \(its writer did not close it\), replayed "
         r"up to the cut \(\d+ steps\)"),
    Case("logs_version", "`python -m pushaff.logs <dir>` with a log of another format version",
         ["-m", "pushaff.logs", "{tmp}/v7"], 1,
         r"1 of 1 logs under .* are corrupt or unreadable"),
    Case("render_version", "`python -m pushaff.logs render` of a log of another format version",
         ["-m", "pushaff.logs", "render", "{tmp}/v7/v7.mcap", "--out", "{tmp}/v7.gif"], 2,
         r"error: .*v7\.mcap: log format version 7; this pushaff reads versions \[1, 2\]"),
    Case("calibrate_K", "`pushaff.hardware.calibration` with a malformed --K",
         ["-m", "pushaff.hardware.calibration", "--image", "{tmp}/board.png", "--K", "900,900"], 2,
         r"error: --K=900,900: give 4 comma-separated finite numbers"),
    Case("calibrate_swapped_K", "`pushaff.hardware.calibration` with fx,fy and cx,cy swapped",
         ["-m", "pushaff.hardware.calibration",
          "--image", "{tmp}/board.png", "--K", "640,360,900,900"],
         2, r"error: --K=640,360,900,900: the principal point cx, cy must lie inside"),
    Case("calibrate_nan_touch", "`pushaff.hardware.calibration` with NaN in the touch CSV",
         ["-m", "pushaff.hardware.calibration",
          "--image", "{tmp}/board.png", "--K", "900,900,640,360",
          "--touch", "{tmp}/touch_nan.csv", "--out", "{tmp}/cal_nan.yaml"], 2,
         r"error: .*touch_nan\.csv: row 2, arm_y=.*nan.* is not a finite number"),
    Case("calibrate_mm_touch", "`pushaff.hardware.calibration` with touch points in millimetres",
         ["-m", "pushaff.hardware.calibration",
          "--image", "{tmp}/board.png", "--K", "900,900,640,360",
          "--touch", "{tmp}/touch_mm.csv", "--out", "{tmp}/cal_mm.yaml"], 2,
         r"error: .*touch_mm\.csv: a touch-point coordinate of \d+ m: .*millimetres\? "
         r"divide by 1000"),
    Case("sim_camera", "a `rig.world` camera that renders no table",
         [*EVAL, "trials=1", "only=[hex]", "rig=sim", "+rig.world.camera_height=5"], 2,
         r"error: rig\.world\.near=0\.5 m, far=3\.0 m: the table is 5 m from the camera"),
    Case("calibration_below", "a calibration file with the camera below the table",
         [*EVAL, "trials=1", "only=[hex]", "rig=hardware_sim",
          "rig.calibration={tmp}/below.yaml"], 2,
         r"error: .*below\.yaml: the camera is at z=-0\.\d+ m, .* must be above the table"),
]


def _lines(text: str) -> list[str]:
    return [ln for ln in text.splitlines() if ln.strip()]


def _make_inputs(tmp: Path) -> None:
    """The files the cases name: a regular file where a directory is asked for, bad logs,
    a board image, touch CSVs, a calibration with the camera below the table."""
    import cv2

    from pushaff import logs
    from pushaff.hardware.calibration import Board, Calibration
    from pushaff.objects.shape import Shape
    from pushaff.rig.base import Observation
    from tests.hardware.test_calibrate import poses, synth

    (tmp / "a_file").write_text("not a directory\n")
    raw = (ROOT / LOG).read_bytes()
    (tmp / "cut.mcap").write_bytes(raw[: len(raw) * 2 // 3])
    (tmp / "bad_logs").mkdir()
    (tmp / "bad_logs/random.mcap").write_bytes(np.random.default_rng(0).bytes(3000))
    (tmp / "bad_logs/empty.mcap").write_bytes(b"")
    (tmp / "v7").mkdir()
    shape = Shape("box", [[-0.05, -0.03], [0.05, -0.03], [0.05, 0.03], [-0.05, 0.03]])
    version = logs.recorder.FORMAT_VERSION
    logs.recorder.FORMAT_VERSION = 7
    try:
        with logs.EpisodeRecorder(tmp / "v7/v7.mcap", {}, shape, np.zeros(3)) as rec:
            rec.observation(Observation(time=0.0, pose=np.zeros(3)))
    finally:
        logs.recorder.FORMAT_VERSION = version
    R, t = next(poses(1, seed=4))
    cv2.imwrite(str(tmp / "board.png"), synth(R, t))
    ids, header = [0, 8, 40], "corner,arm_x,arm_y,arm_z\n"
    table = Board().table_points(ids) + [0.3, 0.1, -0.02]
    rows = [f"{i},{x},{y},{z}\n" for i, (x, y, z) in zip(ids, table)]
    (tmp / "touch_nan.csv").write_text(header + rows[0] + "8,0.2,nan,0\n" + rows[2])
    (tmp / "touch_mm.csv").write_text(header + "".join(
        f"{i},{x * 1000:.0f},{y * 1000:.0f},{z * 1000:.0f}\n" for i, (x, y, z) in
        zip(ids, table)))
    below = np.eye(4)
    below[2, 3] = -0.5  # 0.5 m under the table, looking up
    Calibration(below, np.eye(4), residuals={"board_reproj_px": 0.2}).save(tmp / "below.yaml")


def _start(case: Case, tmp: Path, out: Path) -> subprocess.Popen:
    args = [a.replace("{tmp}", str(tmp)) for a in case.args]
    if not any(a.startswith("hydra.run.dir=") for a in args) and args[1] in (
            "evaluation", "evaluation.replay"):
        args.append(f"hydra.run.dir={out}")
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT))
    for v in ("HYDRA_FULL_ERROR", "PUSHAFF_TRACE"):
        env.pop(v, None)
    return subprocess.Popen([PY, *args], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Every case run once: {id: (returncode, stdout, stderr, output dir)}, after the base
    run the resume cases continue (each on its own copy of it)."""
    tmp = tmp_path_factory.mktemp("cli")
    _make_inputs(tmp)
    base = tmp / "base"
    p = _start(Case("base", "", [*EVAL, *BASE], 0, ""), tmp, base)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    results, queue = {}, list(CASES)
    while queue:  # two at a time: the machine's cores are shared
        batch, queue = queue[:2], queue[2:]
        started = []
        for case in batch:
            where = tmp / "out" / case.id
            if case.resume:
                shutil.copytree(base, where)
            started.append((case, where, _start(case, tmp, where)))
        for case, where, proc in started:
            o, e = proc.communicate(timeout=300)
            results[case.id] = (proc.returncode, o, e, where)
    return results


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_each_input_gets_its_exit_status_and_line(runs, case):
    rc, out, err, _ = runs[case.id]
    assert "Traceback" not in err, err
    assert rc == case.rc, err
    text = out if case.stream == "stdout" else err
    lines = _lines(text)
    if case.id == "replay_truncated":  # the warning, then the table on stdout
        lines = [ln for ln in lines if ln.startswith("warning:")]
    assert lines and re.search(case.line, lines[-1]), text
    if case.rc == 2:
        assert sum(ln.startswith("error:") for ln in _lines(err)) == 1, err


def test_a_refused_resume_changes_nothing_and_fewer_trials_report_only_those(runs):
    base = Path(runs["resume_task"][3]).parent.parent / "base"
    saved = {n: hashlib.sha256((base / n).read_bytes()).hexdigest()
             for n in ("eval_config.yaml", "run_fingerprint.json", "trials.csv")}
    for case in CASES:
        if case.resume and case.rc == 2:
            where = runs[case.id][3]
            assert {n: hashlib.sha256((where / n).read_bytes()).hexdigest()
                    for n in saved} == saved, case.id
    fewer = runs["resume_fewer"][3]
    assert pd.read_csv(fewer / "summary.csv").trials.tolist() == [1, 1]  # as asked
    assert len(pd.read_csv(fewer / "trials.csv")) == 4  # the kept rows stay
    assert (fewer / "eval_config.yaml").read_bytes() == (base / "eval_config.yaml").read_bytes()


def test_a_trial_level_fault_is_a_row_and_the_run_goes_on(runs):
    t = pd.read_csv(runs["trial_fault"][3] / "trials.csv")
    assert len(t) == 1 and t.success[0] == 0
    assert t.error[0].startswith("PerceptionError: no object found")


def test_failed_config_writes_no_run_record(runs):
    """A config error found before the first trial leaves no trials and no saved config
    that a later resume would take for the run's."""
    for cid in ("lrn_checkpoint", "pushnet_checkpoint", "calibration_below"):
        where = runs[cid][3]
        assert not (where / "trials.csv").exists() and not (where / "eval_config.yaml").exists()


def test_two_replays_into_one_directory(tmp_path):
    """The second is refused while the first holds the lock; the first's output is whole."""
    out = tmp_path / "replay"
    first = _start(Case("a", "", [*REPLAY[:-1], f"logs={LOG}"], 0, ""), tmp_path, out)
    deadline = time.monotonic() + 120
    while not (out / ".lock").exists():  # the first holds the directory
        assert first.poll() is None and time.monotonic() < deadline, first.communicate()
        time.sleep(0.05)
    second = _start(Case("b", "", [*REPLAY, f"logs={LOG}"], 0, ""), tmp_path, out)
    _, err2 = second.communicate(timeout=120)
    _, err1 = first.communicate(timeout=300)
    assert first.returncode == 0, err1
    assert second.returncode == 2 and "Traceback" not in err2
    assert re.search(r"error: replay: .* is in use by another writer: pid \d+", err2), err2
    steps = pd.read_csv(out / "replay.csv")
    assert steps.log.nunique() == 1 and len(steps) >= 2
    assert (steps.replay_vs_online < 1e-9).all()
    assert "1 episodes replayed" in (out / "report.md").read_text()
    from pushaff.logs import read_records

    replays = list((out / "logs").rglob("*.replay.mcap"))
    assert len(replays) == 1 and read_records(replays[0])[1]  # finished, not cut
    assert not (out / ".lock").exists()


# ---- the doc's table --------------------------------------------------------------------
def _shown(case: Case, runs, tmp: Path) -> str:
    rc, out, err, _ = runs[case.id]
    text = out if case.stream == "stdout" else err
    lines = [ln for ln in _lines(text) if re.search(case.line, ln)]
    line = lines[-1] if lines else ""
    line = line.replace(str(tmp), "<tmp>").replace(str(ROOT) + "/", "")
    return line if len(line) <= 240 else line[:237] + "..."


def _command(case: Case) -> str:
    return " ".join(["python", *case.args]).replace("{tmp}", "<tmp>")


def table(runs) -> str:
    tmp = Path(runs[CASES[0].id][3]).parent.parent
    rows = ["| input | command | exit | message |", "|---|---|---|---|"]
    for c in CASES:
        msg = _shown(c, runs, tmp).replace("|", "\\|")
        rows.append(f"| {c.input} | `{_command(c)}` | {runs[c.id][0]} | `{msg}` |")
    return "\n".join(rows)


def test_the_doc_table_is_these_runs(runs):
    text = DOC.read_text()
    start, end = "<!-- cli-table: tests/test_reliability_cli.py -->", "<!-- /cli-table -->"
    assert start in text and end in text, f"{DOC} has no cli-table block"
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    want = table(runs)
    if os.environ.get("PUSHAFF_WRITE_TABLE"):
        DOC.write_text(f"{head}{start}\n{want}\n{end}{tail}")
    got = text.split(start, 1)[1].split(end, 1)[0].strip()
    # the message columns hold paths and pids of one run: compare up to those
    def norm(s):
        return re.sub(r"pid \d+|\d{4}-\d\d-\d\dT[\d:+]+|\d+\.\d+e?-?\d*", "#", s)

    assert norm(got) == norm(want)
