"""Presets that reproduce the figure types (Figs. 2–8) of the paper the model follows: He Lin,
Sanmin Wang, Earl H. Dowell, Jincheng Dong, *Bifurcation Observation of Combining Spiral Gear
Transmission Based on Parameter Domain Structure Analysis*. ``./scripts/gear paper`` is the
command line (:mod:`gearsim.cli.paper`).

Each figure goes to ``DIR/figN/``: one folder per panel (a complete ``sweep`` or ``plane``
output), the assembled figure ``figN.png`` and ``meta.json`` with every setting, the resolution,
and — where the paper leaves a setting out or where our model needs another one — the value
chosen and why.

Sweep figures (2, 3, 6, 8) are computed with :func:`gearsim.studies.sweep.sweep_to_dir`, the
panels of a figure on a thread per core (:func:`run_sweep_panels`); plane figures (4, 5, 7)
with :func:`gearsim.studies.plane.run_plane` (:func:`run_plane_panel`). A panel with
``derived`` settings (Fig. 7's T₁ axis: T₂ = T₁ and the balanced load T_L = (T₁ + T₂) r₃/r₁
follow T₁) is run one row of cells at a time, each row's blocks on the threads, and assembled
into one plane (:func:`run_derived_rows`). ``resume`` keeps the finished blocks of
interrupted planes.

Units: ω, Eₙ, b, ξ, m_k dimensionless (Eₙ and b in units of b_c = 100 µm; see the model
document ``modelDescription/documentation/model.md``); λ₁ per unit τ. The paper's Fig. 2 quotes
Eₙ = 28…42; the model document reads these as micrometres, i.e. Eₙ = 0.28…0.42 b_c.
"""

from __future__ import annotations

import json
import pathlib
import time
from dataclasses import dataclass, field
from typing import Any

from . import atomic

__all__ = ["SweepPanel", "PlanePanel", "Preset", "PRESETS", "run_preset", "run_plane_panel",
           "run_derived_rows", "run_sweep_panels"]


@dataclass(frozen=True)
class SweepPanel:
    """One bifurcation sweep of a figure: ``param`` over [start, stop] in ``num`` (reduced) or
    ``num_full`` (``--full``) values, ``Ttr``/``n`` transient and recorded periods."""

    name: str
    param: str
    start: float
    stop: float
    num: int
    num_full: int
    settings: dict
    title: str
    direction: str = "both"
    lyapunov: int = 2
    transient: int = 300
    record: int = 100
    transient_full: int = 1000
    record_full: int = 300


@dataclass(frozen=True)
class PlanePanel:
    """One parameter plane of a figure: axes ``(NAME, START, STOP)`` with ``n`` (reduced) or
    ``n_full`` cells per axis."""

    name: str
    x: tuple
    y: tuple
    n: int
    n_full: int
    settings: dict
    title: str
    init: str = "fixed"
    #: Settings derived per row from the y axis: ``{target: {source: coefficient}}``, target =
    #: Σ coefficient · source, the sources being the y axis, ``settings`` or earlier targets
    #: (e.g. a balanced load on a T₁ axis). Such a panel is run one row of cells at a time
    #: (:func:`run_derived_rows`) and the rows assembled into one plane.
    derived: dict = field(default_factory=dict)
    #: Axis labels of the figure when the axis name alone does not say it (e.g. T₁ = T₂).
    xlabel: str | None = None
    ylabel: str | None = None
    lyapunov: int = 2
    # From rest the slow modes take 500–1000+ mesh periods to settle (modelDescription/documentation/model.md): with 300
    # transient periods most cells of a plane are honestly "unconverged".
    transient: int = 1000
    record: int = 200
    transient_full: int = 2000
    record_full: int = 1000


@dataclass(frozen=True)
class Preset:
    """A figure: its panels, the paper's description, and our choices with their reasons."""

    fig: str
    kind: str  # "sweep" | "plane"
    title: str
    paper: str
    panels: tuple
    choices: dict = field(default_factory=dict)  # setting -> reason
    layout: tuple = (1, 1)  # panel grid (rows, cols)
    show_lle: bool = True
    #: One line under the figure's title where the figure departs from the paper's.
    note: str = ""


