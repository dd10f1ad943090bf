"""The paper's affordance figure (`affordance_figure.png`): the predicted translation of the
COM for the 5 cm pushes at 0 and 60 degrees from the normal at every outline point of the
test objects, analytical beside learned (python -m evaluation.affordance_eval --figure-only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pushaff.core.figures import save_figure
from pushaff.core.geometry import rotate
from pushaff.core.paths import PROJECT_ROOT
from pushaff.dynamics.affordance import ANGLES_DEG, LENGTHS, AnalyticalAffordance, State
from pushaff.objects.sets import load_object_set
from pushaff.objects.shape import Shape
from pushaff.planning.learned import LearnedAffordance

FIGURE_ANGLES = (0.0, 60.0)  # push directions of the figure, degrees from the normal
FIGURE_LENGTH = 1  # index into LENGTHS: the 5 cm push
TEST_OBJECTS = PROJECT_ROOT / "conf/objects/test.yaml"


def _push_index(angle_deg: float, length_index: int = FIGURE_LENGTH) -> int:
    return ANGLES_DEG.index(angle_deg) * len(LENGTHS) + length_index


def com_translation(motion: np.ndarray, com: np.ndarray) -> np.ndarray:
    """|COM displacement| (same units as motion) from (..., 3) origin motion."""
    dth = motion[..., 2]
    return np.linalg.norm(motion[..., :2] + rotate(com, dth) - com, axis=-1)


def figure_data(shapes: dict[str, Shape], checkpoint: Path | None, mu: float = 0.5) -> dict:
    """{object: {(model, angle): (points, magnitude mm, feasible)}} for the 5 cm pushes."""
    data = {}
    for name, shape in shapes.items():
        com = shape.centroid
        state = State(np.zeros(3), com, shape.limit_surface_ratio(), mu)
        models = {"ana": AnalyticalAffordance(shape)}
        if checkpoint is not None:
            models["lrn"] = LearnedAffordance(shape, checkpoint)
        data[name] = {}
        for mname, model in models.items():
            amap = model.predict(state)
            for ang in FIGURE_ANGLES:
                k = _push_index(ang)
                data[name][mname, ang] = (amap.points, com_translation(amap.motion[:, k], com)
                                          * 1e3, amap.feasible, amap.pushes[:, k])
    return data


def affordance_figure(out: Path, checkpoint: Path | None, mu: float = 0.5,
                      shapes: dict[str, Shape] | None = None) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from omegaconf import OmegaConf

    if shapes is None:
        shapes = load_object_set(OmegaConf.load(TEST_OBJECTS).shapes)
    data = figure_data(shapes, checkpoint, mu)
    vmax = max(float(m.max()) for d in data.values() for (_, m, _, _) in d.values())
    vmax = max(vmax, 1e-6)
    cols = [(m, a) for a in FIGURE_ANGLES for m in ("ana", "lrn")]
    fig, axes = plt.subplots(len(shapes), len(cols), figsize=(3.0 * len(cols),
                             2.9 * len(shapes)), squeeze=False, constrained_layout=True)
    cmap = plt.get_cmap("inferno")
    sc = None
    for i, (name, shape) in enumerate(shapes.items()):
        o = np.vstack([shape.outline, shape.outline[:1]])
        for j, (mname, ang) in enumerate(cols):
            ax = axes[i, j]
            ax.plot(o[:, 0], o[:, 1], "-", color="0.6", lw=0.8)
            ax.plot(*shape.centroid, "+", color="tab:blue", ms=7)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            pad = 0.025
            lo, hi = shape.outline.min(0) - pad, shape.outline.max(0) + pad
            ax.set_xlim(lo[0], hi[0])
            ax.set_ylim(lo[1], hi[1])
            if i == 0:
                ax.set_title(f"{mname}, {ang:.0f}° to the normal", fontsize=10)
            if j == 0:
                ax.set_ylabel(name, fontsize=11)
            if (mname, ang) not in data[name]:
                ax.text(0.5, 0.5, "no checkpoint", ha="center", va="center",
                        transform=ax.transAxes, color="0.4")
                continue
            pts, mag, feas, push = data[name][mname, ang]
            sc = ax.scatter(pts[:, 0], pts[:, 1], c=mag, cmap=cmap, vmin=0, vmax=vmax, s=9,
                            edgecolors="none", zorder=3)
            if (~feas).any():  # the pusher does not fit there (inside narrow notches)
                ax.scatter(pts[~feas, 0], pts[~feas, 1], marker="x", s=10, c="tab:cyan",
                           lw=0.6, zorder=4)
            step = max(1, len(pts) // 10)  # a few arrows: the push direction (1 cm long)
            d = push[::step] / np.linalg.norm(push[::step], axis=1, keepdims=True) * 0.01
            start = pts[::step] - 1.3 * d
            ax.quiver(start[:, 0], start[:, 1], d[:, 0], d[:, 1], angles="xy",
                      scale_units="xy", scale=1, width=0.006, color="0.35", zorder=2)
    if sc is not None:
        cb = fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8)
        cb.set_label("predicted COM translation of the 5 cm push [mm]")
    fig.suptitle(f"Predicted translation magnitude (brighter is higher), centred COM, "
                 f"l = limit_surface_ratio(), μ = {mu}", fontsize=10)
    return save_figure(fig, out, dpi=110)
