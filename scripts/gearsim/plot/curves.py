"""The figure of two-parameter bifurcation curves (``DIR/curves.png``), optionally over a
parameter plane's cell map."""

from __future__ import annotations

import os
from collections import defaultdict

from .. import atomic
from ..store.orbit_files import read_rows
from .labels import axis_label

__all__ = ["plot_curves", "CURVE_STYLES", "check_overlay", "overlay_axes", "draw_curves"]

#: Line style per curve type.
CURVE_STYLES = {"PD": ("tab:red", "-"), "fold": ("black", "--")}
#: The columns a curves file needs to be drawn.
_NEEDED = ("type", "x", "y", "curve")


def check_overlay(path: str | os.PathLike, x_name: str, y_name: str) -> bool:
    """Check that ``path`` is a ``curves.csv`` (of ``gear curves``) that can be drawn over
    a plane with axes ``x_name`` × ``y_name``: readable, its header with ``type,x,y,curve``,
    at least one row, every x, y a finite number and every curve a whole number; the
    parameters named in the ``meta.json`` beside it (if there is one) those of the plane in
    either order. Returns True if the curves run the other way round (x on the plane's y).
    Raises ValueError naming ``--overlay`` and what is wrong."""
    import csv
    import math
    import pathlib

    p = pathlib.Path(path)
    head = f"--overlay {path}"
    if not p.is_file():
        raise ValueError(f"{head}: no such file (a curves.csv of ./scripts/gear curves)")
    try:
        with open(p, newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            fields = reader.fieldnames or []
            rows = list(reader)
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise ValueError(f"{head}: not a readable CSV file ({e})") from None
    missing = [c for c in _NEEDED if c not in fields]
    if missing:
        raise ValueError(f"{head}: not a curves.csv (no column {', '.join(missing)}; "
                         f"expected {','.join(_NEEDED)},… as ./scripts/gear curves writes)")
    if not rows:
        raise ValueError(f"{head}: holds no curve points")
    for i, r in enumerate(rows, 2):
        try:
            ok = all(math.isfinite(float(r[c])) for c in ("x", "y"))
            int(r["curve"])
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"{head}: line {i}: x, y must be finite numbers and curve a whole "
                             f"number (got x={r.get('x')!r}, y={r.get('y')!r}, "
                             f"curve={r.get('curve')!r})")
    return overlay_axes(p, x_name, y_name)


def overlay_axes(path: str | os.PathLike, x_name: str, y_name: str) -> bool:
    """True if the curves of ``path`` run in ``y_name`` × ``x_name`` (to be swapped),
    False if in ``x_name`` × ``y_name`` or unknown (no ``meta.json`` beside it); ValueError
    if its ``meta.json`` names other parameters."""
    import json
    import pathlib

    meta = pathlib.Path(path).parent / "meta.json"
    try:
        m = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    if not isinstance(m, dict) or m.get("command") != "curves":
        return False
    cx, cy = m.get("x"), m.get("y")
    if (cx, cy) == (x_name, y_name):
        return False
    if (cx, cy) == (y_name, x_name):
        return True
    raise ValueError(f"--overlay {path}: its curves are in {cx} × {cy} ({meta}); the plane "
                     f"is {x_name} × {y_name}")


def draw_curves(ax, curves_csv: str | os.PathLike, *, swap: bool = False,
                legend_loc: str | None = "lower left") -> list:
    """Draw the curves of ``curves_csv`` into ``ax`` (x, y swapped if ``swap``); with
    ``legend_loc`` a legend of the curve types there, beside any legend ``ax`` has. Returns
    the legend handles."""
    from matplotlib.lines import Line2D

    lines = defaultdict(list)
    for r in read_rows(curves_csv):
        lines[int(r["curve"])].append((float(r["x"]), float(r["y"]), r["type"],
                                       r.get("period", "")))
    seen = set()
    for pts in lines.values():
        kind = pts[0][2]
        colour, ls = CURVE_STYLES.get(kind, ("tab:blue", "-"))
        xs, ys = [p[0] for p in pts], [p[1] for p in pts]
        if swap:
            xs, ys = ys, xs
        ax.plot(xs, ys, color=colour, ls=ls, lw=2, marker=".", ms=4, zorder=5)
        seen.add((kind, colour, ls))
    handles = [Line2D([], [], color=c, ls=ls, lw=2, label=f"{k} curve")
               for k, c, ls in sorted(seen)]
    if handles and legend_loc is not None:
        cells = ax.get_legend()  # the plane's legend of cell counts stays
        ax.legend(handles=handles, fontsize=8, loc=legend_loc)
        if cells is not None:
            ax.add_artist(cells)
    return handles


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
