"""`python -m evaluation.real_checks <dir>`: what the nominal rollout's end error on real
pushes is sensitive to, per object (docs/results/real_pushes.md "Where the rotation error comes
from"): the signed rotation bias, the tip radius, the l scale and mu, a yaw offset of the
object frame, the frame the tip starts imply, the end pose at rest, and the clock lag of
the object stream behind the tip's with its effect on the poses along the push, and the
table friction the measured force implies."""

from __future__ import annotations

import sys
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from evaluation.real_models import Case, Params, make_case, rollout_many
from pushaff.core.geometry import rotate, to_object, wrap
from pushaff.data.mitpush import TIP_RADIUS, mit_shapes, read_pushes
from pushaff.data.mitpush.sync import motion_lag
from pushaff.dynamics.quasistatic import rollout


def end_errors(cases: list[Case], params: Params, radius: float = TIP_RADIUS,
               yaw: float = 0.0) -> tuple[float, float, float]:
    """Median end (mm, |deg|, signed deg: > 0 the model turns more than measured), with
    the object frame turned by `yaw` (rad) against the measured one."""
    shape = cases[0].shape
    pos, rot = [], []
    for c in cases:
        r = rollout(shape, c.pose0 + [0, 0, yaw], params.com_of(shape), params.l_of(shape),
                    params.mu, c.tip0, c.u, n_steps=50, radius=radius).poses[0, -1]
        pos.append(np.linalg.norm(r[:2] - c.measured[-1, :2]) * 1000)
        turn = np.sign(c.measured[-1, 2] - c.pose0[2])
        rot.append(np.degrees(wrap(r[2] - yaw - c.measured[-1, 2])) * turn)
    rot = np.array(rot)
    return float(np.median(pos)), float(np.median(np.abs(rot))), float(np.median(rot))


def frame_fit(cases: list[Case]) -> tuple[float, float, float]:
    """(dx mm, dy mm, dyaw deg) of the outline that puts every tip at rest one tip radius
    outside it (least squares)."""
    shape = cases[0].shape
    q = np.array([to_object(c.pose0, c.tip0) for c in cases])
    x = least_squares(lambda x: shape.signed_distance(rotate(q - x[:2], -x[2])) - TIP_RADIUS,
                      [0.0, 0.0, 0.0]).x
    return x[0] * 1000, x[1] * 1000, float(np.degrees(x[2]))


def lag_effect(cases: list[Case]) -> tuple[np.ndarray, np.ndarray]:
    """Median (pos mm, rot deg) errors at 1-4 cm, nominal rollout, as read and with the
    object stream moved earlier by each push's `motion_lag`."""
    out = []
    for shift in (False, True):
        errs = []
        for c in cases:
            p = c.push
            if shift:
                p = replace(p, object_pose=np.stack([np.interp(p.t + motion_lag(p), p.t, col)
                                                     for col in p.object_pose.T], 1))
            c2 = make_case(p)
            pred = rollout_many([c2], Params())[0][:4]
            errs.append(np.c_[np.linalg.norm(pred[:, :2] - c2.measured[:4, :2], axis=1) * 1e3,
                              np.degrees(np.abs(wrap(pred[:, 2] - c2.measured[:4, 2])))])
        out.append(np.median(np.array([e for e in errs if len(e) == 4]), axis=0))
    return out[0], out[1]


def table_friction(cases: list[Case], mass: float) -> tuple[float, int]:
    """(median |F| / mg over the middle 40 % of the travel of the pushes straight along
    the normal, their count): a lower bound of the table friction (a translating object
    takes mu_s mg, a turning one less)."""
    out = []
    for c in cases:
        p = c.push
        if abs(p.name.angle) > 0.05:
            continue
        mid = (p.travel > 0.3 * p.travel[-1]) & (p.travel < 0.7 * p.travel[-1])
        f = np.linalg.norm(p.force[mid] - p.force[:5].mean(axis=0), axis=1)
        out.append(np.median(f) / (mass * 9.81))
    return (float(np.median(out)) if out else float("nan")), len(out)


def report(root) -> str:
    from omegaconf import OmegaConf

    from pushaff.data.mitpush import OBJECT_SET

    masses = {k: float(v.mass) for k, v in OmegaConf.load(OBJECT_SET).shapes.items()
              if "mass" in v}
    pushes, _ = read_pushes(root, mit_shapes())
    groups: dict[str, list[Case]] = {}
    for p in pushes:
        groups.setdefault(f"{p.name.object}/{p.name.surface}", []).append(make_case(p))
    lines = ["| object | n | nominal mm / deg / signed deg | tip r=0 | r=6 mm | l x0.85 | "
             "l x1.15 | mu 0.15 | mu 0.35 | yaw -3 deg | yaw +3 deg | frame fit dx, dy mm, "
             "dyaw deg | end drift mm | lag ms median [p10, p90] | table mu >= (pushes) |",
             "|" + "---|" * 15]
    nom = Params()
    for name, cs in sorted(groups.items()):
        cells = [end_errors(cs, nom), end_errors(cs, nom, radius=0.0),
                 end_errors(cs, nom, radius=0.006), end_errors(cs, replace(nom, l_scale=0.85)),
                 end_errors(cs, replace(nom, l_scale=1.15)), end_errors(cs, replace(nom, mu=0.15)),
                 end_errors(cs, replace(nom, mu=0.35)), end_errors(cs, nom, yaw=-np.radians(3)),
                 end_errors(cs, nom, yaw=np.radians(3))]
        txt = [f"{cells[0][0]:.2f} / {cells[0][1]:.2f} / {cells[0][2]:+.2f}"]
        txt += [f"{a:.2f} / {b:.2f}" for a, b, _ in cells[1:]]
        # the object moves on after the clock's end sample (the push's measured end)?
        drift = np.median([np.linalg.norm(c.push.object_pose[-1, :2] - c.push.object_pose[
            -int(0.02 * len(c.push.t) / max(c.push.t[-1], 1e-9)) - 1, :2]) * 1000 for c in cs])
        lags = np.array([motion_lag(c.push) * 1000 for c in cs])
        fx = frame_fit(cs)
        mu_s, n_s = table_friction(cs, masses.get(cs[0].shape.name, float("nan")))
        lines.append(f"| {name} | {len(cs)} | " + " | ".join(txt) +
                     f" | {fx[0]:.2f}, {fx[1]:.2f}, {fx[2]:.2f} | {drift:.3f} | "
                     f"{np.median(lags):.0f} [{np.quantile(lags, .1):.0f}, "
                     f"{np.quantile(lags, .9):.0f}] | {mu_s:.2f} ({n_s}) |")
    before, after = lag_effect([c for cs in groups.values() for c in cs])
    lines += ["", "Median error at 1, 2, 3, 4 cm, nominal rollout, as read: "
              + ", ".join(f"{a:.2f} mm / {b:.2f} deg" for a, b in before),
              "; with each push's lag removed: "
              + ", ".join(f"{a:.2f} mm / {b:.2f} deg" for a, b in after)]
    return "\n".join(lines)


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python -m evaluation.real_checks <dir of real pushes>")
    print(report(sys.argv[1]))
