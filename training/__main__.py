"""`python -m training model=<name> data=<dataset.h5> [overrides]` — thin Hydra entry point
around training.train.train(cfg); see conf/train.yaml."""

import hydra
from omegaconf import DictConfig

from training.train import train


@hydra.main(version_base="1.3", config_path="../conf", config_name="train")
def main(cfg: DictConfig) -> None:
    path = train(cfg)
    print(f"checkpoint: {path}")


if __name__ == "__main__":
    main()
