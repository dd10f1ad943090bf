"""The project's paths: its root (configs, assets) and the data shared beside a checkout."""

from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]
# the data shared beside a checkout (real pushes, the Push-Net authors' weights): never in
# the repository; PUSHAFF_SHARED_DATA names another place
SHARED_DATA = Path(os.environ.get("PUSHAFF_SHARED_DATA", PROJECT_ROOT.parent / "shared" / "data"))


def resolve_path(path: str | Path, root: Path | None = None) -> Path:
    """Absolute, or relative to the project root (never the cwd, which Hydra changes)."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else (root or PROJECT_ROOT) / p
