"""The files of ``gear orbit`` and ``gear continue``.

``gear orbit`` writes ``DIR/orbit.json`` (whole or not at all, :func:`orbit_record`):
``period``, ``fixed_point`` (the section point by state name), ``multipliers`` (``[re, im]``
by decreasing modulus), ``stable``, ``residual`` (max |Pᵏ(x) − x|), ``iterations``,
``leading_multiplier`` and ``leading_eigenvector`` (by state name, ``[re, im]``),
``leading_exponent`` (ln |μ₁| per unit τ, comparable with λ₁),
``min_distance`` (min over the orbit of |Δ| − b, every mesh), ``drive_margin`` (min Δ − b) and
``back_margin`` (min Δ + b) per mesh, ``section`` (y, y_rate at each of the k section points),
and the settings and timings.

``gear continue`` writes, row by row while it runs (in ``NAME.part``, renamed at the end):

- ``DIR/branch.csv``  ``value,period,stable,y,y_rate,max_multiplier,min_distance,branch,point,
  sample``: one row per branch point and section point of its orbit (k rows for a
  Period-k orbit; ``sample`` 0 … k−1), y and y_rate the observed state and its rate there;
- ``DIR/bifurcations.csv``  ``type,value,period,multiplier_re,multiplier_im,branch,y,y_rate,
  detail``: the located events (:data:`gearsim.orbits.bifurcations.EVENT_TYPES`);
- ``DIR/meta.json``  every setting, each branch's reason to stop, counts and timings.
"""

from __future__ import annotations

import csv
import math
import pathlib
from typing import Any

import numpy as np

from .. import atomic

__all__ = ["BRANCH_COLUMNS", "BIFURCATION_COLUMNS", "BRANCH_FILES", "orbit_record",
           "BranchWriter", "read_rows"]

BRANCH_COLUMNS = ("value", "period", "stable", "y", "y_rate", "max_multiplier",
                  "min_distance", "branch", "point", "sample")
BIFURCATION_COLUMNS = ("type", "value", "period", "multiplier_re", "multiplier_im", "branch",
                       "y", "y_rate", "detail")
BRANCH_FILES = ("branch.csv", "bifurcations.csv")


def _f(x: float) -> str:
    return "nan" if x is None or math.isnan(float(x)) else repr(float(x))


def _pair(z: complex) -> list[float]:
    return [float(complex(z).real), float(complex(z).imag)]


def orbit_record(orbit, path, layout) -> dict[str, Any]:
    """The orbit's part of ``orbit.json``: an :class:`gearsim.orbits.shooting.Orbit` and its
    :class:`~gearsim.orbits.shooting.OrbitPath` with the model's
    :class:`~gearsim.orbits.shooting.StateLayout`."""
    mus = orbit.multipliers
    vec = orbit.leading_vector
    return {
        "period": orbit.period,
        "fixed_point": {lab: float(v) for lab, v in zip(layout.labels, orbit.x)},
        "state_variables": list(layout.names),
        "multipliers": [_pair(m) for m in mus],
        "stable": orbit.stable,
        "max_multiplier": float(np.max(np.abs(mus))),
        "residual": orbit.residual,
        "iterations": orbit.iterations,
        "leading_multiplier": _pair(mus[0]),
        "leading_eigenvector": {lab: _pair(v) for lab, v in zip(layout.labels, vec)},
        "min_distance": path.min_distance,
        "backlash": path.backlash,
        "drive_margin": {c: float(v) for c, v in zip(layout.contacts, path.drive_margin)},
        "back_margin": {c: float(v) for c, v in zip(layout.contacts, path.back_margin)},
        "section": [{"y": float(a), "y_rate": float(b)} for a, b in path.section],
        "observe": list(layout.observe),
        "parameters": {k: float(v) for k, v in orbit.params.items()},
    }


class BranchWriter:
    """Appends branch points and events to ``DIR/branch.csv`` and ``DIR/bifurcations.csv``
    (under ``.part`` names, flushed per row); :meth:`commit` renames them."""

    def __init__(self, out: pathlib.Path) -> None:
        out.mkdir(parents=True, exist_ok=True)
        self._branch = atomic.PartFile(out / "branch.csv", newline="")
        self._bif = atomic.PartFile(out / "bifurcations.csv", newline="")
        self._wb = csv.writer(self._branch.file)
        self._we = csv.writer(self._bif.file)
        self._wb.writerow(BRANCH_COLUMNS)
        self._we.writerow(BIFURCATION_COLUMNS)
        self.points = 0
        self.events = 0

    def point(self, branch: int, index: int, pt) -> None:
        """One :class:`gearsim.orbits.continuation.BranchPoint`, k rows."""
        lead = float(np.max(np.abs(pt.multipliers)))
        for j, (y, yr) in enumerate(pt.path.section):
            self._wb.writerow([_f(pt.p), pt.period, int(pt.stable), _f(y), _f(yr), _f(lead),
                               _f(pt.path.min_distance), branch, index, j])
        self._branch.file.flush()
        self.points += 1

    def event(self, ev) -> None:
        """One :class:`gearsim.orbits.continuation.Event`."""
        y, yr = ev.point.path.section[0]
        self._we.writerow([ev.kind, _f(ev.point.p), ev.point.period, _f(ev.multiplier.real),
                           _f(ev.multiplier.imag), ev.branch, _f(y), _f(yr), ev.detail])
        self._bif.file.flush()
        self.events += 1

    @property
    def parts(self) -> tuple[pathlib.Path, pathlib.Path]:
        """The ``.part`` files being written (branch, bifurcations)."""
        return self._branch.part, self._bif.part

    def commit(self) -> None:
        self._branch.commit()
        self._bif.commit()

    def close(self) -> None:
        self._branch.close()
        self._bif.close()


def read_rows(path: str | pathlib.Path) -> list[dict[str, str]]:
    """The rows of a CSV file as dicts (the files above, also their ``.part`` forms)."""
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))
