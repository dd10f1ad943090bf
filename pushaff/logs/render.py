"""Render episode logs (MCAP, `pushaff.logs`) as an MP4, a GIF or one PNG frame.

`python -m pushaff.logs render <file.mcap | dir>... --out <file.mp4 | file.gif | file.png>`
(`main` here takes the same arguments without the word `render`).

Everything comes from the log alone. A tile is a metric top-down view of the table, with
the camera image beside it where the rig logged one, and a caption band underneath:

    goal outline + cross at its position   green   (as in the log's /scene)
    true outline (where logged)            blue, pale fill
    estimate outline + cross at its pose   orange  (the estimator's own outline, /scene)
    contact candidates                     dots, red (worst cost) to green (best)
    chosen push                            crimson arrow from the contact
    pusher path during the push            purple line; the pusher a grey disc
    caption                                title (metadata), step, pose error, plan time

The top-down view maps the world to pixels by one fixed similarity per render
(`WorldView.fit`: the extent of the goal, every logged outline, the plans and the pusher
paths, with a margin; +x right, +y up; several logs share one view), so a pixel test can
find things where the log puts them. The camera panel is the square of the image around
the top-down view's region (its corners projected with the logged K and camera pose; the
whole image where it has no calibration), with the goal, true and estimated outlines
projected onto it. Lines are drawn without anti-aliasing, so colours are exact.

Frames: one per observation (the state the planner saw, with its candidates and chosen
push), then `push_frames` along each push: the pusher moves along the logged path and the
true pose is interpolated between the observations before and after it (the estimate is
held: it only changes at an observation). The last frame is held for `hold` seconds.
Several logs are tiled (one row up to three, then a grid), shorter ones padded with their
last frame, each titled by its metadata. A directory stands for every `*.mcap` under it.

A log the writer never finished (a crash) renders as far as it goes: a line on stderr and
"UNFINISHED LOG" in the caption.

MP4 through OpenCV (fourcc mp4v), GIF through Pillow (identical consecutive frames are
merged into one longer frame, as GIF players expect), PNG through Pillow.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import cv2
import numpy as np

from pushaff.core.errors import UserError
from pushaff.logs.render_draw import ALERT, BACKGROUND, Renderer
from pushaff.logs.render_log import LoggedEpisode, find_logs, load
from pushaff.logs.render_view import WorldView, extent_points, frame_specs

SUFFIXES = (".mp4", ".gif", ".png")


# ---- several episodes -----------------------------------------------------------------
class Composition:
    """Several episodes in one shared view, tiled; shorter ones hold their last frame."""

    def __init__(self, episodes: list[LoggedEpisode], size: int = 512, push_frames: int = 6,
                 hold_frames: int = 0, camera: bool = True):
        if not episodes:
            raise UserError("no episode to render")
        view = WorldView.fit(np.vstack([extent_points(e) for e in episodes]), size)
        self.view = view
        self.renderers = [Renderer(e, view, camera) for e in episodes]
        self.specs = [frame_specs(e, push_frames, hold_frames) for e in episodes]
        self.n_frames = max(len(s) for s in self.specs)
        n = len(episodes)
        self.cols = n if n <= 3 else math.ceil(math.sqrt(n))
        self.rows = math.ceil(n / self.cols)
        self.tile_w = max(r.width for r in self.renderers)
        self.tile_h = size + self.renderers[0].band
        self.shape = (self.rows * self.tile_h, self.cols * self.tile_w, 3)

    def frame(self, t: int) -> np.ndarray:
        if len(self.renderers) == 1:
            r, specs = self.renderers[0], self.specs[0]
            return r.tile(specs[min(t, len(specs) - 1)]) if specs else self._empty(r)
        img = np.full(self.shape, 255, np.uint8)
        for j, (r, specs) in enumerate(zip(self.renderers, self.specs, strict=True)):
            y, x = (j // self.cols) * self.tile_h, (j % self.cols) * self.tile_w
            tile = r.tile(specs[min(t, len(specs) - 1)]) if specs else self._empty(r)
            img[y:y + tile.shape[0], x:x + tile.shape[1]] = tile
        return img

    def _empty(self, r: Renderer) -> np.ndarray:
        img = np.full((self.tile_h, r.width, 3), BACKGROUND, np.uint8)
        cv2.putText(img, f"{r.ep.title}: no observation logged", (6, self.tile_h // 2),
                    cv2.FONT_HERSHEY_SIMPLEX, r.font, ALERT, 1, cv2.LINE_AA)
        return img


# ---- writers --------------------------------------------------------------------------
def _even(img: np.ndarray) -> np.ndarray:
    """Pad to even width and height (what MP4 encoders want)."""
    h, w = img.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return img
    return cv2.copyMakeBorder(img, 0, h % 2, 0, w % 2, cv2.BORDER_CONSTANT, value=(0, 0, 0))


def _progress(total: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="frame", desc="render", file=sys.stderr,
                disable=not enabled or total < 40, leave=False)


def write_video(comp: Composition, out: Path, fps: float = 10.0, progress: bool = True
                ) -> int:
    """All frames to `out` (.mp4 or .gif); returns the number of frames rendered."""
    out.parent.mkdir(parents=True, exist_ok=True)
    suffix = out.suffix.lower()
    bar = _progress(comp.n_frames, progress)
    try:
        if suffix == ".mp4":
            h, w = _even(comp.frame(0)).shape[:2]
            vw = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (w, h))
            if not vw.isOpened():
                raise UserError(f"OpenCV cannot write {out} (mp4v)")
            try:
                for t in range(comp.n_frames):
                    vw.write(cv2.cvtColor(_even(comp.frame(t)), cv2.COLOR_RGB2BGR))
                    bar.update()
            finally:
                vw.release()
        elif suffix == ".gif":
            from PIL import Image

            frames: list[np.ndarray] = []
            durations: list[float] = []
            ms = 1000.0 / fps
            for t in range(comp.n_frames):
                f = comp.frame(t)
                if frames and np.array_equal(f, frames[-1]):
                    durations[-1] += ms  # a held frame: one longer GIF frame
                else:
                    frames.append(f)
                    durations.append(ms)
                bar.update()
            images = [Image.fromarray(f).quantize(colors=255, method=Image.Quantize.MEDIANCUT,
                                                  dither=Image.Dither.NONE) for f in frames]
            images[0].save(out, save_all=True, append_images=images[1:], loop=0,
                           duration=[int(round(d)) for d in durations], optimize=False,
                           disposal=1)
        else:
            raise UserError(f"--out {out}: give a .mp4 or .gif file (or .png with --frame)")
    finally:
        bar.close()
    return comp.n_frames


def write_frame(comp: Composition, t: int, out: Path) -> int:
    """Frame t (negative: from the end) as a PNG; returns its index."""
    from PIL import Image

    if not -comp.n_frames <= t < comp.n_frames:
        raise UserError(f"--frame {t}: this render has {comp.n_frames} frames "
                        f"(0..{comp.n_frames - 1}, or negative from the end)")
    t %= comp.n_frames
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(comp.frame(t)).save(out)
    return t


# ---- CLI ------------------------------------------------------------------------------
def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="python -m pushaff.logs render",
        description="Render episode logs as a video (MP4, GIF) or one frame (PNG): top-down "
                    "metric view, the camera image beside it where logged, outlines, "
                    "candidates, push and caption. Several logs are tiled side by side.")
    ap.add_argument("logs", nargs="+", type=Path, metavar="LOG",
                    help="episode log (.mcap), or a directory: every *.mcap under it, tiled "
                         "side by side")
    ap.add_argument("--out", type=Path, required=True,
                    help="output .mp4 or .gif, or .png with --frame")
    ap.add_argument("--frame", type=int, default=None, metavar="N",
                    help="write only frame N (negative: from the end) as a PNG")
    ap.add_argument("--size", type=int, default=512,
                    help="tile size in pixels: the top-down view is size x size (default 512)")
    ap.add_argument("--fps", type=float, default=10.0, help="frames per second (default 10)")
    ap.add_argument("--push-frames", type=int, default=6,
                    help="frames interpolated along each push (default 6; 0: none)")
    ap.add_argument("--hold", type=float, default=1.0,
                    help="seconds the last frame is held (default 1)")
    ap.add_argument("--no-camera", action="store_true",
                    help="only the top-down view, even where a camera image was logged")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap


def main(argv: list[str] | None = None) -> int:
    """`python -m pushaff.logs render ...`; returns the exit code (2: bad input)."""
    args = parser().parse_args(argv)
    try:
        if args.size < 64:
            raise UserError(f"--size {args.size}: give at least 64 pixels")
        if args.fps <= 0 or args.push_frames < 0 or args.hold < 0:
            raise UserError("--fps must be > 0, --push-frames and --hold >= 0")
        suffix = args.out.suffix.lower()
        if suffix not in SUFFIXES:
            raise UserError(f"--out {args.out}: give a .mp4, .gif or .png file")
        if (args.frame is not None) != (suffix == ".png"):
            raise UserError("a single frame goes to a .png: give --frame N with --out f.png"
                            if suffix == ".png" else
                            f"--frame writes a .png, not {suffix}: give --out f.png")
        episodes = [load(p) for p in find_logs(args.logs)]
        for e in episodes:
            if not e.complete:
                print(f"{e.path}: unfinished log (the writer did not close it); rendering "
                      f"the {len(e.steps)} observations it holds", file=sys.stderr)
        hold = 0 if args.frame is not None else int(round(args.hold * args.fps))
        comp = Composition(episodes, args.size, args.push_frames, hold,
                           camera=not args.no_camera)
        if comp.n_frames == 0:
            raise UserError("no observation logged in " + ", ".join(
                str(e.path) for e in episodes))
        if args.frame is not None:
            t = write_frame(comp, args.frame, args.out)
            print(f"frame {t} of {comp.n_frames} -> {args.out}")
        else:
            n = write_video(comp, args.out, args.fps, progress=not args.no_progress)
            h, w = comp.shape[:2]
            print(f"{n} frames, {w}x{h}, {n / args.fps:.1f} s -> {args.out}")
    except UserError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