_FIG2_EN = (0.28, 0.287, 0.29, 0.30, 0.32, 0.42)
#: ω of the plane figures 4 and 7 (and of Fig. 8's ξ sweep): see their choices.
_W = 0.96
#: Fig. 7's ξ range (our model's cascades in ξ lie below the paper's [0.05, 0.41]).
_XI7 = (0.005, 0.05)
#: r₃/r₁ = z₃/z₁ of the FMU's defaults (modelDescription/documentation/model.md): balanced load T_L = (T₁ + T₂) r₃/r₁.
_R31 = 67 / 23

PRESETS: dict[str, Preset] = {
    "2": Preset(
        fig="2", kind="sweep",
        title="Fig. 2: bifurcation diagrams against ω for Eₙ = 0.28 … 0.42",
        paper="ω ∈ [0.9, 1.08]; Eₙ = 28, 28.7, 29, 30, 32, 42 (panels a–f); bifurcations at "
              "ω = 0.917, 0.935, 0.951 and instability above 0.954 at Eₙ = 28; Period-9/11 "
              "windows at Eₙ = 42.",
        panels=tuple(
            SweepPanel(name=f"En_{en:g}", param="omega", start=0.9, stop=1.08, num=91,
                       num_full=361, settings={"En": en}, title=f"$E_n$ = {en:g}")
            for en in _FIG2_EN),
        choices={
            "En": "the paper's Eₙ = 28…42 read as µm, i.e. 0.28…0.42 b_c (modelDescription/documentation/model.md)",
            "direction": "both: forward and backward sweeps with continuation, because our "
                         "model has a hysteresis loop at ω ≈ 0.97–0.99 (a Δ13 ≈ 0.18 branch "
                         "on the way up, ≈ 0.05 on the way down) that one direction hides",
            "lyapunov": "2 (variational), to tell quasi-periodic from chaotic values in "
                        "summary.csv; the paper's Fig. 2 shows no λ₁, so neither does fig2.png",
            "other parameters": "the model's defaults (modelDescription/documentation/model.md) (ξ = 0.01, b = 0.093, m_k = 0.08, "
                                "T₀ = 400 N·m, steps_per_period = 128)",
        },
        layout=(3, 2), show_lle=False,
    ),
    "3": Preset(
        fig="3", kind="sweep",
        title="Fig. 3: bifurcation diagram and λ₁ against ω",
        paper="ω ∈ [1.68, 2.21] with λ₁; jumps at ω = 1.927 (breaking a Period-2 route) and "
              "2.112 (into chaos); λ₁ ∈ [−0.021, 0.038]. Eₙ not given.",
        panels=(
            SweepPanel(name="paper_range", param="omega", start=1.68, stop=2.21, num=107,
                       num_full=531, settings={"En": 1.0},
                       title="paper's range, $E_n$ = 1.0"),
            SweepPanel(name="doubling_range", param="omega", start=0.80, stop=1.02, num=111,
                       num_full=441, settings={"En": 0.6},
                       title="where our model doubles, $E_n$ = 0.6"),
        ),
        choices={
            "En (panel a)": "1.0: the paper omits Eₙ; 1.0 is the model document's reference point "
                            "(ω = 1.9, Eₙ = 1, a Period-1 with λ₁ ≈ −9·10⁻⁴). Our model shows "
                            "no period doubling or chaos anywhere in ω ∈ [1.68, 2.21]: scans "
                            "at Eₙ = 0.3, 0.6, 1, 1.5, 2, 2.5, 3, 5, 8 (ξ = 0.01), at ξ = 0.005 "
                            "and 0.002, m_k = 0.3, b = 0.3, ψ₂ = 1, ξ_b = 0.001 and a light "
                            "load (T₁ = T₂ = 100 N·m) all gave Period-1 there, so no Eₙ "
                            "reproduces the paper's structure in this range",
            "panel b": "the same figure type where our model has the paper's structure: "
                       "ω ∈ [0.80, 1.02] at Eₙ = 0.6 goes Period-1 → chaos (0.83) → Period-2 "
                       "→ Period-4 (0.955) → chaos (0.965–0.975) → Period-2 → Period-1, with "
                       "λ₁ > 0 exactly in the chaotic windows",
            "direction": "both (forward and backward, continuation)",
        },
        layout=(1, 2),
        note="(a, b) the paper's ω range, Period-1 throughout in our model; (c, d) the same "
             "figure type where our model has the paper's doubling and chaos",
    ),
    "6": Preset(
        fig="6", kind="sweep",
        title="Fig. 6: bifurcation diagram and λ₁ against Eₙ at ω = 0.788",
        paper="Eₙ sweep at ω = 0.788 with λ₁: Period-1 → Period-2 → chaos, a jump at "
              "Eₙ = 1.45, λ₁ switching from −0.02 to 0.02. Eₙ range not given (Fig. 5 uses "
              "[1.2, 2.5]).",
        panels=(
            SweepPanel(name="En_sweep", param="En", start=0.3, stop=2.5, num=111,
                       num_full=441, settings={"omega": 0.788},
                       title="ω = 0.788"),
        ),
        choices={
            "En range": "[0.3, 2.5]: the union of Fig. 4's [0.3, 1.6] and Fig. 5's [1.2, 2.5]. "
                        "In our model the structure at ω = 0.788 lies at lower Eₙ than the "
                        "paper's: Period-1 to Eₙ ≈ 0.66; on the way up chaos for Eₙ ≈ "
                        "0.8–1.0 (λ₁ up to ≈ 0.07), then Period-3 to ≈ 1.14; on the way down "
                        "a coexisting Period-3 from ≈ 1.04 to 0.76 (Period-6 near 1.1); "
                        "Period-1 from ≈ 1.22 to 2.5 (reduced run; the edges move by a few "
                        "values with the resolution)",
            "direction": "both (forward and backward, continuation)",
        },
    ),
    "8": Preset(
        fig="8", kind="sweep",
        title="Fig. 8: bifurcation diagram and λ₁ against the damping ratio ξ",
        paper="ξ sweep with λ₁, 300 steady periods per value; decreasing ξ gives Period-2^m → "
              "Period-2^(m+1) … → chaos; λ₁ from −0.1 to 0.08. ω, Eₙ and the ξ range not given "
              "(Fig. 7 uses ξ ∈ [0.05, 0.41]).",
        panels=(
            SweepPanel(name="xi_sweep", param="xi", start=0.005, stop=0.06, num=111,
                       num_full=551, settings={"omega": 0.96, "En": 0.6},
                       title="ω = 0.96, $E_n$ = 0.6", record_full=300),
        ),
        choices={
            "omega, En": "ω = 0.96, Eₙ = 0.6: a point of Fig. 3's second panel where our "
                         "model has a cascade in ξ: decreasing ξ, Period-1 jumps to Period-2 at "
                         "ξ ≈ 0.031 (hysteresis to ≈ 0.033 on the way up), Period-2 doubles to "
                         "Period-4 at ≈ 0.0235 and Period-8 at ≈ 0.0215, chaos for ξ ≈ "
                         "0.0135–0.021 (λ₁ up to ≈ 0.02), Period-8 and Period-4 again below "
                         "ξ ≈ 0.013 (the same ω and Eₙ serve Fig. 7's planes)",
            "xi range": "[0.005, 0.06] instead of Fig. 7's [0.05, 0.41]: in our model every "
                        "(ω, Eₙ) we scanned is Period-1 for ξ ≥ 0.05; the cascade sits at "
                        "ξ ≈ 0.01–0.03",
            "record": "300 recorded periods at --full, as the paper's Fig. 8",
            "direction": "both (forward and backward, continuation); the paper describes the "
                         "decreasing direction",
        },
        note="ξ below the paper's range: in our model ξ ≥ 0.05 is Period-1",
    ),
    # ---- plane figures: run through gearsim.studies.plane.run_plane ---------------------------
    "4": Preset(
        fig="4", kind="plane",
        title="Fig. 4: Eₙ × b and Eₙ × mₖ planes at ω = 0.96",
        paper="Eₙ × b over [0.3, 1.6] × [0, 0.12] and Eₙ × m_k over [0.3, 1.6] × [0.05, 0.4], "
              "150 × 150 cells, 1000 recorded periods, fixed initial state λ₅ = 0; cell groups "
              "Period-1, Period-4 and chaos. ω not given.",
        panels=(
            PlanePanel(name="En_b", x=("En", 0.3, 1.6), y=("b", 0.0, 0.12), n=24, n_full=150,
                       settings={"omega": _W}, title="$E_n$ × b"),
            PlanePanel(name="En_mk", x=("En", 0.3, 1.6), y=("mk", 0.05, 0.4), n=24, n_full=150,
                       settings={"omega": _W}, title="$E_n$ × $m_k$"),
        ),
        choices={
            "omega": "0.96 (the paper omits ω): the ω of Figs. 7 and 8 and a point of Fig. 3's "
                     "panel b, where our model's period-doubling route to chaos runs through "
                     "these planes: at ω = 0.96 both planes have a Period-1 region at large Eₙ, "
                     "a Period-2 band, Period-4/8 cells at its edge and chaos at small Eₙ (in "
                     "Eₙ × b for b ≳ 0.03, in Eₙ × m_k across m_k). Scanned (12 × 10 cells, "
                     "1000 + 128 periods): ω = 0.72–0.82 is mostly chaos with Period-3 and other "
                     "periods scattered through it (no clear regions); 0.86–0.90 mostly Period-1 "
                     "and Period-2 with unconverged cells; 0.94–0.97 the same doubling structure "
                     "as 0.96; at ω = 1.0 (the FMU default) Eₙ × m_k is Period-1 but for a "
                     "Period-2 corner at small Eₙ and m_k",
            "ranges": "the paper's",
            "other parameters": "the model's defaults (modelDescription/documentation/model.md) (ξ = 0.01, T₁ = T₂ = 400 N·m, balanced "
                                "T_L, steps_per_period = 128)",
            "resolution": "reduced: 24 × 24 cells, 1000 transient + 200 recorded periods; "
                          "--full: 150 × 150, 2000 + 1000 (the paper's 1000 recorded periods; "
                          "the longer transient because the slow modes settle in 500–1000+ "
                          "periods, modelDescription/documentation/model.md)",
        },
        layout=(1, 2),
    ),
    "5": Preset(
        fig="5", kind="plane",
        title="Fig. 5: Eₙ × ω plane",
        paper="Eₙ × ω over [1.2, 2.5] × [0.74, 0.825], T₀ = 400, ξ = 0.01, b = 0.093, "
              "m_k = 0.08.",
        panels=(
            PlanePanel(name="En_omega", x=("En", 1.2, 2.5), y=("omega", 0.74, 0.825), n=24,
                       n_full=150, settings={"xi": 0.01, "b": 0.093, "mk": 0.08},
                       title="$E_n$ × ω"),
        ),
        choices={"settings": "all given by the paper (T₀ = 400 N·m is the FMU default)"},
    ),
    "7": Preset(
        fig="7", kind="plane",
        title="Fig. 7: ξ against b, Eₙ, mₖ and T₁ at ω = 0.96 (Eₙ = 0.6)",
        paper="ξ ∈ [0.05, 0.41] against b, Eₙ, m_k and T₁; Period-2, 4, 8, 16, 32 cascades "
              "into chaos at small ξ. ω, Eₙ and the other axes' ranges not given.",
        panels=(
            PlanePanel(name="xi_b", x=("xi",) + _XI7, y=("b", 0.0, 0.2), n=24, n_full=150,
                       settings={"omega": _W, "En": 0.6}, title="ξ × b"),
            PlanePanel(name="xi_En", x=("xi",) + _XI7, y=("En", 0.1, 1.0), n=24, n_full=150,
                       settings={"omega": _W}, title="ξ × $E_n$"),
            PlanePanel(name="xi_mk", x=("xi",) + _XI7, y=("mk", 0.05, 0.4), n=24, n_full=150,
                       settings={"omega": _W, "En": 0.6}, title="ξ × $m_k$"),
            PlanePanel(name="xi_T1", x=("xi",) + _XI7, y=("T1", 200.0, 600.0), n=24,
                       n_full=150, settings={"omega": _W, "En": 0.6},
                       derived={"T2": {"T1": 1.0}, "TL": {"T1": _R31, "T2": _R31}},
                       title="ξ × $T_1$, with $T_2 = T_1$ and $T_L = (T_1 + T_2)\\,r_3/r_1$",
                       ylabel="$T_1 = T_2$ [N·m]"),
        ),
        choices={
            "xi range": "[0.005, 0.05] instead of the paper's [0.05, 0.41]: in our model ξ ≥ 0.05 "
                        "is Period-1 almost everywhere (scans of ξ ∈ [0.05, 0.41] × ω ∈ "
                        "[0.7, 1.1] at Eₙ = 0.6 and 1.2 and × ω ∈ [0.7, 2.2] at Eₙ = 2.5: 356 "
                        "of 360 cells Period-1), while the cascades the paper shows sit at "
                        "ξ ≈ 0.01–0.03 (Fig. 8's sweep); the upper end 0.05 keeps a Period-1 "
                        "margin as the paper's planes have",
            "omega, En": "ω = 0.96 and Eₙ = 0.6 (the paper omits both), as in Fig. 8's ξ sweep: "
                         "there decreasing ξ goes Period-1 → Period-2 (ξ ≈ 0.03) → Period-4 "
                         "(≈ 0.022) → chaos (≈ 0.013–0.020); the ξ × Eₙ panel varies Eₙ instead",
            "b range": "[0, 0.2] (Fig. 4's [0, 0.12] cuts the region of period doubling and chaos, "
                       "which spans b ≈ 0.05–0.18 at small ξ, in half)",
            "En range": "[0.1, 1.0]: at ω = 0.96 the structure lies at Eₙ ≈ 0.3–0.9 (Period-1 "
                        "above and below), which Fig. 4's [0.3, 1.6] would squeeze into its "
                        "lower half",
            "mk range": "[0.05, 0.4], Fig. 4's",
            "T1 axis": "T₁ = T₂ varied together with a balanced load T_L = (T₁ + T₂) r₃/r₁ "
                       "(r₃/r₁ = z₃/z₁ = 67/23), i.e. the paper's T₀ with the combining "
                       "design's equal drive torques; varying T₁ alone against a fixed T_L "
                       "would leave the load unbalanced (and break the T₁ = T₂ symmetry). The "
                       "derived T₂ and T_L are set per row of cells (run_derived_rows; "
                       "metadata 'derived'). Range [200, 600] N·m, centred on the paper's "
                       "T₀ = 400: the chaotic region at small ξ widens with the load, Period-1 "
                       "remains at large ξ",
            "other parameters": "the model's defaults (modelDescription/documentation/model.md) (b = 0.093, m_k = 0.08, ξ_b = 0.01, "
                                "steps_per_period = 128)",
            "resolution": "reduced: 24 × 24 cells per panel, 1000 transient + 200 recorded "
                          "periods; --full: 150 × 150, 2000 + 1000",
        },
        layout=(2, 2),
        note="ξ ∈ [0.005, 0.05], below the paper's [0.05, 0.41], which is Period-1 almost "
             "everywhere in our model",
    ),
}


