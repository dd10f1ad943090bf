"""`python -m evaluation [overrides]` — thin Hydra entry point around evaluate(cfg)."""

import logging

from evaluation.run import evaluate, format_summary
from pushaff.entry import hydra_entry

log = logging.getLogger("evaluation")


def _evaluate(cfg) -> float:
    summary = evaluate(cfg)
    print(format_summary(summary))
    print(f"\ntrials.csv and summary.csv in {cfg.output_dir}")
    return float(summary.success_rate.mean())  # objective for sweepers


main = hydra_entry("eval", _evaluate, "evaluation")

if __name__ == "__main__":
    main()
