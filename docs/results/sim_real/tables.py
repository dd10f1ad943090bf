"""Tables and figures of docs/results/sim_real.md from the run directories of its commands.

    python docs/results/sim_real/tables.py <runs dir> [out dir]   # out: docs/results/sim_real

<runs dir> holds fs_sim_real, fs_sim_real_noft, fs_sim (python -m evaluation
experiment=real_rig_full_system [...] hydra.run.dir=<runs dir>/<name>), aff_sim_real,
aff_sim (experiment=real_rig_affordances ... hydra.sweep.dir=...), ablation (and
ablation_tb: the knob sweep, subdir = the knob), stress_x2, stress_x3. Missing ones are
skipped. Writes tables.md (the Markdown tables), full_system.png and ablation.png.
"""

from __future__ import annotations

import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

OBJECTS = ["tri1", "butter", "omnipush"]
PAPER_FS = {"tri + butter": "97 % | – | 6.7 ± 3.5 | 9.2 ± 4.2 mm, 5.8 ± 2.1°",
            "weighted": "89 % | – | 8.0 ± 3.6 | 8.8 ± 4.5 mm, 7.2 ± 5.5°"}
PAPER_AFF = {"lrn": "100 % | 5.5 ± 2.6", "ana": "100 % | 5.2 ± 2.1",
             "lrn_direct": "100 % | 8.2 ± 4.3"}
KNOBS = ["none", "pressure", "table_friction", "pusher_friction", "anisotropy", "tracking",
         "compliance", "speed", "extrinsics", "exposure"]


def trials(d: Path) -> pd.DataFrame | None:
    files = sorted(d.rglob("trials.csv")) if d.exists() else []
    return pd.concat([pd.read_csv(f, keep_default_na=False, na_values=[""])
                      for f in files], ignore_index=True) if files else None


def pm(v: pd.Series, unit: str = "", f: str = ".1f") -> str:
    return "–" if not len(v) else f"{v.mean():{f}} ± {v.std(ddof=0):{f}}{unit}"


def row(t: pd.DataFrame) -> str:
    """success (estimate / true) | steps | true end error, as the paper: steps and errors
    over the successful trials (success on the estimate)."""
    ok = t[t.success == 1]
    return (f"{t.success.mean():.0%} / {t.true_success.mean():.0%} | {len(t)} | "
            f"{pm(ok.steps)} | {pm(ok.end_pos_err_mm, ' mm')}, "
            f"{pm(ok.end_rot_err_deg, '°')}").replace("%", " %")


def full_system_table(runs: Path) -> list[str]:
    out = ["| rig | object | success (estimate / true) | trials | steps | true end error |",
           "|---|---|---|---|---|---|"]
    for name, label in (("fs_sim_real", "sim_real"),
                        ("fs_sim_real_noft", "sim_real, segmentation not fine-tuned"),
                        ("fs_sim", "sim"), ("stress_x2", "sim_real, every knob × 2"),
                        ("stress_x3", "sim_real, every knob × 3")):
        t = trials(runs / name)
        if t is None:
            continue
        for obj in OBJECTS:
            out.append(f"| {label} | {obj} | {row(t[t.object == obj])} |")
        out.append(f"| {label} | tri1 + butter | "
                   f"{row(t[t.object.isin(['tri1', 'butter'])])} |")
    for k, v in PAPER_FS.items():
        out.append(f"| paper, real robot | {k} | {v.split(' | ')[0]} | 15 per object | "
                   f"{v.split(' | ')[2]} | {v.split(' | ')[3]} |")
    return out


def failures(runs: Path) -> list[str]:
    out = ["| rig | object | trial | success (est / true) | steps | true end error | "
           "est. pos error | perception pos error (median) | error |",
           "|---|---|---|---|---|---|---|---|---|"]
    for name in ("fs_sim_real", "fs_sim", "stress_x2", "stress_x3"):
        t = trials(runs / name)
        if t is None:
            continue
        for _, r in t[(t.true_success == 0) | (t.success == 0)].iterrows():
            out.append(f"| {name[3:] if name.startswith('fs_') else name} | {r.object} | "
                       f"{r.trial} | {r.success} / {r.true_success} | {r.steps} | "
                       f"{r.end_pos_err_mm:.1f} mm, {r.end_rot_err_deg:.1f}° | "
                       f"{r.est_pos_err_mm:.1f} mm | {r.perc_pos_err_mm:.2f} mm | "
                       f"{r.error if isinstance(r.error, str) else ''} |")
    return out