# ------------------------------------------------------------------------------------------------
# Running
# ------------------------------------------------------------------------------------------------


def run_plane_panel(fmu, panel: PlanePanel, out: pathlib.Path, *, full: bool,
                    attrs: dict, resume: bool = False) -> Any:
    """:func:`gearsim.studies.plane.run_plane` on one panel; a panel with ``derived`` settings
    goes through :func:`run_derived_rows`. Returns the plane's Dataset."""
    from .studies.plane import run_plane

    n = panel.n_full if full else panel.n
    kwargs = dict(transient=panel.transient_full if full else panel.transient,
                  record=panel.record_full if full else panel.record,
                  init=panel.init, lyapunov=panel.lyapunov, attrs=attrs, resume=resume)
    x = (panel.x[0], panel.x[1], panel.x[2], n)
    y = (panel.y[0], panel.y[1], panel.y[2], n)
    if panel.derived:
        return run_derived_rows(fmu, x, y, settings=panel.settings, derived=panel.derived,
                                out=out, title=panel.title, **kwargs)
    return run_plane(fmu, x, y, settings=panel.settings, out=out, title=panel.title, **kwargs)


def derived_values(derived: dict, values: dict) -> dict:
    """The derived settings for ``values`` (the y axis value and the settings): each target =
    Σ coefficient · source, in order (a target may use earlier ones)."""
    vals = dict(values)
    out = {}
    for target, terms in derived.items():
        out[target] = vals[target] = float(sum(c * float(vals[src]) for src, c in terms.items()))
    return out


