"""PNG plots drawn like the seed paper's figures (matplotlib, no screen needed)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .io.atomic import atomic_path  # noqa: E402


def curve(x, y, xlabel, ylabel, title, path, band=None, band_label="experiment"):
    """A curve with optional horizontal lines at the experimental band (lo, hi)."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    ax.plot(x, y, color="tab:blue", lw=1.6, label="nldem")
    if band is not None:
        for k, v in enumerate(band):
            ax.axhline(v, color="tab:red", ls="--", lw=1.0, label=band_label if k == 0 else None)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