def affordance_table(runs: Path) -> list[str]:
    out = ["| rig | planner | success (estimate / true) | trials | steps | true end error |",
           "|---|---|---|---|---|---|"]
    for name, label in (("aff_sim_real", "sim_real"), ("aff_sim", "sim")):
        t = trials(runs / name)
        if t is None:
            continue
        for p in ("lrn", "ana", "lrn_direct"):
            out.append(f"| {label} | {p} | {row(t[t.planner == p])} |")
    for p, v in PAPER_AFF.items():
        s, steps = v.split(" | ")
        out.append(f"| paper, real robot | {p} | {s} | 15 | {steps} | – |")
    return out


def ablation(runs: Path) -> tuple[list[str], dict]:
    out = ["| knob alone | objects | success (estimate / true) | trials | steps | "
           "true end error |", "|---|---|---|---|---|---|"]
    data = {}
    for name in ("ablation", "ablation_tb"):
        for k in KNOBS:
            t = trials(runs / name / k)
            if t is None:
                continue
            objs = "+".join(sorted(set(t.object), key=OBJECTS.index))
            out.append(f"| {k} | {objs} | {row(t)} |")
            data.setdefault(k, []).append(t)
    return out, {k: pd.concat(v) for k, v in data.items()}


def full_system_figure(runs: Path, out: Path) -> None:
    names = [("fs_sim", "sim"), ("fs_sim_real", "sim_real"),
             ("fs_sim_real_noft", "sim_real, not fine-tuned")]
    tabs = [(lab, trials(runs / n)) for n, lab in names if trials(runs / n) is not None]
    if not tabs:
        return
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.4), constrained_layout=True)
    w = 0.8 / len(tabs)
    x = np.arange(len(OBJECTS))
    for i, (lab, t) in enumerate(tabs):
        g = [t[t.object == o] for o in OBJECTS]
        ax[0].bar(x + i * w, [s.true_success.mean() * 100 for s in g], w, label=lab)
        ok = [s[s.success == 1].steps for s in g]
        ax[1].bar(x + i * w, [s.mean() if len(s) else 0 for s in ok], w,
                  yerr=[s.std(ddof=0) if len(s) else 0 for s in ok], capsize=3, label=lab)
    for a, yl in zip(ax, ("true success [%]", "steps (successful trials)")):
        a.set_xticks(x + w * (len(tabs) - 1) / 2, OBJECTS)
        a.set_ylabel(yl)
    ax[0].axhline(97, ls="--", c="0.4", lw=0.8)
    ax[0].text(2.45, 98, "goal 97 % / 93 %", fontsize=7, ha="right")
    ax[1].axhline(6.7, ls=":", c="0.4", lw=0.8)
    ax[1].text(-0.35, 7.0, "paper: 6.7 (tri + butter)", fontsize=7)
    ax[0].legend(fontsize=7, loc="lower left")
    fig.suptitle("Full system (perception + EKF + ana, k = 3), real-rig task, 15 trials "
                 "per object", fontsize=9)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def ablation_figure(data: dict, out: Path) -> None:
    if not data:
        return
    ks = [k for k in KNOBS if k in data]
    fig, ax = plt.subplots(figsize=(9, 3.2), constrained_layout=True)
    ok = [data[k][data[k].success == 1] for k in ks]
    ax.bar(range(len(ks)), [o.steps.mean() for o in ok],
           yerr=[o.steps.std(ddof=0) for o in ok], capsize=3, color="tab:blue")
    for i, k in enumerate(ks):
        ax.text(i, 0.3, f"{data[k].true_success.mean():.0%}", ha="center", color="w",
                fontsize=8)
    ax.set_xticks(range(len(ks)), ks, rotation=25, fontsize=8)
    ax.set_ylabel("steps (successful trials)")
    ax.set_title("Each realism knob alone (full system; bars: steps, labels: true success)",
                 fontsize=9)
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main(argv: list[str]) -> int:
    runs = Path(argv[0])
    out = Path(argv[1]) if len(argv) > 1 else Path(__file__).resolve().parent
    out.mkdir(parents=True, exist_ok=True)
    abl, data = ablation(runs)
    parts = ["## Full system", *full_system_table(runs), "", "## Trials that failed",
             *failures(runs), "", "## Affordances", *affordance_table(runs), "",
             "## Ablation", *abl, ""]
    (out / "tables.md").write_text("\n".join(parts) + "\n")
    full_system_figure(runs, out / "full_system.png")
    ablation_figure(data, out / "ablation.png")
    print("\n".join(parts))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
