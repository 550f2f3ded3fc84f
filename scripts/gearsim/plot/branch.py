"""The figure of a continuation (``DIR/branch.png``): every section point of the branches'
orbits against the parameter, stable parts solid and unstable parts dashed, a colour per
period, the located bifurcations marked; optionally over a sweep's Poincaré samples."""

from __future__ import annotations

import os
import pathlib
from collections import defaultdict

from .. import atomic
from ..store.orbit_files import read_rows
from .labels import axis_label

__all__ = ["plot_branch", "PERIOD_COLOURS", "MARKERS"]

PERIOD_COLOURS = {1: "tab:blue", 2: "tab:orange", 4: "tab:green", 8: "tab:red",
                  16: "tab:purple", 32: "tab:brown"}
MARKERS = {"PD": ("v", "tab:red"), "fold": ("s", "black"), "BP": ("D", "tab:purple"),
           "NS": ("*", "tab:olive"), "grazing": ("o", "tab:cyan")}


def plot_branch(branch_csv: str | os.PathLike, bifurcations_csv: str | os.PathLike,
                png: str | os.PathLike, *, param: str = "parameter", observe: str = "y",
                sweep: str | os.PathLike | None = None, title: str | None = None) -> None:
    """Draw ``branch.csv`` and ``bifurcations.csv`` (or their ``.part`` files) to ``png``
    (atomically); ``sweep``: a sweep's folder whose ``sweep.csv`` samples go underneath."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    rows = read_rows(branch_csv)
    events = read_rows(bifurcations_csv)
    fig, ax = plt.subplots(figsize=(9, 5.5))
    if sweep is not None:
        samples = read_rows(pathlib.Path(sweep) / "sweep.csv")
        ax.plot([float(r["value"]) for r in samples], [float(r["y"]) for r in samples], ".",
                ms=3, color="0.6", alpha=0.6, zorder=1)
    lines: dict[tuple[int, int], list[tuple[float, float, bool, int]]] = defaultdict(list)
    for r in rows:
        lines[int(r["branch"]), int(r["sample"])].append(
            (float(r["value"]), float(r["y"]), r["stable"] == "1", int(r["period"])))
    periods = set()
    for pts in lines.values():
        if not pts:
            continue
        period = pts[0][3]
        periods.add(period)
        colour = PERIOD_COLOURS.get(period, "tab:gray")
        # Runs of equal stability, each joined to the next run's first point.
        start = 0
        for i in range(1, len(pts) + 1):
            if i == len(pts) or pts[i][2] != pts[start][2]:
                seg = pts[start:min(i + 1, len(pts))]
                ax.plot([p[0] for p in seg], [p[1] for p in seg], color=colour, lw=1.4,
                        ls="-" if pts[start][2] else "--", zorder=2)
                start = i
    for e in events:
        marker, colour = MARKERS.get(e["type"], ("x", "black"))
        ax.plot(float(e["value"]), float(e["y"]), marker=marker, color=colour, ms=7,
                mfc="none" if e["type"] == "grazing" else colour, ls="none", zorder=3)
    handles = [Line2D([], [], color=PERIOD_COLOURS.get(k, "tab:gray"), label=f"Period-{k}")
               for k in sorted(periods)]
    handles += [Line2D([], [], color="black", ls="-", label="stable"),
                Line2D([], [], color="black", ls="--", label="unstable")]
    for kind in sorted({e["type"] for e in events}):
        marker, colour = MARKERS.get(kind, ("x", "black"))
        handles.append(Line2D([], [], marker=marker, color=colour, ls="none", label=kind,
                              mfc="none" if kind == "grazing" else colour))
    if sweep is not None:
        handles.append(Line2D([], [], marker=".", color="0.55", ls="none",
                              label="sweep samples"))
    ax.legend(handles=handles, fontsize=8, loc="best")
    ax.set_xlabel(axis_label(param))
    ax.set_ylabel(axis_label(observe) + " on the section")
    if title:
        ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    atomic.save_figure(fig, png, format="png", dpi=130)
    plt.close(fig)
