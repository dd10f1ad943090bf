"""Replay evaluation: `python -m evaluation.replay logs=<dir or files>` (`make replay`).

Perception, estimator and planner re-run open loop over logged episodes, fed exactly what
the online controller saw, in the same order: the first frame, then per push the executed
push, the frames taken during it and the frame after it. A log from `rig=sim` therefore
reproduces that run's online estimates exactly (`replay_vs_online`). It does not matter
whether a log came from hardware or simulation: the topics are the same (pushaff.logs).

Per step (replay.csv): perception and estimate errors against the logged ground truth
(tracker pose, true COM) where there is one; each executed push's logged outcome against
the predictions of the one-step model, the substep rollout and lrn (the affordance net)
from the state before it; the planner's choice at the logged state against the push that
was executed (contact distance, predicted cost) and its time. Per episode:
replay_episodes.csv; report.md + replay.png; `<log>.replay.mcap` with the re-estimates and
re-plans beside the originals. A log that cannot be replayed (another format version, no
camera frames, cut before its first step, ...) is reported with its file name and skipped.
"""

from __future__ import annotations

import logging
import math
import sys
import time
import warnings
import zlib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from evaluation.report import md_table
from pushaff.agent.build import build_estimator, build_planner
from pushaff.core.errors import ConfigError, InputFileError, MissingFileError, UserError, blame
from pushaff.core.geometry import pose_between, pose_error, pose_mul, rotate, to_object, wrap
from pushaff.core.lock import OutputLock
from pushaff.dynamics.affordance import State, origin_motion
from pushaff.dynamics.quasistatic import push_motion, rollout
from pushaff.logs import EpisodeRecorder, read_episode
from pushaff.logs.reader import REPLAY_SUFFIX, logs_in
from pushaff.perception.pipeline import make_perception

log = logging.getLogger(__name__)
MODELS = ("one_step", "rollout", "lrn")


def find_logs(spec) -> list[Path]:
    """The .mcap files named by `logs` (a directory, a file or a list); replay outputs
    (*.replay.mcap) are left out."""
    items = [spec] if isinstance(spec, (str, Path)) else list(spec)
    out: list[Path] = []
    for item in items:
        p = Path(str(item)).expanduser()
        if p.is_dir():
            out += logs_in(p)
        elif p.is_file():
            out.append(p)
        else:
            raise MissingFileError(f"logs={item}: no such file or directory")
    if not out:
        raise InputFileError(f"logs={spec}: no .mcap episode logs there")
    return out


def trial_rng(meta: dict, name: str, cfg: DictConfig) -> np.random.Generator:
    """The planner's random stream of the logged trial (evaluation.run.trial_setup), so a
    replay of a simulated run samples the same contact candidates."""
    orientations = int(meta.get("orientations", cfg.orientations))
    orient = int(meta.get("trial", 0)) % orientations
    rng = np.random.default_rng([int(meta.get("seed", cfg.seed)), orient,
                                 zlib.crc32(name.encode())])
    if meta.get("com") == "random":
        rng.integers(2**31)  # the draw of the trial's random COM
    return rng


# ---- model predictions of an executed push ------------------------------------------------
def _push(plan, action, approach: float):
    """(world contact, normal, pusher start, move, move after touching) of a logged push."""
    start, end = np.asarray(action.start, float), np.asarray(action.end, float)
    move = end - start
    length = float(np.linalg.norm(move))
    d = move / max(length, 1e-12)
    touch = move - min(approach, length) * d  # the pusher touches after the approach
    return np.asarray(plan.contact, float), np.asarray(plan.normal, float), start, move, touch


def predict_one_step(state: State, contact, normal, touch) -> np.ndarray:
    """World (dx, dy, dtheta) of the estimator's frame by the one-step model (eq. of
    pushaff.dynamics.quasistatic.push_motion) at the contact, over the whole push."""
    th = float(state.pose[2])
    c_o = to_object(state.pose, contact)
    n_o, u_o = rotate(np.asarray(normal, float), -th), rotate(np.asarray(touch, float), -th)
    dxy, dth = push_motion(c_o - state.com, n_o, u_o, state.l, state.mu)
    m = origin_motion(np.asarray(dxy)[None], np.asarray(dth)[None], np.asarray(state.com))[0]
    return np.r_[rotate(m[:2], th), m[2]]


def predict_rollout(shape, state: State, start, move, substep: float, radius: float):
    ro = rollout(shape, state.pose, state.com, state.l, state.mu, start[None], move[None],
                 substep=substep, radius=radius)
    end = ro.poses[0, -1]
    return np.r_[end[:2] - state.pose[:2], wrap(end[2] - state.pose[2])]


