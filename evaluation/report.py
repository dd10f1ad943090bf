"""Aggregate evaluation outputs (one run or a whole sweep) into a table and figures.

`python -m evaluation.report <dir> [--out DIR] [--x contacts] [--bars planner]` reads every
trials.csv under <dir>, writes report.md (Markdown table averaged over objects) and a
figure: success rate and steps versus contact points per task, one bar per method (or
per `--bars` column), error bars the standard deviation over objects (success) and over
successful trials (steps). `--by estimation --name pooled` writes pooled.md/.csv instead:
one row per estimation over all tasks and objects (no figure).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from pushaff.core.errors import MissingFileError, UserError

METHOD_ORDER = ["rdn", "geo", "ana", "lrn", "ana_direct", "lrn_direct", "pushnet"]
TASK_ORDER = ["translation", "rotation", "mixed", "real_rig"]
GOAL_ORDER = ["large", "medium", "small"]  # the paper's Fig. "com": loosest first
ORDERS = {"task": TASK_ORDER, "planner": METHOD_ORDER, "goal": GOAL_ORDER}


def load_trials(root: Path) -> pd.DataFrame:
    files = sorted(Path(root).rglob("trials.csv"))
    if not files:
        what = "no such directory" if not Path(root).exists() else "no trials.csv under it"
        raise MissingFileError(f"{root}: {what}; give an evaluation output or sweep "
                               f"directory (python -m evaluation writes trials.csv)")
    return pd.concat([pd.read_csv(f) for f in files], ignore_index=True)


GROUP_BY = ("task", "planner", "contacts", "goal", "estimation", "com")  # one row each


def aggregate(trials: pd.DataFrame, by=GROUP_BY) -> pd.DataFrame:
    """Over objects: success mean/std of per-object rates; steps over successful trials."""
    by = [c for c in by if c in trials.columns]
    per_obj = trials.groupby(list(dict.fromkeys([*by, "object"]))).success.mean().reset_index()
    succ = per_obj.groupby(by).success.agg(success_rate="mean", success_std="std")
    ok = trials[trials.success == 1]
    steps = ok.groupby(by).steps.agg(steps_mean="mean", steps_std="std")
    err = ok.groupby(by).agg(pos_err_mm=("end_pos_err_mm", "mean"),
                             pos_err_mm_std=("end_pos_err_mm", "std"),
                             rot_err_deg=("end_rot_err_deg", "mean"),
                             rot_err_deg_std=("end_rot_err_deg", "std"),
                             plan_ms=("mean_plan_ms", "mean"))
    if "com_err_mm" in trials.columns:
        err = err.join(trials.groupby(by).agg(com_err_mm=("com_err_mm", "mean"),
                                              com_err_mm_std=("com_err_mm", "std")))
    # the true pose (estimation runs judge success on the estimate) and the median
    # per-episode perception error, where the trials have them
    extra = {k: v for k, v in {"true_success_rate": ("true_success", "mean"),
                               "perc_pos_err_mm": ("perc_pos_err_mm", "median"),
                               "perc_rot_err_deg": ("perc_rot_err_deg", "median")}.items()
             if v[0] in trials.columns and trials[v[0]].notna().any()}
    n = trials.groupby(by).size().rename("trials")
    parts = [n, succ, steps, err] + ([trials.groupby(by).agg(**extra)] if extra else [])
    return pd.concat(parts, axis=1).reset_index().fillna({"success_std": 0.0})


def _ordered(values, order):
    return sorted(values, key=lambda v: (order.index(v) if v in order else len(order), v))


def x_values(agg: pd.DataFrame, x: str) -> list:
    """The x axis's values: goal sizes large, medium, small; others sorted."""
    return _ordered(agg[x].unique(), ORDERS[x]) if x in ORDERS else sorted(agg[x].unique())


