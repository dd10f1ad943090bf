"""`python -m evaluation [overrides]` — thin Hydra entry point around evaluate(cfg)."""

from __future__ import annotations

import logging
import sys
from typing import TYPE_CHECKING

from evaluation.run import evaluate, format_summary
from pushaff.core.entry import hydra_entry

if TYPE_CHECKING:
    from omegaconf import DictConfig

log = logging.getLogger("evaluation")


def _evaluate(cfg: DictConfig) -> float:
    summary = evaluate(cfg)
    print(format_summary(summary))
    print(f"\ntrials.csv and summary.csv in {cfg.output_dir}")
    failed = int(summary.errors.sum()) if "errors" in summary else 0
    if failed:  # of the trials asked for (a resume with fewer reports only those)
        print(f"warning: {failed} of {int(summary.trials.sum())} trials failed on an error "
              "(raised, or a frame perception could not read); "
              "their errors are in the error column of trials.csv", file=sys.stderr)
    return float(summary.success_rate.mean())  # objective for sweepers


main = hydra_entry("eval", _evaluate, "evaluation")

if __name__ == "__main__":
    main()
