"""`python -m datagen [overrides]` — thin Hydra entry point around generate(cfg).

Rerunning the same command resumes an interrupted run (its output dir depends only on
scale, seed and shard). Shards in parallel: `python -m datagen -m shard=0,1 num_shards=2
hydra/launcher=joblib` (or `hydra/launcher=submitit_slurm` on a cluster), then
`python -m datagen.merge out.h5 multirun/datagen/<scale>-seed<seed>/shard*/dataset.h5`.
"""

from datagen.generate import generate
from datagen.parts import parts_dir
from pushaff.core.entry import hydra_entry


def _generate(cfg) -> str:
    if cfg.get("dataset") == "pushnet":
        from datagen.pushnet import generate as generate_pushnet

        path = generate_pushnet(cfg)
    else:
        path = generate(cfg)
    if not path.exists():  # stopped early (stop_after): the parts so far
        return (f"unfinished: samples so far in {parts_dir(path)} (rerun the same command "
                f"to continue)\ninspect: python -m datagen.inspect --partial {path}")
    return f"dataset: {path}\ninspect: python -m datagen.inspect {path}"


main = hydra_entry("datagen", _generate, "datagen")

if __name__ == "__main__":
    main()
