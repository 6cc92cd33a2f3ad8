"""Saving figures: one place for the layout, the folder and the resolution."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless: no display on clusters and CI
import matplotlib.pyplot as plt  # noqa: E402

from vsigd.utils.files import atomic_path  # noqa: E402

DPI = 110  # sharp enough to read a 3 x 3 cm panel, small enough for wandb and git-free reports


def save_figure(fig, path, rect=(0, 0, 1, 1)) -> Path:
    """Lay out ``fig`` within ``rect``, write it to ``path`` atomically (folders made), close
    it. The format follows the suffix (PNG without one)."""
    path = Path(path)
    fig.tight_layout(rect=rect)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=DPI, format=path.suffix[1:] or "png")
    plt.close(fig)
    return path