def predict_lrn(aff, state: State, contact, normal, touch) -> np.ndarray:
    """The affordance net's motions at the outline point nearest the contact, interpolated
    in the push angle and scaled to its length (as the direct optimiser does)."""
    from pushaff.dynamics.affordance import ANGLES_DEG, LENGTHS

    amap = aff.predict(state)
    th = float(state.pose[2])
    i = int(np.argmin(np.linalg.norm(amap.points - to_object(state.pose, contact), axis=1)))
    n = amap.normals[i]
    u = rotate(np.asarray(touch, float), -th)
    ang = math.degrees(math.atan2(n[0] * u[1] - n[1] * u[0], n @ u))
    angles = np.asarray(ANGLES_DEG)
    long_i = np.arange(len(angles)) * len(LENGTHS) + LENGTHS.index(max(LENGTHS))
    m = amap.motion[i, long_i]  # (5, 3) for the longest pushes
    motion = np.array([np.interp(np.clip(ang, angles[0], angles[-1]), angles, m[:, k])
                       for k in range(3)]) * (np.linalg.norm(u) / max(LENGTHS))
    return np.r_[rotate(motion[:2], th), motion[2]]


def _err(pred, actual) -> tuple[float, float]:
    return (float(np.linalg.norm(pred[:2] - actual[:2]) * 1e3),
            float(abs(math.degrees(wrap(pred[2] - actual[2])))))


class PerceptionCache:
    """Perception per log: with `checkpoints: log` the segmentation and shape checkpoints
    the log was recorded with (its metadata names them), else `perception`'s own; one
    instance per pair of checkpoints."""

    def __init__(self, cfg: DictConfig):
        self.cfg, self.made = cfg, {}
        mode = cfg.get("checkpoints", "log")
        if mode not in ("log", "config"):
            raise ConfigError(f"checkpoints={mode}: log (the log's own) or config "
                              "(perception.segmentation, perception.shape)")
        self.from_log = mode == "log"

    def __call__(self, meta: dict):
        pc = self.cfg.perception
        if self.from_log and pc.get("segmentation") is not None:
            pc = OmegaConf.merge(pc, {k: meta[k] for k in ("segmentation", "shape")
                                      if meta.get(k)})
        key = (pc.get("segmentation"), pc.get("shape"))
        if key not in self.made:
            named = self.from_log and any(meta.get(k) for k in ("segmentation", "shape"))
            if named:  # the log's checkpoints: a bad one skips that log
                self.made[key] = make_perception(pc)
            else:  # the config's: a bad one is the run's fault
                with blame(f"perception.segmentation={key[0]} perception.shape={key[1]}"):
                    self.made[key] = make_perception(pc)
        return self.made[key]


