"""`python -m evaluation [overrides]` — thin Hydra entry point around evaluate(cfg)."""

import logging

import hydra
from omegaconf import DictConfig

from evaluation.run import evaluate, format_summary

log = logging.getLogger("evaluation")


@hydra.main(version_base="1.3", config_path="../conf", config_name="eval")
def main(cfg: DictConfig) -> float:
    summary = evaluate(cfg)
    print(format_summary(summary))
    print(f"\ntrials.csv and summary.csv in {cfg.output_dir}")
    return float(summary.success_rate.mean())  # objective for sweepers


if __name__ == "__main__":
    main()
