"""`python -m evaluation.compare A B`: trial-for-trial comparison of two runs or sweeps.

Pairs every trials.csv under A with the one at the same relative path under B, matches
rows by (object, trial) and reports, per file, the columns whose values differ (exactly:
a refactor that should not change behaviour must give the same floats). Exit status 1 if
anything differs or is missing, 0 if every trial is identical.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import pandas as pd

from pushaff.core.errors import InputFileError

COLUMNS = ("success", "steps", "true_success", "contacts_lost", "end_pos_err_mm",
           "end_rot_err_deg", "com_err_mm", "est_pos_err_mm", "perc_pos_err_mm",
           "perc_rot_err_deg")
KEY = ["object", "trial"]


def differing(a: pd.DataFrame, b: pd.DataFrame, columns=COLUMNS) -> dict[str, int]:
    """{column: number of matched trials whose values differ} (NaN equals NaN), plus
    'rows' when the two tables hold different trials."""
    m = a.merge(b, on=KEY, suffixes=("_a", "_b"))
    out = {}
    if not (len(m) == len(a) == len(b)):
        out["rows"] = abs(len(a) - len(m)) + abs(len(b) - len(m))
    for c in columns:
        if f"{c}_a" in m:
            x, y = m[f"{c}_a"], m[f"{c}_b"]
            n = int((~((x == y) | (x.isna() & y.isna()))).sum())
            if n:
                out[c] = n
    return out


def compare(a: Path, b: Path) -> tuple[int, list[str]]:
    """(trials compared, report lines of the files that differ or are missing)."""
    files = sorted(Path(a).rglob("trials.csv"))
    if not files:
        raise InputFileError(f"{a}: no trials.csv under it (an evaluation output or sweep "
                             "directory)")
    n, lines = 0, []
    for fa in files:
        fb = Path(b) / fa.relative_to(a)
        if not fb.exists():
            lines.append(f"MISSING {fb}")
            continue
        ta, tb = pd.read_csv(fa), pd.read_csv(fb)
        n += len(ta)
        diff = differing(ta, tb)
        if diff:
            what = ", ".join(f"{k}: {v}" for k, v in diff.items())
            lines.append(f"DIFF {fa.relative_to(a)}: {what}")
    return n, lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m evaluation.compare",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    args = ap.parse_args(argv)
    n, lines = compare(args.a, args.b)
    print("\n".join(lines + [f"{n} trials compared, {len(lines)} files differ"]))
    return 1 if lines else 0


if __name__ == "__main__":
    from pushaff.core.entry import cli

    sys.exit(cli(main))