# ---- one episode ------------------------------------------------------------------------
class EpisodeReplay:
    """Replays one log; `rows` holds one dict per step."""

    def __init__(self, cfg: DictConfig, path: Path, perception, lrn_cache: dict):
        self.cfg, self.path = cfg, path
        self.name = f"{path.parent.name}/{path.name}"  # logs of two runs may share a name
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            self.ep = read_episode(path)
        self.note = "; ".join(str(w.message) for w in caught)
        if not self.ep.steps:
            raise InputFileError(f"{path}: no observation in the log (cut before its first "
                                 "step?)")
        first = self.ep.steps[0].observation
        self.camera = first.rgb is not None and first.depth is not None
        if not self.camera and first.measured_pose is None:
            raise InputFileError(f"{path}: no camera frames (/camera/rgb, /camera/depth) and "
                                 "no pose-sensor readings: nothing to re-estimate from")
        if callable(perception):  # by the checkpoints the log names (PerceptionCache)
            perception = perception(self.ep.metadata) if self.camera else None
        self.perception = perception if self.camera else None
        self.lrn_cache = lrn_cache

    def run(self) -> list[dict]:
        cfg, ep = self.cfg, self.ep
        radius = float(cfg.planning.pusher_radius)
        est = build_estimator(cfg.estimation, ep.shape, radius, self.perception)
        steps = ep.steps
        est.start(steps[0].observation)
        truth0 = steps[0].observation.pose
        # the estimator's frame in the outline frame (the perceived frame is its own)
        self.offset = (pose_between(truth0, est.first_pose)
                       if truth0 is not None and est.frame == "perceived" else np.zeros(3))
        goal = pose_mul(ep.goal, self.offset) if truth0 is not None else None
        meta = dict(ep.metadata)
        if meta.get("goal_frame") == "start" and meta.get("goal_delta") is not None:
            # stated as a real rig does (goal_frame=start): the controller's first pose + delta
            goal = np.asarray(est.first_pose, float) + np.asarray(meta["goal_delta"], float)
        k = int(cfg.contacts or meta.get("contacts", 3))
        pcfg = OmegaConf.merge(cfg, {"contacts": k})
        ckpt = cfg.planner.get("checkpoint")
        with blame(f"planner={cfg.planner.method}"
                   + (f" planner.checkpoint={ckpt}" if ckpt else "")):
            planner = build_planner(pcfg, est.shape, trial_rng(meta, ep.object_name, cfg))
        rec = self._recorder(est)
        rows, prev_state = [], None
        try:
            for i, step in enumerate(steps):
                if i > 0:
                    prev = steps[i - 1]
                    est.step(prev.action, step.observation)
                row = self._row(i, step, est, goal)
                if i > 0:
                    row.update(self._models(est, prev_state, steps[i - 1], step))
                if step.plan is not None and step.action is not None and goal is not None:
                    row.update(self._planner(planner, est, goal, step.plan))
                rows.append(row)
                if rec is not None:
                    self._record(rec, step, est, row)
                prev_state = replace(est.state)
        finally:
            if rec is not None:
                rec.close({"replay_of": str(self.path), "steps": len(rows)})
        return rows

    def _row(self, i, step, est, goal) -> dict:
        obs, meta = step.observation, self.ep.metadata
        row = {"log": self.name, "set": self.path.parent.name, "object": self.ep.object_name,
               "rig": meta.get("rig", ""), "trial": meta.get("trial", ""), "step": i,
               "time": obs.time, "complete": self.ep.complete}
        state = est.state
        if step.estimate is not None:  # the online estimate after the same inputs
            row["replay_vs_online"] = float(np.max(np.abs(state.vector() - step.estimate.mean)))
            row["replay_cov_vs_online"] = float(np.max(np.abs(est.covariance - step.estimate.cov)))
        if obs.pose is not None:  # logged ground truth (tracker), in the estimator's frame
            true = pose_mul(obs.pose, self.offset)
            if est.measurement is not None and self.camera:
                row["perc_pos_err_mm"], row["perc_rot_err_deg"] = _scaled(
                    pose_error(est.measurement, true))
            row["est_pos_err_mm"], row["est_rot_err_deg"] = _scaled(pose_error(state.pose, true))
            if meta.get("true_com") is not None:
                com = to_object(self.offset, np.asarray(meta["true_com"], float))
                row["com_err_mm"] = float(np.linalg.norm(state.com - com) * 1e3)
            if goal is not None:
                row["goal_pos_err_mm"], row["goal_rot_err_deg"] = _scaled(pose_error(true, goal))
        return row

    def _models(self, est, before: State, prev_step, step) -> dict:
        """Each model's prediction of the push that led to this step, against its outcome."""
        if prev_step.plan is None or prev_step.action is None or prev_step.plan.contact is None:
            return {}
        cfg = self.cfg
        contact, normal, start, move, touch = _push(prev_step.plan, prev_step.action,
                                                    float(cfg.planning.approach))
        obs0, obs1 = prev_step.observation, step.observation
        if obs0.pose is not None and obs1.pose is not None:  # the tracker's outcome
            a, b = pose_mul(obs0.pose, self.offset), pose_mul(obs1.pose, self.offset)
            outcome = "truth"
        else:  # perception's
            a, b = before.pose, est.measurement
            outcome = "perception"
        actual = np.r_[b[:2] - a[:2], wrap(b[2] - a[2])]
        out = {"outcome": outcome, "actual_dx_mm": actual[0] * 1e3,
               "actual_dy_mm": actual[1] * 1e3, "actual_dtheta_deg": math.degrees(actual[2])}
        preds = {"one_step": predict_one_step(before, contact, normal, touch),
                 "rollout": predict_rollout(est.shape, before, start, move,
                                            float(cfg.planning.substep),
                                            float(cfg.planning.pusher_radius))}
        aff = self._lrn(est.shape)
        if aff is not None:
            preds["lrn"] = predict_lrn(aff, before, contact, normal, touch)
        for name, p in preds.items():
            out[f"{name}_pos_err_mm"], out[f"{name}_rot_err_deg"] = _err(p, actual)
        return out

    def _lrn(self, shape):
        key = id(shape)
        if key not in self.lrn_cache:
            from pushaff.planning.learned import LearnedAffordance

            self.lrn_cache.clear()  # one shape at a time
            ckpt = self.cfg.get("lrn_checkpoint")
            with blame(f"lrn_checkpoint={ckpt}"):
                self.lrn_cache[key] = LearnedAffordance(
                    shape, ckpt, pusher_radius=float(self.cfg.planning.pusher_radius))
        return self.lrn_cache[key]

    def _planner(self, planner, est, goal, logged) -> dict:
        t0 = time.perf_counter()
        plan = planner.plan(est.state, goal)
        ms = (time.perf_counter() - t0) * 1e3
        self.last_plan = plan
        out = {"plan_contact_dist_mm": float(np.linalg.norm(plan.contact - logged.contact) * 1e3),
               "plan_push_diff_mm": float(np.linalg.norm(plan.push - logged.push) * 1e3),
               "plan_cost": float(plan.score),
               "logged_cost": float("nan") if logged.score is None else float(logged.score),
               "plan_ms": ms, "logged_plan_ms": logged.plan_ms}
        return out

    def _recorder(self, est):
        if not self.cfg.write_mcap:
            return None
        out = (Path(self.cfg.output_dir) / "logs" / self.path.parent.name
               / (self.path.stem + REPLAY_SUFFIX))
        rec = EpisodeRecorder(out, dict(self.ep.metadata, replay_of=self.path.name),
                              self.ep.shape, self.ep.goal)
        rec.estimate_shape = est.shape
        return rec

    def _record(self, rec, step, est, row) -> None:
        obs = step.observation
        rec.observation(obs)
        if step.estimate is not None:
            rec.estimate(obs.time, step.estimate.mean, step.estimate.cov)
        if est.covariance is not None:
            rec.estimate(obs.time, est.state.vector(), est.covariance, replay=True)
        if step.plan is not None:
            rec.plan(obs.time, _plan_dict(step.plan))
        if getattr(self, "last_plan", None) is not None and "plan_ms" in row:
            rec.plan(obs.time, self.last_plan.as_dict(), replay=True)
        if step.action is not None:
            rec.action(obs.time, step.action)
        rec.metrics(obs.time, {k: v for k, v in row.items()
                               if isinstance(v, (int, float)) and not isinstance(v, bool)},
                    topic="/replay/metrics")


