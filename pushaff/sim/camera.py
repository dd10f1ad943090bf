"""Rendering-side models of the simulated camera, pure numpy.

The sensor models turn pybullet's exact images into those of a real RGB-D camera
(`depth_sensor_model`: D415-like depth noise growing with z^2, quantisation, holes at
depth edges and in blobs; `rgb_sensor_model`: exposure gain and noise), and the table's
appearance (`table_texture`, a seeded wood-like pattern, written by `write_png`). The
world (`pushaff.sim.world.SimWorld.render`) applies them; they change no physics.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def depth_sensor_model(depth: np.ndarray, rng: np.random.Generator, noise_std: float = 0.0,
                       hole_rate: float = 0.0, hole_radius: float = 1.5,
                       edge_holes: float = 0.0, edge_step: float = 0.005,
                       quantisation: float = 0.0) -> np.ndarray:
    """A D415-like depth image from the exact one: (H, W) float32 metres, 0 = missing.

    - `noise_std`: gaussian axial noise of this std (m) at z = 1 m, growing with z^2 (a
      stereo camera's constant disparity noise: sigma_z = z^2 sigma_d / (f b));
    - `quantisation`: depth rounded to multiples of this (m);
    - `edge_holes`: probability that a pixel at a depth discontinuity (a jump of more than
      `edge_step` to a 4-neighbour, in the exact depth) is missing, as stereo matching
      fails at object borders;
    - `hole_rate`: expected fraction of pixels missing in random discs of `hole_radius`
      pixels (specular / textureless spots).
    Exact zeros (missing already) stay missing.
    """
    z = np.asarray(depth, np.float64)
    out = z.copy()
    if noise_std > 0:
        out += rng.standard_normal(z.shape) * (noise_std * z ** 2)
    if quantisation > 0:
        out = np.round(out / quantisation) * quantisation
    drop = ~(z > 0)
    if edge_holes > 0:
        edge = np.zeros(z.shape, bool)
        jump_y = np.abs(np.diff(z, axis=0)) > edge_step
        jump_x = np.abs(np.diff(z, axis=1)) > edge_step
        edge[1:] |= jump_y
        edge[:-1] |= jump_y
        edge[:, 1:] |= jump_x
        edge[:, :-1] |= jump_x
        drop |= edge & (rng.random(z.shape) < edge_holes)
    if hole_rate > 0:
        r = max(float(hole_radius), 0.5)
        ri = int(math.floor(r))
        offs = [(dy, dx) for dy in range(-ri, ri + 1) for dx in range(-ri, ri + 1)
                if dy * dy + dx * dx <= r * r]
        # blob centres at a density that leaves `hole_rate` of the pixels covered
        seed_p = 1.0 - (1.0 - min(hole_rate, 0.999)) ** (1.0 / len(offs))
        seeds = rng.random(z.shape) < seed_p
        h, w = z.shape
        pad = np.zeros((h + 2 * ri, w + 2 * ri), bool)
        pad[ri:ri + h, ri:ri + w] = seeds
        for dy, dx in offs:
            drop |= pad[ri + dy:ri + dy + h, ri + dx:ri + dx + w]
    out[drop] = 0.0
    return np.clip(out, 0.0, None).astype(np.float32)


def rgb_sensor_model(rgb: np.ndarray, rng: np.random.Generator, noise_std: float = 0.0,
                     gain: float = 1.0) -> np.ndarray:
    """Exposure `gain` and additive gaussian noise (std as a fraction of full scale) on an
    (H, W, 3) uint8 image."""
    out = np.asarray(rgb, np.float64) * gain
    if noise_std > 0:
        out += rng.standard_normal(out.shape) * (255.0 * noise_std)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def _smooth_noise(rng: np.random.Generator, size: int, cells: tuple[int, int]) -> np.ndarray:
    """(size, size) value noise in [0, 1]: a random grid of `cells`, bilinear upsampled."""
    gy, gx = cells
    grid = rng.random((gy + 1, gx + 1))
    y = np.linspace(0, gy, size, endpoint=False)
    x = np.linspace(0, gx, size, endpoint=False)
    y0, x0 = y.astype(int), x.astype(int)
    fy, fx = (y - y0)[:, None], (x - x0)[None, :]
    fy, fx = fy * fy * (3 - 2 * fy), fx * fx * (3 - 2 * fx)  # smoothstep
    a, b = grid[y0][:, x0], grid[y0][:, x0 + 1]
    c, d = grid[y0 + 1][:, x0], grid[y0 + 1][:, x0 + 1]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy


def table_texture(kind: str, rgba, size: int = 1024, seed: int = 0) -> np.ndarray:
    """(size, size, 3) uint8 table texture of colour `rgba`: "noise" is a seeded wood-like
    pattern (grain stretched along one axis, wavy rings, speckle) around that colour."""
    if kind != "noise":
        raise ValueError(f"table_texture: unknown kind {kind!r}")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    warp = _smooth_noise(rng, size, (4, 4))
    grain = _smooth_noise(rng, size, (96, 6))  # long streaks along x
    y = np.linspace(0.0, 1.0, size)[:, None]
    rings = 0.5 + 0.5 * np.sin(2 * math.pi * (14 * y + 2.5 * warp))
    speckle = rng.random((size, size))
    shade = 0.78 + 0.16 * rings + 0.14 * grain + 0.06 * speckle  # ~[0.78, 1.14]
    base = np.asarray(rgba, float)[:3]
    img = np.clip(base[None, None] * shade[..., None], 0.0, 1.0)
    return np.round(img * 255).astype(np.uint8)


def write_png(path, rgb: np.ndarray) -> None:
    """Write an (H, W, 3) uint8 image as an 8-bit RGB PNG (zlib only, no imaging library)."""
    import struct
    import zlib

    rgb = np.ascontiguousarray(rgb, np.uint8)
    h, w = rgb.shape[:2]
    raw = b"".join(b"\x00" + rgb[r].tobytes() for r in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    Path(path).write_bytes(b"\x89PNG\r\n\x1a\n"
                           + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                           + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b""))

