"""How far apart the clocks of a push's tip and object streams are (the dataset's streams
are not synchronised): the lag of the object's motion behind the tip's at the push's onset."""

from __future__ import annotations

import numpy as np

from pushaff.core.geometry import rotate, to_object
from pushaff.data.mitpush.reader import RealPush

RATE = 1000.0  # Hz the speeds are resampled at: the lag's resolution is 1 ms
SMOOTH = 0.015  # s of moving average on the speeds (Vicon at ~240 Hz is noisy)


def speeds(push: RealPush, rate: float = RATE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(clock, tip speed, speed of the object's material point under the tip at rest),
    m/s, on a uniform clock of `rate` over the push."""
    t = np.arange(push.t[0], push.t[-1], 1.0 / rate)
    tip = np.stack([np.interp(t, push.t, c) for c in push.tip.T], axis=1)
    pose = np.stack([np.interp(t, push.t, c) for c in push.object_pose.T], axis=1)
    anchor = to_object(push.object_pose[0], push.tip[0])
    point = pose[:, :2] + rotate(np.broadcast_to(anchor, (len(t), 2)), pose[:, 2])
    k = np.ones(max(1, int(SMOOTH * rate))) / max(1, int(SMOOTH * rate))

    def speed(xy: np.ndarray) -> np.ndarray:
        return np.convolve(np.linalg.norm(np.gradient(xy, t, axis=0), axis=1), k, "same")

    return t, speed(tip), speed(point)


def motion_lag(push: RealPush, max_lag: float = 0.06, window: float = 0.25) -> float:
    """Seconds the object's motion onset trails the tip's (> 0: the object stream is late),
    by the normalised cross-correlation of the two speed profiles over the first `window`
    s of the motion, searched within +-max_lag. It bounds a clock offset between the
    streams: the tip's compliance and the gap it closes delay the object too."""
    t, vt, vo = speeds(push)
    w = (t >= -max_lag) & (t <= window)
    a = vt[w] - vt[w].mean()
    best, lag = -np.inf, 0.0
    for k in np.arange(-int(max_lag * RATE), int(max_lag * RATE) + 1) / RATE:
        # outside the clock the object rests: np.interp holds the edge speed (about 0)
        b = np.interp(t[w] + k, t, vo)
        b = b - b.mean()
        c = float(a @ b) / (np.linalg.norm(a) * np.linalg.norm(b) + 1e-12)
        if c > best:
            best, lag = c, float(k)
    return lag
