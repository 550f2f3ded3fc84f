"""The figure of a parameter plane: the categorical cell map (``plane.png``) and
:func:`draw_plane` for multi-panel figures."""

from __future__ import annotations

import json
import os
import pathlib

import numpy as np

from .. import atomic
from ..compute.classify import LLE_TOL
from ..compute.grid import CATEGORIES, CATEGORY_CODE, CATEGORY_NAMES, CLASS_CODE, Axis
from ..store.plane_files import load_plane
from .labels import axis_label

__all__ = ["draw_plane", "plot_plane"]


def draw_plane(ax, ds, *, title: str | None = None, legend: bool = True,
               subtitle: bool = True, fontsize: float = 9) -> None:
    """Draw the categorical cell map of ``ds`` (a plane Dataset, or the folder of one) into the
    matplotlib axes ``ax``: one coloured rectangle per cell (fixed colours per category,
    :data:`CATEGORIES`), a legend of the categories present with their cell counts, and small
    white dots on periodic cells with λ₁ above the classifier's zero band
    (:data:`gearsim.compute.classify.LLE_TOL`: periodic on the symmetric subspace, unstable across
    it; modelDescription/documentation/model.md, the largest Lyapunov exponent) while cells are large enough to carry them. For multi-panel
    figures (``paper``) call it per panel with ``legend``/``subtitle`` as wanted."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if isinstance(ds, (str, os.PathLike)):
        ds = load_plane(ds)
    xa, ya = Axis.parse(ds.attrs["x_axis"]), Axis.parse(ds.attrs["y_axis"])
    cat = ds["category"].values.astype(int)
    colours = [c for _, c in CATEGORIES]
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(len(colours) + 1) - 0.5, len(colours))

    ax.pcolormesh(xa.edges, ya.edges, cat, cmap=cmap, norm=norm, shading="flat",
                  rasterized=True)
    # Thin cell borders only while cells are large enough to see them.
    if xa.n * ya.n <= 60 * 60:
        ax.pcolormesh(xa.edges, ya.edges, np.ma.masked_all(cat.shape), edgecolors="white",
                      linewidth=0.3, facecolor="none", shading="flat")
    codes = ds["class"].values
    lle = ds["lle"].values
    # λ₁ > 0 within the finite-time scatter of a zero exponent is not instability: mark only
    # what the classifier itself calls unstable (its detail says so for λ₁ > LLE_TOL).
    unstable = (codes == CLASS_CODE["P"]) & (lle > LLE_TOL)
    mark = bool(unstable.any()) and max(xa.n, ya.n) <= 80
    if mark:
        yy, xx = np.nonzero(unstable)
        ms = max(1.0, min(2.5, 90.0 / max(xa.n, ya.n)))
        ax.plot(ds["x"].values[xx], ds["y"].values[yy], "o", color="white", ms=ms, mew=0,
                ls="none", alpha=0.9)
    flagged = _stability_marks(ax, ds, xa, ya)
    ax.set_xlim(min(xa.start, xa.stop), max(xa.start, xa.stop))
    ax.set_ylim(min(ya.start, ya.stop), max(ya.start, ya.stop))
    if xa.start > xa.stop:
        ax.invert_xaxis()
    if ya.start > ya.stop:
        ax.invert_yaxis()
    ax.set_xlabel(axis_label(xa.name), fontsize=fontsize + 3)
    ax.set_ylabel(axis_label(ya.name), fontsize=fontsize + 3)
    ax.tick_params(direction="in", top=True, right=True)

    if legend:
        counts = np.bincount(cat.ravel(), minlength=len(CATEGORIES))
        labels = list(CATEGORY_NAMES)
        other = CATEGORY_CODE["P other"]
        if counts[other]:
            ks = sorted(set(ds["period"].values[cat == other].ravel().tolist()))
            shown = ", ".join(f"P{k}" for k in ks[:4]) + (", …" if len(ks) > 4 else "")
            labels[other] = f"other ({shown})"
        handles = [Patch(facecolor=colours[i], edgecolor="0.4", linewidth=0.5,
                         label=f"{labels[i]}  ({counts[i]})")
                   for i in range(len(CATEGORIES)) if counts[i]]
        if mark:
            handles.append(Line2D([], [], ls="none", marker="o", color="white", mec="0.3",
                                  mew=0.5, ms=3.5,
                                  label=f"P with λ₁ > {LLE_TOL:g}  ({int(unstable.sum())})"))
        handles.extend(flagged)
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
                  fontsize=fontsize, title=f"{xa.n} × {ya.n} cells", title_fontsize=fontsize,
                  handlelength=1.2, handleheight=1.2)
    text = title or ""
    if subtitle:
        settings = json.loads(ds.attrs.get("settings", "{}"))
        fixed = ", ".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"
                          for k, v in settings.items())
        sub = (f"{ds.attrs['model']}: {ds.attrs['transient_periods']} transient + "
               f"{ds.attrs['record_periods']} recorded periods, init {ds.attrs['init']}"
               + (f" (blocks {ds.attrs['block_shape']})" if ds.attrs["init"] == "continuation"
                  else "")
               + (f"\n{fixed}" if fixed else ""))
        text = f"{text}\n{sub}" if text else sub
    if text:
        ax.set_title(text, fontsize=fontsize)


#: Hatching of the cells ``--stability`` flags: (stability name, hatch, edge colour, label).
STABILITY_HATCHES = (("unstable", "////", "black", "P, unstable orbit (|μ| > 1 + {tol:g})"),
                     ("newton_failed", "xxxx", "tab:red", "P, Newton failed"),
                     ("no_state", "xxxx", "tab:red", "P, no end state"))


def _stability_marks(ax, ds, xa: Axis, ya: Axis) -> list:
    """Hatch the periodic cells whose orbit ``--stability`` found unstable (and those
    where Newton failed) and return their legend handles (none without ``stability``)."""
    if "stability" not in ds:
        return []
    from matplotlib.patches import Patch, Rectangle

    from ..compute.stability import STABILITY_CODE

    stab = ds["stability"].values.astype(int)
    tol = float(ds.attrs.get("stability_tol", 1e-3))
    handles = []
    for name, hatch, colour, label in STABILITY_HATCHES:
        yy, xx = np.nonzero(stab == STABILITY_CODE[name])
        if not len(yy):
            continue
        for iy, ix in zip(yy, xx):
            x0, x1 = sorted((xa.edges[ix], xa.edges[ix + 1]))
            y0, y1 = sorted((ya.edges[iy], ya.edges[iy + 1]))
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, hatch=hatch,
                                   edgecolor=colour, linewidth=0.0, zorder=3))
        handles.append(Patch(facecolor="white", edgecolor=colour, hatch=hatch, linewidth=0.5,
                             label=f"{label.format(tol=tol)}  ({len(yy)})"))
    return handles


def _overlay(ax, ds, overlay) -> None:
    """The bifurcation curves of a ``curves.csv`` (:func:`gearsim.plot.curves.draw_curves`)
    over the cell map, swapped when the curves run the other way round."""
    from ..plot.curves import draw_curves, overlay_axes

    swap = overlay_axes(overlay, ds.attrs["x_name"], ds.attrs["y_name"])
    draw_curves(ax, overlay, swap=swap, legend_loc="lower left")


def plot_plane(ds, path: str | os.PathLike, *, title: str | None = None,
               overlay: str | os.PathLike | None = None) -> None:
    """Write ``path`` (PNG): the cell map of ``ds`` (a plane Dataset or its folder), with
    the curves of the ``curves.csv`` file ``overlay`` drawn over it if given.

    Drawn on a bare ``matplotlib.figure.Figure`` (its own Agg canvas), without pyplot: the
    figure is the same, and a command that only writes it does not import pyplot's GUI
    machinery."""
    from matplotlib.figure import Figure

    path = pathlib.Path(path)
    fig = Figure(figsize=(7.8, 5.6), dpi=130)
    ax = fig.subplots()
    if isinstance(ds, (str, os.PathLike)):
        ds = load_plane(ds)
    draw_plane(ax, ds, title=title)
    if overlay is not None:
        _overlay(ax, ds, overlay)
    fig.tight_layout()
    atomic.save_figure(fig, path)
