"""Realism knobs of `rig=sim_real`: where the pybullet world stops matching the model.

The analytical model assumes a known, uniform pressure, one friction coefficient, a pusher
that goes where it is told and a camera whose pose is known. Each knob breaks one of these
as a real rig does (the figure each imitates is in conf/rig/sim_real.yaml). Every knob has
`enabled` and `scale` (its magnitudes times `scale`); `only=<knob>` leaves that knob alone on,
so an ablation is one Hydra sweep (`rig.realism.only=pressure,table_friction,...`).
`Realism.draw` makes a trial's draws from its seed; `pushaff.rig.sim_rig.SimRig` applies
them. All knobs off, the world is the plain sim rig's.

Latency: the rig observes right after a push ends, before it retracts, and the camera's
frame is `latency.seconds` old: it shows the world that long before the pusher reached
the push's end (the object still moving, the pusher in contact and in view). A real loop
does not wait for the scene to settle; the sim rig still lets the world settle before the
next push, so only what the rig sees lags.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pushaff.core.errors import ConfigError

# knob -> {magnitude field: (default, largest allowed value at scale 1)}
KNOBS: dict[str, dict[str, tuple[float, float]]] = {
    "pressure": {"l_spread": (0.15, 0.5)},  # support l x (1 + U(-s, s)) per trial
    "table_friction": {"spread": (0.3, 0.9), "patch": (0.05, 1.0)},  # +-30 % patches
    "pusher_friction": {"spread": (0.2, 0.9)},  # pusher-object mu per trial
    "anisotropy": {"ratio": (0.05, 0.5)},  # table mu 1 +- ratio along / across the grain
    "tracking": {"std": (0.0007, 0.005)},  # m of start and end position error per push
    "compliance": {"lateral_force": (0.7, 200.0)},  # N the tip resists sideways (/ scale)
    "speed": {"spread": (0.2, 0.9)},  # push speed x (1 + U(-s, s)) per push
    "extrinsics": {"pos": (0.002, 0.02), "rot_deg": (0.5, 5.0)},  # calibration error
    "exposure": {"spread": (0.15, 0.9)},  # rgb gain x (1 + U(-s, s)) per frame
    "latency": {"seconds": (0.066, 0.2)},  # age of the frame seen as a push ends
    # the model error left after identification: the object's rest pose after a push off
    # by N(0, std) per axis (m) and in yaw (deg), std x sqrt(COM travel / 1 cm)
    "residual": {"pos_std": (0.0009, 0.01), "rot_deg": (1.1, 10.0)},
}
MAX_SCALE = 3.0


@dataclass
class Draws:
    """One trial's realisation of the knobs (what `SimRig` applies)."""

    l_scale: float = 1.0
    mu_pusher_scale: float = 1.0
    patches: np.ndarray | None = None  # (n, n) table mu factors on a grid of patch cells
    patch: float = 0.05
    grain: float = 0.0  # rad, the object's friction axis in its frame
    rng: np.random.Generator = field(default_factory=lambda: np.random.default_rng(0))
    # the residual knob's own stream, so switching it leaves the other knobs' draws alone
    residual_rng: np.random.Generator = field(
        default_factory=lambda: np.random.default_rng(1))


