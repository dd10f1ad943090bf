"""Evaluation trials over objects x tasks for one planner configuration.

`evaluate(cfg)` writes trials.csv (one row per trial) and summary.csv (one row per object x
task x planner x contacts x goal x estimation) into cfg.output_dir (docs/design.md §4).
"""

from __future__ import annotations

import csv
import io
import logging
import math
import os
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, ListConfig, OmegaConf, open_dict
from tqdm import tqdm

from evaluation.resume import check_resumed, save_run
from evaluation.trial import EpisodeResult, RecordingHook, TaskGoal, TrialMetrics
from pushaff.agent import Episode, build_controller
from pushaff.agent.build import build_planner, make_rig
from pushaff.core.errors import ConfigError, InputFileError, blame
from pushaff.core.lock import OutputLock
from pushaff.core.threads import limit_threads
from pushaff.objects.params import ObjectParams
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape
from pushaff.perception.pipeline import make_perception
from pushaff.rig.base import Placement

log = logging.getLogger(__name__)
GROUP = ["object", "task", "planner", "contacts", "goal", "estimation"]


def select_shapes(cfg: DictConfig) -> dict[str, Shape]:
    shapes = load_object_set(cfg.objects.shapes)
    if cfg.get("only"):
        missing = [n for n in cfg.only if n not in shapes]
        if missing:
            raise ConfigError(f"only={list(cfg.only)}: {missing} not in the object set "
                             f"(has {list(shapes)})")
        shapes = {n: shapes[n] for n in cfg.only}
    return shapes


def random_com(shape: Shape, margin: float, seed: int) -> np.ndarray:
    """A COM uniform inside the outline shrunk by `margin` (an object whose COM is at its
    very edge tips over; the pybullet object's support feet stay inside by 1.5 mm)."""
    for k in range(50):
        pts = shape.interior_samples(64, seed=seed + k)
        ok = pts[shape.signed_distance(pts) < -margin]
        if len(ok):
            return ok[0]
    raise ConfigError(f"com.margin={margin}: no point of '{shape.name}' that far inside")


def trial_setup(cfg: DictConfig, shape: Shape, trial: int):
    """Start pose, goal, object parameters and planner rng of one trial, all from seeds."""
    orient, seed_idx = trial % cfg.orientations, trial // cfg.orientations
    seed = int(cfg.seed) + seed_idx
    rng = np.random.default_rng([seed, orient, zlib.crc32(shape.name.encode())])
    theta0 = 2 * np.pi * orient / cfg.orientations
    start = np.array([0.0, 0.0, theta0])
    goal = start + np.array([*cfg.task.translation, cfg.task.rotation])
    op = cfg.object_params
    com, mass = shape.centroid.copy(), float(op.mass)
    if shape.is_weighted:  # weights and hollows (object set): their mass and COM
        mass, com = shape.mass_properties(shape.body_mass or mass)
    if cfg.com.name == "random":
        com = random_com(shape, float(cfg.com.get("margin", 0.0)), int(rng.integers(2**31)))
    params = ObjectParams(com=com, mass=mass, mu_surface=op.mu_surface,
                          mu_pusher=op.mu_pusher)
    return start, goal, params, rng, seed


def trial_ids(cfg: DictConfig) -> list[int]:
    """`trial_ids` (to rerun single episodes, e.g. failures from trials.csv) or all of
    0..trials-1; a trial's setup depends only on its index."""
    ids = cfg.get("trial_ids")
    if ids is None:
        return list(range(int(cfg.trials)))
    ids = [ids] if isinstance(ids, int) else list(ids)
    bad = [t for t in ids if not isinstance(t, int) or t < 0]
    if bad or not ids:
        raise ConfigError(f"trial_ids={ids}: give non-negative trial indices (as in "
                         "trials.csv), e.g. trial_ids=[39,59]")
    return ids


def _recorder(cfg: DictConfig, shape, goal, row):
    from pushaff.logs import EpisodeRecorder, recorder_options

    path = Path(cfg.output_dir) / "logs" / (
        f"{row['object']}_{row['task']}_{row['planner']}_k{row['contacts']}"
        f"_t{row['trial']:03d}.mcap")
    path.parent.mkdir(parents=True, exist_ok=True)
    meta = dict(row, rig=cfg.rig.name, com=cfg.com.name)
    pc = perception_config(cfg)
    if pc is not None and pc.get("segmentation"):  # replay takes the checkpoints it names
        meta.update(segmentation=str(pc.segmentation), shape=str(pc.get("shape")))
    return EpisodeRecorder(path, meta, shape, goal, **recorder_options(cfg))


