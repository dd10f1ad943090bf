"""`python -m datagen [overrides]` — thin Hydra entry point around generate(cfg).

Rerunning the same command resumes an interrupted run (its output dir depends only on
scale, seed and shard). Shards in parallel: `python -m datagen -m shard=0,1 num_shards=2
hydra/launcher=joblib` (or `hydra/launcher=submitit_slurm` on a cluster), then
`python -m datagen.merge out.h5 multirun/datagen/<scale>-seed<seed>/shard*/dataset.h5`.
"""

import logging

import hydra
from omegaconf import DictConfig

from datagen.generate import generate

log = logging.getLogger("datagen")


@hydra.main(version_base="1.3", config_path="../conf", config_name="datagen")
def main(cfg: DictConfig) -> None:
    path = generate(cfg)
    print(f"dataset: {path}\ninspect: python -m datagen.inspect {path}")


if __name__ == "__main__":
    main()