def derived_text(derived: dict) -> str:
    """``T2 = T1, TL = 2.913·T1 + 2.913·T2``."""
    def term(src: str, c: float) -> str:
        return src if c == 1.0 else f"{c:.4g}·{src}"
    return ", ".join(f"{t} = " + " + ".join(term(s, c) for s, c in terms.items())
                     for t, terms in derived.items())


def run_derived_rows(fmu, x: tuple, y: tuple, *, settings: dict, derived: dict,
                     out: pathlib.Path, transient: int, record: int, init: str = "fixed",
                     lyapunov: int = 2, title: str | None = None, attrs: dict | None = None,
                     workers: int | None = None, progress: bool = True, resume: bool = False):
    """A plane whose settings depend on the y axis (``derived``, see :class:`PlanePanel`):
    :func:`gearsim.studies.plane.run_plane` once per row of cells (a 1-cell y axis over that row's interval,
    ``settings`` plus the row's derived values), in ``out/rows/row_NNN/``, each row on a
    thread per core in this process as :func:`run_plane` runs a plane (``workers``: all rows
    on one ``LocalCluster`` of that many processes instead); then the rows are assembled into one plane (``out/plane.nc``,
    ``plane.csv``, ``plane.png``, as ``run_plane`` writes them) with the rule in the metadata
    (``derived``, ``derived_rule``). Every cell is computed as ``run_plane`` would compute it
    with those settings (fixed initial state: the block shape does not matter). ``resume``
    keeps the finished blocks of every row (``run_plane(resume=True)`` per row). Returns the
    assembled Dataset."""
    import contextlib
    import hashlib
    import math

    import numpy as np
    import xarray as xr

    from .compute.grid import DEFAULT_BLOCK_COLS, Axis
    from .distribute import default_workers, local_cluster
    from .studies.plane import run_plane, write_outputs

    xa, ya = Axis.of(x), Axis.of(y)
    if init != "fixed":
        raise ValueError("derived row settings need init='fixed' (rows are run separately)")
    known = {ya.name, *settings}
    for target, terms in derived.items():
        bad = [s for s in terms if s not in known]
        if bad or target in (xa.name, ya.name) or target in settings:
            raise ValueError(f"derived {target}: sources must be the y axis {ya.name}, the "
                             f"settings or earlier targets (got {', '.join(bad) or target})")
        known.add(target)
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    threads = workers is None
    workers = workers or default_workers()
    # Enough tasks per row to keep every worker busy up to the row's end.
    cols = max(1, min(DEFAULT_BLOCK_COLS, math.ceil(xa.n / (4 * workers))))
    edges = ya.edges
    t0 = time.perf_counter()
    rows = []
    from .progress import Progress

    bar = Progress(xa.n * ya.n, desc="plane (rows)", unit="cell", enabled=progress)
    # Threads: no cluster to start and no block travels through pickles. Fig. 7's T₁ plane
    # at the paper's resolution, estimated from 5 rows and 1 (as `./scripts/bench
    # --paper-full` does), alternated twice: 9.5–10.2 min on threads, 12.6–13.1 on the
    # LocalCluster of two workers.
    with contextlib.nullcontext() if threads else local_cluster(workers) as cluster:
        for i in range(ya.n):
            row_axis = Axis(ya.name, float(edges[i]), float(edges[i + 1]), 1)
            value = row_axis.centre(0)  # what the FMU gets for the y variable
            extra = derived_values(derived, {**settings, ya.name: value})
            ds_row = run_plane(
                fmu, xa, row_axis, transient=transient, record=record,
                settings={**settings, **extra}, init="fixed",
                scheduler=None if threads else cluster.scheduler_address,
                out=out / "rows" / f"row_{i:03d}", lyapunov=lyapunov, block=(1, cols),
                progress=False, figure=False, resume=resume)
            rows.append(ds_row)
            bar.update(xa.n)
    bar.close()
    wall = time.perf_counter() - t0

    ds = xr.concat(rows, dim="y", combine_attrs="override")
    ds = ds.assign_coords(y=("y", np.array([float(r["y"].values[0]) for r in rows]),
                             {"long_name": ya.name, "axis": ya.text(),
                              "comment": "cell centres"}))
    attrs0 = dict(rows[0].attrs)
    for target in derived:
        attrs0.pop(f"set_{target}", None)
    digest = hashlib.sha256("".join(r.attrs["plane_digest"] for r in rows).encode())
    attrs0.update({
        "title": f"{attrs0['model']} parameter plane {xa.name} x {ya.name}",
        "y_axis": ya.text(), "y_name": ya.name,
        "settings": json.dumps({k: v for k, v in settings.items()}, sort_keys=True),
        "derived": json.dumps(derived), "derived_rule": derived_text(derived),
        "derived_note": "the derived settings vary with the y axis: each row of cells was run "
                        "as its own plane (rows/row_NNN) with them, then assembled",
        "plane_digest": digest.hexdigest()[:16],
        "wall_seconds_last_run": round(wall, 3),
        "cells_computed_last_run": int(sum(int(r.attrs.get("cells_computed_last_run", 0))
                                           for r in rows)),
        "cluster": (f"{workers} threads in one process" if threads
                    else f"LocalCluster({workers} workers)") + ", one run_plane per row",
    })
    for k, v in (attrs or {}).items():
        attrs0[str(k)] = v if isinstance(v, (str, int, float)) else json.dumps(v)
    ds.attrs = attrs0
    full_title = f"{title}\nper row: {derived_text(derived)}" if title else None
    write_outputs(ds, out, title=full_title)
    return ds