def perception_config(cfg: DictConfig):
    """The perception group, with `auto` resolved: perception in the loop when the planner
    uses an estimate and the rig has a camera."""
    pc = cfg.get("perception")
    if pc is None or pc.name != "auto":
        return pc
    if cfg.estimation.name in ("ground_truth", "tracker") or "render" not in cfg.rig:
        return None
    return pc


def pair_estimation(cfg: DictConfig) -> None:
    """A sweep that pairs planners with estimators (`estimation_for.<planner method>`: an
    estimation config, e.g. experiment=goal_sizes's Push-Net on perception's poses while
    ana and lrn use the EKF): that planner's estimator replaces `estimation` in `cfg`."""
    est = (cfg.get("estimation_for") or {}).get(cfg.planner.method)
    if est is None:
        return
    if not isinstance(est, DictConfig) or "name" not in est:
        raise ConfigError(f"estimation_for.{cfg.planner.method}={est}: an estimation config "
                          "(e.g. '- /estimation@estimation_for.pushnet: perceived' in the "
                          "experiment's defaults)")
    with open_dict(cfg):
        cfg.estimation = est


def check_config(cfg: DictConfig) -> None:
    """Counts and ranges a run divides or samples by, checked before any trial."""
    for key in ("trials", "orientations", "contacts", "task.max_steps"):
        v = OmegaConf.select(cfg, key)
        if not (isinstance(v, int) and v >= 1):
            raise ConfigError(f"{key}={v} must be a whole number >= 1")
    if cfg.get("goal_frame", "outline") not in ("outline", "start"):
        raise ConfigError(f"goal_frame={cfg.goal_frame} is not outline or start")
    margin = cfg.com.get("margin", 0.0)
    if margin is not None and float(margin) < 0:
        raise ConfigError(f"com.margin={margin} must be >= 0 (m)")
    check_task(cfg.task)
    check_viz(cfg.get("viz") or {})


def check_task(task) -> None:
    """A task's translation (x, y) and rotation as finite numbers (a NaN goal would reach
    the planner's sampling as NaN probabilities)."""
    t, r = task.get("translation"), task.get("rotation")
    vals = [*t, r] if isinstance(t, (list, ListConfig)) and len(t) == 2 else None
    if vals is None or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in vals):
        raise ConfigError(f"task.translation={t}, task.rotation={r}: the task needs a finite "
                          "translation [x, y] (m) and rotation (rad)")


def check_viz(viz) -> None:
    """viz=live's port as a TCP port (0: a free one), before any trial is run."""
    if viz.get("name") != "live":
        return
    port = viz.get("port")
    if not (isinstance(port, int) and not isinstance(port, bool) and 0 <= port <= 65535):
        raise ConfigError(f"viz.port={port} must be a TCP port 0..65535 (0: a free one)")


def check_before_trials(cfg: DictConfig, shapes: dict[str, Shape], rig, perception) -> None:
    """The controller of the first trial built once before any trial is run: a planner's
    checkpoint that does not load (the same for every trial) ends the run here, naming
    the override, instead of failing each trial."""
    shape = next(iter(shapes.values()))
    ckpt = cfg.planner.get("checkpoint")
    what = f"planner={cfg.planner.method}" + (f" planner.checkpoint={ckpt}" if ckpt else "")
    rng = np.random.default_rng(int(cfg.seed))
    with blame(what):
        build_planner(cfg, shape, rng)
    build_controller(cfg, shape, rng, perception, truth=rig.truth, hide_truth=rig.hide_truth)
    if cfg.get("record") or (cfg.get("viz") or {}).get("name") == "live":
        from pushaff.logs import recorder_options

        recorder_options(cfg)  # viz=live: its server is started (a taken port is refused)


