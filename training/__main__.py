"""`python -m training model=<name> data=<dataset.h5> [overrides]` — thin Hydra entry point
around training.train.train(cfg); see conf/train.yaml."""

from pushaff.core.entry import hydra_entry
from training.train import train

main = hydra_entry("train", lambda cfg: f"checkpoint: {train(cfg)}", "training")

if __name__ == "__main__":
    main()