def run_sweep_panels(fmu, fig: str, root: pathlib.Path, *, full: bool, quiet: bool = False,
                     num=None, threads: int | None = None) -> list[tuple[pathlib.Path, dict]]:
    """Run the sweep panels of figure ``fig`` into ``root/<panel>/`` (each a complete
    :func:`gearsim.studies.sweep.sweep_to_dir` folder) on ``threads`` threads (default: one
    per core, at most one per panel), each panel on its own FMU instance; returns
    (folder, the panel's metadata) in the order of the panels. ``num(panel)``, if given, is
    the number of values of a panel instead of its ``num`` / ``num_full`` (the benchmark's
    sample).

    The panels are independent (every sweep starts from the FMU's initial state), so their
    files are the same bits on any number of threads. A panel that fails, and Ctrl-C, stop the
    others after the value they are computing (:class:`gearsim.studies.sweep.SweepCancelled`);
    the first failure (or the KeyboardInterrupt) is raised once they have stopped."""
    import concurrent.futures
    import threading

    from .distribute import default_workers
    from .fmu import GearFMU
    from .studies.sweep import SweepCancelled, sweep_to_dir

    preset = PRESETS[fig]
    panels = list(preset.panels)
    stop = threading.Event()

    def one(panel: SweepPanel) -> tuple[pathlib.Path, dict]:
        folder = root / panel.name
        n = num(panel) if num is not None else (panel.num_full if full else panel.num)
        transient = panel.transient_full if full else panel.transient
        record = panel.record_full if full else panel.record
        if stop.is_set():
            raise SweepCancelled(f"Fig. {fig} {panel.name} not started")
        if not quiet:
            print(f"gear paper: Fig. {fig} {panel.name}: {panel.param} ∈ "
                  f"[{panel.start}, {panel.stop}], {n} values × {panel.direction}, "
                  f"{transient}+{record} periods, {panel.settings}", flush=True)
        g = GearFMU(fmu, instance_name=f"paper{fig}-{panel.name}", lyapunov=panel.lyapunov)
        try:
            sweep_to_dir(None, folder, param=panel.param, start=panel.start, stop=panel.stop,
                         num=n, direction=panel.direction, transient=transient,
                         record=record, settings=panel.settings,
                         lyapunov_method=panel.lyapunov, title=f"Fig. {fig}: {panel.title}",
                         extra_meta={"paper_figure": fig, "panel": panel.name,
                                     "paper": preset.paper, "choices": preset.choices},
                         quiet=True, fmu=g, cancel=stop)
        except SweepCancelled:
            raise
        except BaseException:
            stop.set()  # at once: a panel waiting for this thread must not start
            raise
        finally:
            g.close()
        return folder, {"name": panel.name, "folder": panel.name, "param": panel.param,
                        "start": panel.start, "stop": panel.stop, "num": n,
                        "transient": transient, "record": record,
                        "direction": panel.direction, "lyapunov": panel.lyapunov,
                        "settings": panel.settings}

    workers = max(1, min(threads or default_workers(), len(panels)))
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers,
                                                 thread_name_prefix=f"gearsim-fig{fig}")
    futures = [pool.submit(one, panel) for panel in panels]
    try:
        # Waited for in short slices: a Ctrl-C that reaches another thread is acted on here
        # within one slice.
        pending = set(futures)
        while pending:
            _, pending = concurrent.futures.wait(
                pending, timeout=0.25, return_when=concurrent.futures.FIRST_EXCEPTION)
            if any(f.done() and f.exception() is not None for f in futures):
                break
        failed = [f for f in futures if f.done() and f.exception() is not None]
        if failed:
            # The others stop after their current value; the first failure in panel order
            # is raised (the cancellations it causes come later and are not looked at).
            stop.set()
            for f in futures:
                f.cancel()
            pool.shutdown(wait=True)
            raise failed[0].exception()
        return [f.result() for f in futures]
    except KeyboardInterrupt:
        stop.set()
        for f in futures:
            f.cancel()
        raise
    finally:
        pool.shutdown(wait=True)