class TrialsFile:
    """trials.csv, one row appended (and flushed to disk) per finished trial, so a crash, a
    kill or Ctrl-C loses no finished trial. `resume`: keep the rows there and skip their
    trials (a trial that had raised, or a row cut by a kill mid-write, is run again; the
    kept rows are rewritten atomically first); otherwise an existing file is refused."""

    def __init__(self, path: Path, resume: bool):
        self.path, self.done = Path(path), set()
        self.old, self.columns = pd.DataFrame(), None
        if self.path.exists() and self.path.stat().st_size > 0:
            if not resume:
                raise ConfigError(f"{self.path} exists: resume=true continues that run, "
                                  "or give another hydra.run.dir")
            self._keep_finished()
        self.rows: list[dict] = []
        self._file = None

    def _keep_finished(self) -> None:
        text = self.path.read_text()
        text = text[: text.rfind("\n") + 1]  # a row cut by a kill mid-write: dropped
        if not text:  # killed while writing the header: nothing finished
            self.path.unlink()
            return
        old = pd.read_csv(io.StringIO(text), keep_default_na=False, na_values=[""])
        if "error" in old:  # a trial that raised runs again; one perception ended stays
            old = old[old.error.isna() | old.error.astype(str).str.startswith("perception:")]
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", newline="") as f:
            old.to_csv(f, index=False)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)
        self.old, self.columns = old, list(old.columns)
        self.done = set(zip(old.object.astype(str), old.trial.astype(int)))

    def append(self, row: dict) -> None:
        try:
            self._append(row)
        except OSError as e:  # a full disk: named, the rows before it are whole on disk
            raise OSError(e.errno, e.strerror, str(self.path)) from e

    def _append(self, row: dict) -> None:
        if self._file is None:
            self._file = open(self.path, "a", newline="")
            self._writer = csv.DictWriter(self._file, fieldnames=self.columns or list(row),
                                          extrasaction="ignore")
            if self.columns is None:
                self._writer.writeheader()
        self._writer.writerow({k: ("" if _isnan(v) else v) for k, v in row.items()})
        self._file.flush()
        os.fsync(self._file.fileno())
        self.rows.append(row)

    def table(self, asked=None) -> pd.DataFrame:
        """The kept and new rows; `asked`: only those of these (object, trial) pairs (a
        resume with fewer trials, or another `only`, reports what it was asked)."""
        t = pd.concat([self.old, pd.DataFrame(self.rows)], ignore_index=True)
        if asked is None or not len(t):
            return t
        keys = zip(t.object.astype(str), t.trial.astype(int))
        return t[[k in asked for k in keys]].reset_index(drop=True)

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def finished_rows(path: Path) -> bool:
    """Whether trials.csv at `path` holds a whole row below its header."""
    if not path.exists():
        return False
    text = path.read_text()
    return text[: text.rfind("\n") + 1].count("\n") > 1


def _isnan(v) -> bool:
    return isinstance(v, float) and v != v


def evaluate(cfg: DictConfig) -> pd.DataFrame:
    """Run all trials; returns the summary table (also written to disk). One run per
    output directory at a time (pushaff.core.lock)."""
    pair_estimation(cfg)
    check_config(cfg)
    limit_threads(cfg.get("threads", 1))
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    with OutputLock(out, what="evaluation"):
        return _evaluate(cfg, out)


def _evaluate(cfg: DictConfig, out: Path) -> pd.DataFrame:
    path, resume = out / "trials.csv", bool(cfg.get("resume", False))
    kept = finished_rows(path)
    if kept and not resume:
        raise ConfigError(f"{path} exists: resume=true continues that run, "
                          "or give another hydra.run.dir")
    if kept:  # before the kept rows are touched, or another object set is loaded
        check_resumed(out, _with_render(cfg))
    shapes = select_shapes(cfg)
    perception = loop_perception(cfg)
    rig = make_rig(cfg.rig)
    try:
        check_truth(cfg, rig, perception)
        check_before_trials(cfg, shapes, rig, perception)
        if not kept:
            save_run(out, cfg)
        return _run_trials(cfg, rig, shapes, perception, TrialsFile(path, resume), out)
    finally:
        rig.close()


def _with_render(cfg: DictConfig) -> DictConfig:
    """`cfg` as a run saves it: rig.render on where perception is in the loop."""
    if perception_config(cfg) is None or "render" not in cfg.rig:
        return cfg
    return OmegaConf.merge(cfg, {"rig": {"render": True}})