def plot(agg: pd.DataFrame, path: Path, x: str = "contacts", bars: str = "planner"
         ) -> Path | None:
    if not {"task", x, bars} <= set(agg.columns):
        return None  # a table pooled over these columns has nothing to plot against them
    tasks = _ordered(agg.task.unique(), TASK_ORDER)
    methods = _ordered(agg[bars].unique(), ORDERS.get(bars, METHOD_ORDER))
    xs = x_values(agg, x)
    fig, axes = plt.subplots(2, len(tasks), figsize=(3.6 * len(tasks), 5.4), squeeze=False,
                             sharey="row")
    width = 0.8 / len(methods)
    for j, task in enumerate(tasks):
        for i, m in enumerate(methods):
            d = agg[(agg.task == task) & (agg[bars] == m)]
            if d[x].duplicated().any():
                raise UserError(f"--x {x} --bars {bars}: several rows per {x} for {task}, "
                                f"{m} (another column varies: give --bars that column)")
            d = d.set_index(x).reindex(xs)
            pos = np.arange(len(xs)) + (i - (len(methods) - 1) / 2) * width
            axes[0, j].bar(pos, d.success_rate, width, yerr=d.success_std, label=m, capsize=2)
            axes[1, j].bar(pos, d.steps_mean, width, yerr=d.steps_std, label=m, capsize=2)
        for r in range(2):
            axes[r, j].set_xticks(np.arange(len(xs)), [str(v) for v in xs])
            axes[r, j].set_xlabel(x.replace("_", " "))
        axes[0, j].set_title(task)
        axes[0, j].set_ylim(0, 1.05)
    axes[0, 0].set_ylabel("success rate")
    axes[1, 0].set_ylabel("steps (successful trials)")
    axes[0, -1].legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # off the bars
    fig.tight_layout()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def markdown(agg: pd.DataFrame) -> str:
    cols = ["task", "planner", "contacts", "goal", "estimation", "com", "object", "trials",
            "success_rate", "true_success_rate", "steps_mean", "steps_std", "pos_err_mm",
            "pos_err_mm_std", "rot_err_deg", "rot_err_deg_std", "com_err_mm",
            "perc_pos_err_mm", "perc_rot_err_deg", "plan_ms"]
    # constant columns say nothing in a table of one sweep
    cols = [c for c in cols if c in agg.columns and (c in ("task", "planner", "contacts")
                                                     or agg[c].nunique() > 1
                                                     or c not in ("goal", "estimation",
                                                                  "com"))]
    if "com_err_mm" in cols and not agg.com_err_mm.fillna(0).any():
        cols.remove("com_err_mm")  # ground truth only: nothing estimated
    cols = [c for c in cols if c in agg.columns]
    d = agg.copy()
    for c, order in ORDERS.items():
        if c in d.columns:
            d[c] = pd.Categorical(d[c], _ordered(d[c].unique(), order))
    d = d.sort_values([c for c in ("task", "contacts", "goal", "estimation", "com", "planner",
                                   "object") if c in cols])[cols]
    return md_table(d)


def md_table(d: pd.DataFrame, digits: int = 2) -> str:
    """A markdown table of a data frame, floats with `digits` decimals."""
    head = "| " + " | ".join(map(str, d.columns)) + " |\n|" + "---|" * len(d.columns) + "\n"

    def fmt(v):
        return f"{v:.{digits}f}" if isinstance(v, float) else str(v)

    return head + "".join("| " + " | ".join(fmt(v) for v in row) + " |\n"
                          for row in d.itertuples(index=False))


def report(root: Path, out: Path | None = None, x: str = "contacts",
           bars: str = "planner", by: tuple[str, ...] | None = None,
           name: str = "report") -> dict[str, Path | None]:
    """report.{md,csv,png} in `out`; `by` groups by these columns only (e.g. pooled over
    tasks: by=("estimation",)); there is then no figure unless task, x and bars remain."""
    out = Path(out or root)
    out.mkdir(parents=True, exist_ok=True)
    agg = aggregate(load_trials(root), by or GROUP_BY)
    agg.to_csv(out / f"{name}.csv", index=False)
    (out / f"{name}.md").write_text(markdown(agg))
    return {"table": out / f"{name}.md", "figure": plot(agg, out / f"{name}.png", x, bars)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="an evaluation output or sweep directory")
    ap.add_argument("--out", type=Path, default=None, help="where to write (default: root)")
    ap.add_argument("--x", default="contacts", help="column on the x axis")
    ap.add_argument("--bars", default="planner", help="column with one bar each")
    ap.add_argument("--by", default=None,
                    help="group by these columns only, comma-separated (e.g. estimation: "
                         "pooled over tasks and objects); writes <name>.md/.csv, no figure")
    ap.add_argument("--name", default="report", help="file name stem of the outputs")
    args = ap.parse_args(argv)
    by = tuple(args.by.split(",")) if args.by else None
    paths = report(args.root, args.out, args.x, args.bars, by, args.name)
    print((paths["table"]).read_text())
    print(f"table: {paths['table']}" + (f"\nfigure: {paths['figure']}" if paths["figure"] else ""))


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))
