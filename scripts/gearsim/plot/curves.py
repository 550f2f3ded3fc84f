"""The figure of two-parameter bifurcation curves (``DIR/curves.png``), optionally over a
parameter plane's cell map."""

from __future__ import annotations

import os
from collections import defaultdict

from .. import atomic
from ..store.orbit_files import read_rows
from .labels import axis_label

__all__ = ["plot_curves", "CURVE_STYLES"]

#: Line style per curve type.
CURVE_STYLES = {"PD": ("tab:red", "-"), "fold": ("black", "--")}


def plot_curves(curves_csv: str | os.PathLike, png: str | os.PathLike, *, x_name: str,
                y_name: str, plane: str | os.PathLike | None = None,
                title: str | None = None) -> None:
    """Draw the curves of ``curves.csv`` (x = the first parameter, y = the second) to ``png``
    (atomically); ``plane``: a plane's folder (``plane.nc``) drawn underneath, its axes the
    same two parameters in either order."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    rows = read_rows(curves_csv)
    fig, ax = plt.subplots(figsize=(8, 6))
    swap = False
    if plane is not None:
        from ..compute.grid import Axis
        from ..store.plane_files import load_plane
        from .plane import draw_plane

        ds = load_plane(plane)
        xa, ya = Axis.parse(ds.attrs["x_axis"]), Axis.parse(ds.attrs["y_axis"])
        swap = (xa.name, ya.name) == (y_name, x_name)
        draw_plane(ax, ds, legend=True, subtitle=False)
    lines = defaultdict(list)
    for r in rows:
        lines[int(r["curve"])].append((float(r["x"]), float(r["y"]), r["type"], r["period"]))
    seen = set()
    for pts in lines.values():
        kind, period = pts[0][2], pts[0][3]
        colour, ls = CURVE_STYLES.get(kind, ("tab:blue", "-"))
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        if swap:
            xs, ys = ys, xs
        ax.plot(xs, ys, color=colour, ls=ls, lw=2, marker=".", ms=4, zorder=5)
        seen.add((kind, colour, ls))
    if plane is None:
        ax.set_xlabel(axis_label(y_name if swap else x_name))
        ax.set_ylabel(axis_label(x_name if swap else y_name))
        ax.grid(alpha=0.3)
        handles = [Line2D([], [], color=c, ls=ls, lw=2, label=k) for k, c, ls in sorted(seen)]
        if handles:
            ax.legend(handles=handles, fontsize=8)
    else:
        handles = [Line2D([], [], color=c, ls=ls, lw=2, label=f"{k} curve")
                   for k, c, ls in sorted(seen)]
        if handles:
            cells = ax.get_legend()  # the plane's legend of cell counts stays
            ax.legend(handles=handles, fontsize=8, loc="lower left")
            if cells is not None:
                ax.add_artist(cells)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    atomic.save_figure(fig, png, format="png", dpi=130, bbox_inches="tight")
    plt.close(fig)