def _run_trials(cfg: DictConfig, rig, shapes, perception, trials: TrialsFile,
                out: Path) -> pd.DataFrame:
    asked = [(n, t) for n in shapes for t in trial_ids(cfg)]
    jobs = [job for job in asked if job not in trials.done]
    try:
        bar = tqdm(jobs, desc=f"{cfg.planner.method} k={cfg.contacts} {cfg.task.name}",
                   disable=not cfg.progress, unit="trial")
        for name, trial in bar:
            limit = cfg.get("record_limit")
            record = cfg.record and (limit is None or len(trials.rows) < limit)
            trials.append(trial_row(cfg, rig, shapes[name], trial, perception, record))
    finally:  # a crash or Ctrl-C still leaves the summary of what finished
        trials.close()
        table = trials.table(set(asked))
        summary = summarise(table) if len(table) else pd.DataFrame()
        summary.to_csv(out / "summary.csv", index=False)
    return summary


def loop_perception(cfg: DictConfig):
    """Perception in the loop (None: none); the camera rig then renders its frames."""
    perception = make_perception(perception_config(cfg))
    if perception is not None:
        if "render" not in cfg.rig:
            raise ConfigError(f"perception={cfg.perception.name} needs camera frames: "
                              f"rig={cfg.rig.name} has no camera (use rig=sim)")
        cfg.rig.render = True
    return perception


def trial_row(cfg: DictConfig, rig, shape: Shape, trial: int, perception, record: bool) -> dict:
    """The trials.csv row of one trial; a trial that raises (other than a ConfigError or
    InputFileError: a config value or a file it names, which every trial would repeat, and
    which ends the run) is a failed row with its error, and the run goes on."""
    row = row_key(cfg, shape, trial)
    try:
        res, params, seed = run_trial(cfg, rig, shape, trial, perception, record, row)
        error = res.error  # "perception: ..." where a frame ended the episode
    except (ConfigError, InputFileError):  # a config value or a file it names: every
        raise  # trial would repeat it (a frame perception cannot read is the trial's)
    except Exception as e:  # noqa: BLE001 (recorded in the row, logged)
        log.warning("%s trial %d failed: %s: %s", shape.name, trial, type(e).__name__, e)
        _, _, params, _, seed = trial_setup(cfg, shape, trial)
        res, error = FAILED, f"{type(e).__name__}: {e}"
    return result_row(cfg, row, res, params, seed, perception, error)


def row_key(cfg: DictConfig, shape: Shape, trial: int) -> dict:
    """The columns that name a trial in trials.csv."""
    return {"object": shape.name, "task": cfg.task.name, "planner": cfg.planner.method,
            "contacts": int(cfg.contacts), "goal": cfg.goal.name,
            "estimation": cfg.estimation.name, "trial": trial}


def result_row(cfg: DictConfig, row: dict, res: EpisodeResult, params, seed: int, perception,
               error: str) -> dict:
    """`row` (row_key) with the trial's results: one row of trials.csv."""
    return dict(row, seed=seed, success=int(res.success), steps=res.steps,
                end_pos_err_mm=res.end_pos_err_mm, end_rot_err_deg=res.end_rot_err_deg,
                mean_plan_ms=res.mean_plan_ms, rig_s=res.rig_s,
                contacts_lost=res.contacts_lost, com=cfg.com.name,
                true_success=int(res.true_success), com_err_mm=res.com_err_mm,
                est_pos_err_mm=res.est_pos_err_mm, perception=perception_name(cfg, perception),
                perc_pos_err_mm=res.perc_pos_err_mm, perc_rot_err_deg=res.perc_rot_err_deg,
                perc_rot_err_deg_max=res.perc_rot_err_deg_max, rig=cfg.rig.name,
                com_x=params.com[0], com_y=params.com[1], error=error,
                rot_observable=int(res.rot_observable), com_err5_mm=res.com_err5_mm,
                **(res.timings or NAN_TIMINGS))


NAN = float("nan")
NAN_TIMINGS = dict.fromkeys(("perceive_ms", "estimate_ms", "plan_ms", "step_ms",
                             "track_ms", "first_plan_ms"), NAN)
FAILED = EpisodeResult(False, NAN, NAN, NAN, NAN, NAN, NAN, com_err_mm=NAN,
                       est_pos_err_mm=NAN)


@dataclass
class TrialEpisode:
    """One trial's episode, set up but not started (trial_episode)."""

    episode: Episode
    metrics: TrialMetrics
    goal: TaskGoal
    params: ObjectParams
    seed: int
    truth: dict  # the true object parameters and the trial's layout, for replays


