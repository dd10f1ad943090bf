"""Writing matplotlib figures (the stages' reports and inspection grids)."""

from __future__ import annotations

from pathlib import Path


def save_figure(fig, out, dpi: int = 100) -> Path:
    """Save `fig` to `out` (parents created), close it and return the path."""
    import matplotlib.pyplot as plt

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return out