def run_preset(fig: str, out: str | pathlib.Path, *, full: bool = False,
               fmu: str = "CombiningGear", quiet: bool = False, resume: bool = False) -> dict:
    """Run the preset of figure ``fig`` into ``out/fig<fig>/``; returns its meta dict.
    ``resume``: plane panels keep the finished blocks of an interrupted run (sweeps are
    recomputed)."""
    from .fmu import resolve_fmu
    from .plot.paper import plane_figure, sweep_figure, sweep_subtitle

    preset = PRESETS[fig]
    root = pathlib.Path(out) / f"fig{fig}"
    root.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    meta: dict[str, Any] = {
        "figure": fig, "title": preset.title, "kind": preset.kind,
        "resolution": "full (paper)" if full else "reduced (default; --full for the paper's)",
        "paper": preset.paper, "choices": preset.choices, "fmu": str(resolve_fmu(fmu)),
        "panels": [],
    }
    folders: list[pathlib.Path] = []
    if preset.kind == "sweep":
        for folder, panel_meta in run_sweep_panels(fmu, fig, root, full=full, quiet=quiet):
            folders.append(folder)
            meta["panels"].append(panel_meta)
        sweep_figure(preset, folders, root / f"fig{fig}.png",
                     subtitle=sweep_subtitle(preset, folders, fmu))
        meta["figure_file"] = f"fig{fig}.png"
    else:
        for panel in preset.panels:
            folder = root / panel.name
            attrs = {"paper_figure": fig, "panel": panel.name, "paper": preset.paper,
                     "choices": json.dumps(preset.choices, ensure_ascii=False)}
            if not quiet:
                n = panel.n_full if full else panel.n
                print(f"gear paper: Fig. {fig} {panel.name}: {panel.x[0]} × {panel.y[0]}, "
                      f"{n} × {n} cells, "
                      f"{panel.transient_full if full else panel.transient}+"
                      f"{panel.record_full if full else panel.record} periods, "
                      f"{panel.settings}"
                      + (f", per row {derived_text(panel.derived)}" if panel.derived else ""),
                      flush=True)
            run_plane_panel(fmu, panel, folder, full=full, attrs=attrs, resume=resume)
            folders.append(folder)
            meta["panels"].append({"name": panel.name, "folder": panel.name,
                                   "x": panel.x, "y": panel.y,
                                   "n": panel.n_full if full else panel.n,
                                   "transient": panel.transient_full if full
                                   else panel.transient,
                                   "record": panel.record_full if full else panel.record,
                                   "settings": panel.settings, "init": panel.init,
                                   "lyapunov": panel.lyapunov,
                                   **({"derived": panel.derived,
                                       "derived_rule": derived_text(panel.derived)}
                                      if panel.derived else {})})
        plane_figure(preset, folders, root / f"fig{fig}.png")
        meta["figure_file"] = f"fig{fig}.png"
    meta["elapsed_s"] = round(time.perf_counter() - t0, 2)
    atomic.write_text(root / "meta.json", json.dumps(meta, indent=2, ensure_ascii=False))
    if not quiet:
        print(f"gear paper: Fig. {fig} done in {meta['elapsed_s']:.0f} s → {root}/", flush=True)
    return meta
