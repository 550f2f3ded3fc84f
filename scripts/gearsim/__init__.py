"""gearsim: the CombiningGear analysis harness (bifurcation sweeps, Lyapunov exponents,
parameter planes, paper figures, drivetrain co-simulation) driving gear FMUs through fmpy.

From Python (a notebook, a script)::

    import gearsim
    ds = gearsim.sweep("CombiningGear", "omega", [0.90, 0.95, 1.00], settings={"En": 0.6})
    grid = gearsim.plane("CombiningGear", "En:0.3:1.6:4", "b:0:0.12:3", workers=0)
    bas = gearsim.basins("SpurGearPair", "x:0:1.5:6", "x_rate:-1.2:0.3:6",
                         settings={"Fa": 0.05, "omega": 0.76}, workers=0)

All return xarray Datasets (:func:`sweep`, :func:`plane`, :func:`basins`). The command line
is ``gear`` (``./scripts/gear``, :mod:`gearsim.cli`).

Layout, imports pointing one way (each layer imports only those before it):

- base: :mod:`gearsim.paths`, :mod:`gearsim.settings`, :mod:`gearsim.atomic`,
  :mod:`gearsim.fmilog`, :mod:`gearsim.fmu` (one FMU instance in mesh periods);
- :mod:`gearsim.compute`: grid, cells and blocks (all a dask worker imports), sweeps,
  classification, attractors of basin maps, xarray assembly;
- :mod:`gearsim.store`: block store, NetCDF, CSV, the index page;
- :mod:`gearsim.distribute`: blocks on a dask cluster;
- :mod:`gearsim.coupling`: the co-simulation master, the SSP drivetrain, run-ups;
- :mod:`gearsim.plot`: figures;
- :mod:`gearsim.studies`: whole runs into a results folder (plane, sweep, basins);
- :mod:`gearsim.presets`: the paper's figures;
- :mod:`gearsim.cli`: the command line, imported by nothing else.

Importing ``gearsim`` loads nothing heavy; numpy, fmpy, xarray, dask and matplotlib are loaded
by the functions that use them.
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Sequence

__all__ = ["sweep", "plane", "basins", "GearFMU", "FMUError", "resolve_fmu", "load_plane",
           "read_sweep", "orbit_diagram", "lyapunov", "load_basins"]

_LAZY = {
    "GearFMU": "gearsim.fmu", "FMUError": "gearsim.fmu", "resolve_fmu": "gearsim.fmu",
    "load_plane": "gearsim.store.plane_files", "load_basins": "gearsim.store.basins_files",
    "read_sweep": "gearsim.store.sweep_files",
    "orbit_diagram": "gearsim.compute.sweep", "lyapunov": "gearsim.compute.sweep",
}


def __getattr__(name: str):
    if name in _LAZY:
        from importlib import import_module

        return getattr(import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'gearsim' has no attribute {name!r}")


def sweep(fmu: str | os.PathLike, param: str, values: Sequence[float], *,
          transient: int = 500, record: int = 200, settings: Mapping[str, Any] | None = None,
          direction: str = "up", fresh: bool = False, lyapunov: int = 2,
          observe: str | None = "delta13", eps1: float = 1e-2, eps2: float = 1e-4,
          kmax: int = 64, lle_estimate: str = "fit"):
    """``sweep(fmu, param, values; transient, record, settings, ...) -> xarray.Dataset``

    The bifurcation sweep of ``./scripts/gear sweep`` without files: for each value of the
    parameter ``param`` (FMI name), ``transient`` mesh periods, then ``record`` Poincaré
    samples, λ₁ over them (``lyapunov``: 0 none, 1 two trajectories, 2 variational) and the
    class. Continuation (the state carried from value to value) unless ``fresh``;
    ``direction`` ``"up"``, ``"down"`` or ``"both"``. ``settings`` (FMI name → value) are
    checked against the model description first. The Dataset has one ``point`` per value and
    direction (coordinates ``direction``, ``value``) with ``class``, ``period``, ``lle``,
    ``lle_time``, ``samples`` (point × sample × column), ``message``, ``seconds``
    (:func:`gearsim.compute.dataset.sweep_dataset`)."""
    from . import validate
    from .compute.dataset import sweep_dataset
    from .compute.sweep import orbit_diagram
    from .fmu import GearFMU, resolve_fmu
    from .settings import check_settings

    # The validation step of the command line, with the names of this function's arguments.
    path = resolve_fmu(fmu)
    md = validate.read_description(path, "fmu")
    checked = check_settings(md, settings, [param], option="")
    values = validate.check_values(md, path, param, values, checked, lyapunov=lyapunov)
    transient = validate.check_count("transient", transient, low=0, high=validate.INT32_MAX)
    record = validate.check_record(record, "record")
    kmax = validate.check_kmax(kmax, "kmax")
    eps1, eps2 = validate.check_tolerances(eps1, eps2, options=("eps1", "eps2"))
    if direction not in ("up", "down", "both"):
        raise validate.UsageError("direction", direction, "up, down or both")
    with GearFMU(path, instance_name="sweep", lyapunov=lyapunov, observe=observe) as g:
        continuation = not fresh and g.is_tunable(param)
        points = orbit_diagram(g, param, values, n=record, Ttr=transient,
                               u0="continue" if continuation else None, settings=checked,
                               direction=direction, lyapunov=lyapunov, eps1=eps1, eps2=eps2,
                               kmax=kmax, lle_estimate=lle_estimate)
        attrs = {"model": g.model_description.modelName, "fmu": str(g.path),
                 "observe": g.observe, "transient_periods": transient, "record_periods": record,
                 "initial_state": "continuation" if continuation else "fresh",
                 "lyapunov": lyapunov, "settings": checked, "eps1": eps1, "eps2": eps2,
                 "kmax": kmax}
        return sweep_dataset(points, param=param, columns=g.columns, attrs=attrs)


def plane(fmu: str | os.PathLike, x: Any, y: Any, *, transient: int = 1000, record: int = 1000,
          settings: Mapping[str, Any] | None = None, out: str | os.PathLike | None = None,
          progress: bool = False, **options: Any):
    """``plane(fmu, x, y; transient, record, settings, out=None, ...) -> xarray.Dataset``

    The parameter-plane cell map of ``./scripts/gear plane``
    (:func:`gearsim.studies.plane.run_plane`, whose keyword arguments ``options`` takes: init,
    workers, scheduler, lyapunov, lyapunov_cells, block, eps1, eps2, kmax, keep_samples, …).
    ``x`` and ``y`` are ``"NAME:START:STOP:N"`` or ``(NAME, START, STOP, N)``. With ``out``
    the plane's files go there (and ``resume=True`` continues an interrupted one); without,
    it runs in a temporary folder that is removed afterwards (no figure). Returns the Dataset
    (dims ``y``, ``x``; ``class``, ``category``, ``period``, ``lle``, ``samples``, …)."""
    from .studies.plane import run_plane

    if out is not None:
        return run_plane(fmu, x, y, transient=transient, record=record, settings=settings,
                         out=out, progress=progress, **options)
    import tempfile

    options.setdefault("figure", False)
    with tempfile.TemporaryDirectory(prefix="gearsim-plane-") as tmp:
        return run_plane(fmu, x, y, transient=transient, record=record, settings=settings,
                         out=tmp, progress=progress, **options)


def basins(fmu: str | os.PathLike, x: Any, y: Any, *, transient: int = 1000, record: int = 200,
           settings: Mapping[str, Any] | None = None, out: str | os.PathLike | None = None,
           progress: bool = False, **options: Any):
    """``basins(fmu, x, y; transient, record, settings, out=None, ...) -> xarray.Dataset``

    The basin map of ``./scripts/gear basins`` (:func:`gearsim.studies.basins.run_basins`,
    whose keyword arguments ``options`` takes: ties, workers, lyapunov, lyapunov_cells, block,
    match_tol, cloud_tol, keep_samples, …): ``x`` and ``y`` are start values
    ``"NAME:LO:HI:N"`` (or ``"LO:HI:N"`` for the observed variable and its rate). With ``out``
    the files go there (``resume=True`` continues an interrupted map); without, it runs in a
    temporary folder that is removed afterwards (no figure). Returns the Dataset (dims ``y``,
    ``x``, ``attractor``; ``basin``, ``attractor_class``, ``attractor_period``,
    ``attractor_lle``, …)."""
    from .studies.basins import run_basins

    if out is not None:
        return run_basins(fmu, x, y, transient=transient, record=record, settings=settings,
                          out=out, progress=progress, **options)
    import tempfile

    options.setdefault("figure", False)
    with tempfile.TemporaryDirectory(prefix="gearsim-basins-") as tmp:
        return run_basins(fmu, x, y, transient=transient, record=record, settings=settings,
                          out=tmp, progress=progress, **options)