class Realism:
    """The knobs of a `rig.realism` mapping, range-checked (ConfigError naming the key)."""

    def __init__(self, cfg: Mapping[str, Any] | None = None) -> None:
        cfg = dict(cfg or {})
        self.seed = int(cfg.pop("seed", 0))
        self.only = cfg.pop("only", None)
        unknown = set(cfg) - set(KNOBS)
        if unknown:
            raise ConfigError(f"rig.realism: unknown knobs {sorted(unknown)}; one of "
                              f"{sorted(KNOBS)} (and only, seed)")
        if self.only not in (None, "none", *KNOBS):
            raise ConfigError(f"rig.realism.only={self.only!r} is not a knob: one of "
                              f"{sorted(KNOBS)} or none")
        self.values: dict[str, dict] = {}
        for knob, fields in KNOBS.items():
            k = dict(cfg.get(knob) or {})
            on = bool(k.pop("enabled", False))
            scale = float(k.pop("scale", 1.0))
            if self.only is not None:
                on = knob == self.only
            if not 0.0 <= scale <= MAX_SCALE:
                raise ConfigError(f"rig.realism.{knob}.scale={scale} must be in "
                                  f"[0, {MAX_SCALE:g}]")
            bad = set(k) - set(fields)
            if bad:
                raise ConfigError(f"rig.realism.{knob}: unknown keys {sorted(bad)}; has "
                                  f"on, scale, {', '.join(fields)}")
            vals = {}
            for name, (default, top) in fields.items():
                v = float(k.get(name, default))
                if not 0.0 <= v <= top or (name in ("patch", "lateral_force") and v <= 0):
                    raise ConfigError(f"rig.realism.{knob}.{name}={v} must be in "
                                      f"{'(0' if name in ('patch', 'lateral_force') else '[0'}"
                                      f", {top:g}]")
                vals[name] = v
            if on and scale > 0:
                self.values[knob] = {n: v * scale for n, v in vals.items()}
                if knob == "table_friction":  # the patch size does not scale
                    self.values[knob]["patch"] = vals["patch"]
                if knob == "compliance":  # more compliance: less resisting force
                    self.values[knob]["lateral_force"] = vals["lateral_force"] / scale
        for knob in ("table_friction", "pusher_friction", "speed"):
            if self.values.get(knob, {}).get("spread", 0.0) >= 1.0:
                raise ConfigError(f"rig.realism.{knob}: spread x scale = "
                                  f"{self.values[knob]['spread']:g} must stay below 1")

    def on(self, knob: str) -> bool:
        return knob in self.values

    def get(self, knob: str, name: str, off: float = 0.0) -> float:
        return self.values[knob][name] if knob in self.values else off

    def sim_fields(self) -> dict:
        """The SimConfig fields fixed for the rig's life: pressure model, compliance, the
        camera's calibration error (one calibration, drawn from `seed`) and exposure."""
        out = {}
        if self.on("pressure"):
            out["pressure"] = "mass"
        if self.on("compliance"):
            out["pusher_lateral_force"] = self.get("compliance", "lateral_force")
            out["pusher_lateral_return"] = 0.1  # springs back at 10 % of push speed
        if self.on("extrinsics"):
            rng = np.random.default_rng([self.seed, 11])
            out["camera_pos_error"] = tuple(_unit(rng, 3) * self.get("extrinsics", "pos"))
            out["camera_rot_error"] = tuple(
                _unit(rng, 3) * math.radians(self.get("extrinsics", "rot_deg")))
        if self.on("exposure"):
            out["rgb_gain_spread"] = self.get("exposure", "spread")
        return out

    def draw(self, trial_seed: int, name: str) -> Draws:
        """A trial's draws, from (realism seed, trial seed, object name)."""
        rng = np.random.default_rng([self.seed, int(trial_seed) & 0x7FFFFFFF,
                                     zlib.crc32(name.encode())])
        d = Draws(rng=rng, residual_rng=np.random.default_rng(
            [self.seed, int(trial_seed) & 0x7FFFFFFF, zlib.crc32(name.encode()), 5]))
        d.l_scale = 1.0 + self.get("pressure", "l_spread") * rng.uniform(-1, 1)
        d.mu_pusher_scale = 1.0 + self.get("pusher_friction", "spread") * rng.uniform(-1, 1)
        if self.on("table_friction"):
            d.patch = self.get("table_friction", "patch")
            n = int(math.ceil(PATCH_EXTENT / d.patch))
            d.patches = 1.0 + self.get("table_friction", "spread") * rng.uniform(-1, 1, (n, n))
        # the grain is the object's (one per object, not per trial)
        d.grain = np.random.default_rng([self.seed, zlib.crc32(name.encode()), 3]).uniform(
            0, math.pi)
        return d

    def executed(self, d: Draws, start: np.ndarray, end: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
        """(start, end) of a push line as the arm executes it: each off by the tracking
        error (gaussian std per axis; end drawn first). Unchanged with the knob off."""
        std = self.get("tracking", "std")
        if std <= 0:
            return start, end
        end = end + d.rng.normal(0.0, std, 2)
        return start + d.rng.normal(0.0, std, 2), end

    def residual(self, d: Draws, travel: float) -> np.ndarray | None:
        """(dx, dy, dtheta) added to the object's rest pose (about its COM) after a push
        that moved the COM `travel` m; None with the knob off. The std grows with the
        square root of the travel, as the real pushes' error does along the push."""
        if not self.on("residual"):
            return None
        k = math.sqrt(max(travel, 0.0) / RESIDUAL_UNIT)
        xy = d.residual_rng.normal(0.0, self.get("residual", "pos_std") * k, 2)
        th = d.residual_rng.normal(0.0, math.radians(self.get("residual", "rot_deg")) * k)
        return np.array([xy[0], xy[1], th])

    def push_speed(self, d: Draws, speed: float) -> float:
        """This push's speed (x (1 + U(-s, s))). Draws even with the knob off (s = 0), so
        the other knobs' draws do not depend on this one."""
        return speed * (1.0 + self.get("speed", "spread") * d.rng.uniform(-1, 1))

    def table_mu_under(self, d: Draws, mu: float, pose: np.ndarray, com: np.ndarray,
                       heading: np.ndarray) -> float | None:
        """Table friction under an object at `pose` (COM `com` in its frame) pushed along
        `heading` (world vector); None with neither friction knob on."""
        if not (self.on("table_friction") or self.on("anisotropy")):
            return None
        c, s = math.cos(pose[2]), math.sin(pose[2])
        xy = pose[:2] + np.array([[c, -s], [s, c]]) @ np.asarray(com, float)
        return self.table_mu(d, mu, xy, math.atan2(heading[1], heading[0]), float(pose[2]))

    def table_mu(self, d: Draws, mu: float, xy: np.ndarray, heading: float,
                 theta: float) -> float:
        """Table friction under an object at `xy` (its COM, world) sliding along
        `heading` (rad, world) at yaw `theta`: the patch's factor, and the anisotropy's
        1 + ratio cos 2(heading - theta - grain)."""
        f = 1.0
        if d.patches is not None:
            n = len(d.patches)
            i, j = (np.clip(np.floor((np.asarray(xy, float) + PATCH_EXTENT / 2) / d.patch),
                            0, n - 1).astype(int))
            f *= float(d.patches[j, i])
        a = self.get("anisotropy", "ratio")
        if a:
            f *= 1.0 + a * math.cos(2.0 * (heading - theta - d.grain))
        return mu * f


RESIDUAL_UNIT = 0.01  # m of COM travel the residual's std is given for
PATCH_EXTENT = 0.6  # m: the patch grid covers this square about the origin (the workspace)


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    v = rng.standard_normal(n)
    return v / np.linalg.norm(v)
