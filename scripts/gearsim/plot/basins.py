"""The figure of a basin map (``basins.png``): one colour per attractor over the grid of start
values, a legend naming each attractor's class, period, λ₁ and basin size; unconverged cells
light grey, failed ones red."""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from .. import atomic
from ..compute.attractors import FAILED, UNCONVERGED, legend_label
from ..compute.grid import Axis
from ..store.basins_files import load_basins
from .labels import axis_label

__all__ = ["draw_basins", "plot_basins"]

#: Colours of the attractors A1, A2, … (then repeated), and of the unassigned cells.
PALETTE = ("#1f5fbf", "#ff7f0e", "#2ca02c", "#9467bd", "#17becf", "#8c564b", "#e377c2",
           "#bcbd22", "#1a1a1a", "#a6bddb", "#00666b", "#f2c12e")
UNASSIGNED = {UNCONVERGED: ("unconverged", "#d9d9d9"), FAILED: ("failed", "#e31a1c")}


def draw_basins(ax, ds, *, title: str | None = None, fontsize: float = 9) -> None:
    """Draw the basin map ``ds`` (a basins Dataset or its folder) into the axes ``ax``."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    if isinstance(ds, (str, os.PathLike)):
        ds = load_basins(ds)
    xa, ya = Axis.parse(ds.attrs["x_axis"]), Axis.parse(ds.attrs["y_axis"])
    labels = ds["basin"].values.astype(int)
    n = int(ds.sizes["attractor"])
    colours = [UNASSIGNED[FAILED][1], UNASSIGNED[UNCONVERGED][1]] + \
        [PALETTE[i % len(PALETTE)] for i in range(n)]
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(FAILED, n + 1) - 0.5, len(colours))
    ax.pcolormesh(xa.edges, ya.edges, labels, cmap=cmap, norm=norm, shading="flat",
                  rasterized=True)
    if xa.n * ya.n <= 60 * 60:
        ax.pcolormesh(xa.edges, ya.edges, np.ma.masked_all(labels.shape), edgecolors="white",
                      linewidth=0.3, facecolor="none", shading="flat")
    ax.set_xlim(min(xa.start, xa.stop), max(xa.start, xa.stop))
    ax.set_ylim(min(ya.start, ya.stop), max(ya.start, ya.stop))
    ax.set_xlabel(axis_label(xa.name) + " (start)", fontsize=fontsize + 3)
    ax.set_ylabel(axis_label(ya.name) + " (start)", fontsize=fontsize + 3)
    ax.tick_params(direction="in", top=True, right=True)

    from ..compute.attractors import Attractor

    handles = []
    for i in range(n):
        att = Attractor(cls=str(ds["attractor_class"].values[i]),
                        period=int(ds["attractor_period"].values[i]),
                        lle=float(ds["attractor_lle"].values[i]),
                        cells=int(ds["attractor_cells"].values[i]), first=(0, 0),
                        points=np.zeros((0, 1)), low=np.zeros(1), high=np.zeros(1))
        handles.append(Patch(facecolor=colours[i + 2], edgecolor="0.4", linewidth=0.5,
                             label=f"{legend_label(i, att)}  ({att.cells})"))
    for code, (name, colour) in UNASSIGNED.items():
        count = int(np.sum(labels == code))
        if count:
            handles.append(Patch(facecolor=colour, edgecolor="0.4", linewidth=0.5,
                                 label=f"{name}  ({count})"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
              fontsize=fontsize, title=f"{xa.n} × {ya.n} cells", title_fontsize=fontsize,
              handlelength=1.2, handleheight=1.2)
    settings = json.loads(ds.attrs.get("settings", "{}"))
    fixed = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                      for k, v in settings.items())
    ties = json.loads(ds.attrs.get("ties", "[]"))
    tied = ", ".join(f"{a} = {b}" for a, b in ties)
    sub = (f"{ds.attrs['model']} basins: {ds.attrs['transient_periods']} transient + "
           f"{ds.attrs['record_periods']} recorded periods per start"
           + (f"\n{fixed}" if fixed else "") + (f"; start {tied}" if tied else ""))
    ax.set_title(f"{title}\n{sub}" if title else sub, fontsize=fontsize)


def plot_basins(ds, path: str | os.PathLike, *, title: str | None = None) -> None:
    """Write ``path`` (PNG): the basin map of ``ds`` (a basins Dataset or its folder), drawn
    on a bare matplotlib Figure (no pyplot)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.2, 5.6), dpi=130)
    ax = fig.subplots()
    draw_basins(ax, ds, title=title)
    fig.tight_layout()
    atomic.save_figure(fig, pathlib.Path(path))