def _scaled(err) -> tuple[float, float]:
    return err[0] * 1e3, err[1]


def _plan_dict(plan) -> dict:
    keys = ("contact", "normal", "push", "score", "predicted", "candidates",
            "candidate_scores", "plan_ms")
    return {k: getattr(plan, k) for k in keys if getattr(plan, k) is not None}


# ---- the run ----------------------------------------------------------------------------
EPISODE_COLS = ["replay_vs_online", "perc_pos_err_mm", "perc_rot_err_deg", "est_pos_err_mm",
                "com_err_mm", "one_step_pos_err_mm", "one_step_rot_err_deg",
                "rollout_pos_err_mm", "rollout_rot_err_deg", "lrn_pos_err_mm",
                "lrn_rot_err_deg", "plan_contact_dist_mm", "plan_cost", "logged_cost",
                "plan_ms"]


def episodes_table(steps: pd.DataFrame) -> pd.DataFrame:
    """Per episode: steps, the largest replay-online difference, mean errors, final COM
    error, the planner's mean contact distance, costs and time."""
    agg = {c: ("max" if c == "replay_vs_online" else "mean") for c in EPISODE_COLS
           if c in steps}
    if "com_err_mm" in agg:
        agg["com_err_mm"] = "last"
    t = steps.groupby(["log", "object", "rig"], sort=False).agg(agg)
    t.insert(0, "steps", steps.groupby(["log", "object", "rig"], sort=False).size())
    return t.reset_index()


class NothingReplayed(UserError):
    """Every log was skipped; the message gives the count and the first reason."""


def replay(cfg: DictConfig) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """Replay every log; returns (steps, episodes, skipped lines) and writes the outputs.
    One replay per output directory at a time (pushaff.core.lock); a config error (a bad
    override) ends the run, a bad log is skipped; NothingReplayed if every log was."""
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = find_logs(cfg.logs)
    with OutputLock(out, what="replay"):
        steps, episodes, skipped = _replay(cfg, out, paths)
    if not len(episodes):
        raise NothingReplayed(f"nothing replayed: all {len(paths)} logs were skipped "
                              f"(first: {skipped[0]}); the reasons are in {out}/report.md")
    return steps, episodes, skipped


