"""An evaluation killed with SIGKILL keeps its finished trials and resumes to the table an
uninterrupted run writes."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd

from tests.conftest import ROOT

ARGS = ["-m", "evaluation", "trials=30", "only=[butter]", "task=mixed", "contacts=3",
        "progress=false"]
COLS = ["object", "trial", "seed", "success", "steps", "end_pos_err_mm", "end_rot_err_deg"]


def run(out, *extra, kill_after_rows=None):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    p = subprocess.Popen([sys.executable, *ARGS, f"hydra.run.dir={out}", *extra], cwd=ROOT,
                         env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    if kill_after_rows is None:
        assert p.wait(timeout=300) == 0, p.stderr.read().decode()[-2000:]
        return
    csv = out / "trials.csv"
    t0 = time.time()
    while time.time() - t0 < 300 and p.poll() is None:
        if csv.exists() and len(csv.read_text().splitlines()) > kill_after_rows:
            break
        time.sleep(0.02)
    p.send_signal(signal.SIGKILL)
    p.wait()


def test_killed_evaluation_resumes_to_the_uninterrupted_table(tmp_path):
    run(tmp_path / "whole")
    cut = tmp_path / "cut"
    run(cut, kill_after_rows=6)
    kept = pd.read_csv(cut / "trials.csv")
    assert 6 <= len(kept) < 30  # finished trials survive the kill, each row whole
    assert kept.steps.notna().all()
    run(cut, "resume=true", kill_after_rows=len(kept) + 8)  # killed again
    run(cut, "resume=true")
    a, b = (pd.read_csv(d / "trials.csv") for d in (tmp_path / "whole", cut))
    pd.testing.assert_frame_equal(a[COLS], b.sort_values("trial", ignore_index=True)[COLS])
    assert pd.read_csv(cut / "summary.csv").trials[0] == 30
