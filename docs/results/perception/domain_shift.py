"""Writes docs/results/perception/domain_shift.png: two scenes rendered by the default sim rig and
by `rig@sim=sim_shifted` (rgb and depth; white depth = missing).

    python docs/results/perception/domain_shift.py [out.png]
"""

import sys
from pathlib import Path

import matplotlib
import numpy as np
from hydra import compose, initialize_config_dir

from datagen.generate import sim_config
from pushaff.objects.params import ObjectParams
from pushaff.objects.shape import PROJECT_ROOT, load_object_set
from pushaff.sim import SimWorld

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

RIGS = ("sim", "sim_shifted")
SCENES = (("tri2", (0.1, 0.02, 0.5)), ("ell", (0.04, -0.03, 2.0)))


def rig_config(rig: str):
    with initialize_config_dir(config_dir=str(PROJECT_ROOT / "conf"), version_base="1.3"):
        return compose("datagen", overrides=[f"rig@sim={rig}"])


def main(out: Path) -> None:
    shapes = load_object_set(rig_config("sim").train_objects.shapes, PROJECT_ROOT)
    imgs = {}
    for rig in RIGS:
        with SimWorld(sim_config(rig_config(rig))) as w:
            imgs[rig] = []
            for name, pose in SCENES:
                s = shapes[name]
                w.load_object(s, ObjectParams(com=s.centroid, mass=0.5, mu_surface=0.3,
                                              mu_pusher=0.3))
                w.set_object_pose(pose)
                imgs[rig].append(w.render())
    a, b = imgs["sim"][0], imgs["sim_shifted"][0]
    ok = b["depth"] > 0
    print(f"masks equal: {all((x['mask'] == y['mask']).all() for x, y in zip(*imgs.values()))}"
          f", missing depth {1 - ok.mean():.1%}, depth noise std "
          f"{np.std((b['depth'] - a['depth'])[ok & ~a['mask']]) * 1e3:.2f} mm")
    fig, ax = plt.subplots(2, 4, figsize=(13, 6.6))
    for r, rig in enumerate(RIGS):
        for j, (name, _) in enumerate(SCENES):
            im = imgs[rig][j]
            ax[r, 2 * j].imshow(im["rgb"])
            ax[r, 2 * j].set_title(f"{rig}: rgb ({name})", fontsize=9)
            d = ax[r, 2 * j + 1].imshow(np.where(im["depth"] > 0, im["depth"], np.nan),
                                        cmap="viridis", vmin=1.485, vmax=1.502)
            ax[r, 2 * j + 1].set_title(f"{rig}: depth (white = missing)", fontsize=9)
            plt.colorbar(d, ax=ax[r, 2 * j + 1], fraction=0.046, label="m")
    for a_ in ax.flat:
        a_.axis("off")
    fig.suptitle("default sim rig (top) vs rig@sim=sim_shifted (bottom): same scenes, "
                 "identical masks", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    print(out)


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1
         else PROJECT_ROOT / "docs" / "results" / "perception" / "domain_shift.png")