def _replay(cfg: DictConfig, out: Path, paths: list[Path]):
    perception = PerceptionCache(cfg)
    rows, skipped, lrn_cache = [], [], {}
    for path in tqdm(paths, desc="replay", unit="log", disable=not cfg.progress):
        try:
            episode = EpisodeReplay(cfg, path, perception, lrn_cache)
            rows += episode.run()
        except ConfigError:  # the run's fault (an override): every log would repeat it
            raise
        except UserError as e:  # one clear line, the other logs go on
            skipped.append(f"{path}: {e}" if str(path) not in str(e) else str(e))
            log.warning("skipped %s", skipped[-1])
            continue
        if not episode.ep.complete:
            print(f"warning: {path}: unfinished log (its writer did not close it), replayed "
                  f"up to the cut ({len(episode.ep.steps)} steps)", file=sys.stderr)
    steps = pd.DataFrame(rows)
    steps.to_csv(out / "replay.csv", index=False)
    episodes = episodes_table(steps) if len(steps) else pd.DataFrame()
    episodes.to_csv(out / "replay_episodes.csv", index=False)
    write_report(out, steps, episodes, skipped)
    return steps, episodes, skipped


def truncated(steps: pd.DataFrame) -> int:
    """How many of the replayed logs were cut short (their writer did not close them)."""
    return int((~steps.groupby("log").complete.all()).sum()) if len(steps) else 0


def write_report(out: Path, steps: pd.DataFrame, episodes: pd.DataFrame, skipped) -> None:
    cut = truncated(steps)
    lines = ["# Replay report", "", f"{len(episodes)} episodes replayed open loop "
             f"({len(steps)} steps), {cut} of them truncated (replayed up to the cut); "
             f"{len(skipped)} skipped.", ""]
    if len(episodes):
        lines += ["## Per episode (mean over steps; replay_vs_online: max |replay - online "
                  "estimate|)", "", md_table(episodes, 3), ""]
        models = [m for m in MODELS if f"{m}_pos_err_mm" in steps]
        if models:
            lines += ["## Executed pushes: prediction error against the logged outcome", "",
                      md_table(model_table(steps, models), 3), ""]
        _figure(out, steps, models)
        lines += ["![replay](replay.png)", ""]
    if skipped:
        lines += ["## Skipped", ""] + [f"- {s}" for s in skipped] + [""]
    (out / "report.md").write_text("\n".join(lines))


def model_table(steps: pd.DataFrame, models) -> pd.DataFrame:
    """Median prediction errors of each model over the executed pushes, per set of logs
    (their directory)."""
    return pd.DataFrame([{"set": name, "model": m,
                          "pushes": int(g[f"{m}_pos_err_mm"].notna().sum()),
                          "pos_err_mm_median": g[f"{m}_pos_err_mm"].median(),
                          "rot_err_deg_median": g[f"{m}_rot_err_deg"].median()}
                         for name, g in steps.groupby("set", sort=False) for m in models])


def _figure(out: Path, steps: pd.DataFrame, models) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pushaff.core.figures import save_figure

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.4))
    for m in models:
        v = steps[f"{m}_pos_err_mm"].dropna()
        ax[0].hist(v, bins=20, alpha=0.5, label=m)
        ax[1].hist(steps[f"{m}_rot_err_deg"].dropna(), bins=20, alpha=0.5, label=m)
    ax[0].set_xlabel("push outcome position error (mm)")
    ax[1].set_xlabel("push outcome rotation error (deg)")
    ax[0].legend()
    for col, lab in (("perc_pos_err_mm", "perception"), ("est_pos_err_mm", "estimate")):
        if col in steps:
            ax[2].plot(steps["step"], steps[col], ".", label=lab)
    ax[2].set_xlabel("step")
    ax[2].set_ylabel("position error against truth (mm)")
    ax[2].legend()
    fig.tight_layout()
    save_figure(fig, out / "replay.png")


def _main(cfg: DictConfig) -> str:
    steps, episodes, skipped = replay(cfg)
    lines = []
    if len(episodes):
        show = [c for c in ["log", "steps", "replay_vs_online", "perc_pos_err_mm",
                            "est_pos_err_mm", "com_err_mm", "one_step_pos_err_mm",
                            "rollout_pos_err_mm", "lrn_pos_err_mm", "plan_contact_dist_mm",
                            "plan_ms"] if c in episodes]
        lines.append(episodes[show].to_string(index=False, float_format=lambda v: f"{v:.3g}"))
    lines += [f"skipped {s}" for s in skipped]
    lines.append(f"{len(episodes)} replayed ({truncated(steps)} truncated), "
                 f"{len(skipped)} skipped")
    lines.append(f"\nreplay.csv, replay_episodes.csv, report.md, replay.png"
                 f"{' and the replay logs' if cfg.write_mcap else ''} in {cfg.output_dir}")
    return "\n".join(lines)


if __name__ == "__main__":
    from pushaff.core.entry import hydra_entry

    hydra_entry("replay", _main, "evaluation")()
