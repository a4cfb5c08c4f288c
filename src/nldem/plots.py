"""PNG plots drawn like the seed paper's figures (matplotlib, no screen needed)."""
from __future__ import annotations

import matplotlib
import numpy as np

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


def damage_slice(x, r, damage, path, normal_axis=1, title="damage in the mid-plane", slab=None):
    """Particles within a slab about the mid-plane normal to ``normal_axis``, drawn as discs
    coloured by damage (broken fraction of their bonds), like the seed's Figure 12, saved as a
    PNG at ``path`` (atomically).

    x [m] ``[n, 3]``, r [m] ``[n]``, damage [-] ``[n]``; ``slab`` [m]: half-thickness of the
    slab (default: the mean radius). The colour bar spans the height of the plot."""
    fig = damage_figure(x, r, damage, normal_axis=normal_axis, title=title, slab=slab)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)


def damage_figure(x, r, damage, normal_axis=1, title="damage in the mid-plane", slab=None):
    """The figure of :func:`damage_slice` (axes: the plot, then its colour bar), not saved."""
    import numpy as np
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle
    from mpl_toolkits.axes_grid1 import make_axes_locatable

    c = 0.5 * (x[:, normal_axis].min() + x[:, normal_axis].max())
    slab = float(np.mean(r)) if slab is None else slab
    sel = np.abs(x[:, normal_axis] - c) < slab
    axes = [k for k in range(3) if k != normal_axis]
    fig, ax = plt.subplots(figsize=(5.0, 6.4), dpi=120)
    patches = [Circle((x[k, axes[0]], x[k, axes[1]]), r[k]) for k in np.flatnonzero(sel)]
    coll = PatchCollection(patches, cmap="inferno_r", edgecolor="none")
    coll.set_array(np.asarray(damage)[sel])
    coll.set_clim(0.0, max(0.5, float(np.max(damage)) if len(damage) else 1.0))
    ax.add_collection(coll)
    ax.set_aspect("equal")
    ax.autoscale_view()
    names = "xyz"
    ax.set_xlabel(f"{names[axes[0]]} [m]")
    ax.set_ylabel(f"{names[axes[1]]} [m]")
    ax.set_title(title)
    # the colour bar in an axes cut from the plot's own (equal-aspect) box: exactly its height
    cax = make_axes_locatable(ax).append_axes("right", size="5%", pad=0.1)
    fig.colorbar(coll, cax=cax, label="broken fraction of bonds")
    fig.tight_layout()
    return fig


def energy_budget(history, path):
    """The energy budget against time (nldem.energy), stacked: the stores (kinetic, bonds,
    contacts) and the dissipations (viscous, local damping, friction, broken bonds) under the
    external work drawn as a line; saved as a PNG at ``path`` (atomically). ``history``:
    ``{column: array}`` with the ENERGY_COLUMNS of :mod:`nldem.scenarios.base`."""
    t = np.asarray(history["time"]) * 1e3
    parts = [("energy_kinetic", "kinetic"), ("energy_bonds", "intact bonds"),
             ("energy_contacts", "contacts"), ("energy_viscous", "viscous damping"),
             ("energy_local_damping", "local damping"), ("energy_friction", "friction"),
             ("energy_broken", "broken bonds")]
    parts = [(k, lab) for k, lab in parts if k in history and np.any(np.asarray(history[k]) != 0)]
    fig, ax = plt.subplots(figsize=(6.4, 4.4), dpi=120)
    if parts:
        ax.stackplot(t, *[np.asarray(history[k]) for k, _ in parts],
                     labels=[lab for _, lab in parts], alpha=0.8)
    if "energy_external" in history:
        ax.plot(t, history["energy_external"], color="k", lw=1.4, label="external work")
    err = np.asarray(history.get("energy_balance_error", [np.nan]))
    ax.set_title(f"energy budget (largest balance error {np.nanmax(err) if err.size else 0:.1e})")
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("energy [J]")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png")
    plt.close(fig)