def trial_episode(cfg: DictConfig, rig, shape: Shape, trial: int, perception) -> TrialEpisode:
    """The episode of one trial: the library's loop with evaluation's metrics hook, from
    the trial's seeds (trial_setup)."""
    start, goal, params, rng, seed = trial_setup(cfg, shape, trial)
    # the EKF without a camera observes the rig's pose sensor, whose noise is drawn from
    # the trial's stream (the same one the planner samples from)
    sensor = cfg.estimation.name != "ground_truth" and perception is None
    placement = Placement(shape, start, params, sensor_rng=rng if sensor else None,
                          seed=int(cfg.seed) * 100_003 + trial)
    controller = build_controller(cfg, shape, rng, perception, truth=rig.truth,
                                  hide_truth=rig.hide_truth)
    start_goal = None
    if cfg.get("goal_frame", "outline") == "start":
        start_goal = (np.array([*cfg.task.translation, cfg.task.rotation]), shape)
    task_goal = TaskGoal(goal, rig, start_goal)
    metrics = TrialMetrics(rig, task_goal, controller.region)
    truth = dict(true_com=[float(v) for v in params.com], mu_pusher=params.mu_pusher,
                 orientations=int(cfg.orientations))
    if start_goal is not None:  # the controller's goal: its first pose + this delta
        truth.update(goal_frame="start", goal_delta=[float(v) for v in start_goal[0]])
    episode = Episode(rig, controller, task_goal, placement, [metrics],
                      int(cfg.task.max_steps))
    return TrialEpisode(episode, metrics, task_goal, params, seed, truth)


def run_trial(cfg: DictConfig, rig, shape: Shape, trial: int, perception, record: bool, row: dict):
    """One episode of the library's loop with evaluation's hooks: (result, params, seed)."""
    t = trial_episode(cfg, rig, shape, trial, perception)
    rec = (_recorder(cfg, shape, t.goal.pose, dict(row, seed=t.seed, **t.truth))
           if record else None)
    try:
        if rec is not None:
            t.episode.hooks.append(RecordingHook(rec, rig, t.goal))
        log = t.episode.run()
    finally:
        if rec is not None:
            rec.close()
    return t.metrics.result(t.episode.controller, log), t.params, t.seed


def check_truth(cfg: DictConfig, rig, perception) -> None:
    """Oracle perception needs the mask a rig with hide_truth withholds (the ground-truth
    estimator is refused where it is built, pushaff.agent.build)."""
    if rig.hide_truth and perception is not None and perception.segmenter is None:
        raise ConfigError(f"perception={cfg.perception.name} takes the simulator's true "
                          "mask, which rig.hide_truth=true withholds: use perception=cnn")


def perception_name(cfg: DictConfig, perception) -> str:
    if perception is None:
        return "none"
    name = cfg.perception.name
    return "cnn" if name == "auto" else name


def summarise(trials: pd.DataFrame, group=GROUP) -> pd.DataFrame:
    """Success rate; steps and end errors over successful trials (docs/design.md §4)."""

    def one(g: pd.DataFrame) -> pd.Series:
        ok = g[g.success == 1]
        return pd.Series({
            "trials": len(g),
            "success_rate": g.success.mean(),
            "steps_mean": ok.steps.mean(), "steps_std": ok.steps.std(ddof=0),
            "end_pos_err_mm_mean": ok.end_pos_err_mm.mean(),
            "end_pos_err_mm_std": ok.end_pos_err_mm.std(ddof=0),
            "end_rot_err_deg_mean": ok.end_rot_err_deg.mean(),
            "end_rot_err_deg_std": ok.end_rot_err_deg.std(ddof=0),
            "mean_plan_ms": g.mean_plan_ms.mean(),
            "rig_s_total": g.rig_s.sum(),
            "true_success_rate": g.true_success.mean(),
            "com_err_mm_mean": g.com_err_mm.mean(), "com_err_mm_std": g.com_err_mm.std(ddof=0),
            "perc_pos_err_mm_median": g.perc_pos_err_mm.median(),
            "perc_rot_err_deg_median": g.perc_rot_err_deg.median(),
            "errors": int((g.error.fillna("").astype(str) != "").sum()) if "error" in g else 0,
        })

    return trials.groupby(group, sort=False).apply(one, include_groups=False).reset_index()


def format_summary(summary: pd.DataFrame) -> str:
    cols = GROUP + ["trials", "success_rate", "steps_mean", "steps_std",
                    "end_pos_err_mm_mean", "end_rot_err_deg_mean", "mean_plan_ms"]
    return summary[cols].to_string(index=False, float_format=lambda v: f"{v:.2f}")
