"""``./scripts/gear couple``: a drivetrain run-up through resonance, co-simulated by the
harness's master (:mod:`gearsim.coupling.master`) over the connections of an SSP file
(:mod:`gearsim.coupling.drivetrain`); and ``./scripts/gear ssp``, which writes that file.

:func:`run` drives the system from t = 0 to the stop time in communication steps of
``1/steps_per_period`` of the *current* mesh period 2π/Ω (Ω = CombiningGear's
``mesh_frequency``, z₃ w₃ in angle excitation), or of a fixed size, with Gauss–Seidel or
Jacobi coupling, state save before each step and rewind on a failed or rejected step. A step
is rejected when the mesh phase advanced by more than 1.5 × 2π/steps_per_period in it (the
mesh frequency changed too fast for the step chosen at its start).

Every step's row goes to ``DIR/history.csv`` as it is computed:

=====================  ==========================================================================
column                 meaning [unit]
=====================  ==========================================================================
time                   communication point [s]
h                      the step that ended here [s] (0 in the first row)
w1, w2, w3             pinion and gear speeds [rad/s]
mesh_frequency         Ω, the mesh phase rate [rad/s] (= z₃ w₃ in angle excitation)
delta13, delta23       dimensionless mesh deflections δ/b_c [-]
delta13_rate, …        their rates dΔ/dτ, τ = ωₙ t [-]
F13, F23               mesh forces [N]
T1, T2, TL             the torques the gear was held at over the step that ended here [N·m]
                       (first row: the values it starts with)
theta1 theta2 theta3   body rotation angles [rad]
phase                  mesh phase φ ∈ [0, 2π) [rad]
energy                 mechanical energy of the transmission [J]
dissipated_energy      energy dissipated by damping since t = 0 [J]
excitation_work        work of the mesh excitation since t = 0 [J]
w_ref1, w_ref2         the motors' speed set-points [rad/s]
T_a1, T_a2             the motor torques the shafts were held at over the step [N·m]
w_a1, w_a2             the shafts' drive-end (rotor) speeds [rad/s]
theta_a1, theta_a2     the shafts' drive-end angles [rad]
phi1, phi2             the shafts' twists [rad]
shaft_energy1, …2      the shafts' stored energy ½ J_a w_a² + ½ k φ² [J]
shaft_dissipated1, …2  energy dissipated in the shafts' dampers since t = 0 [J]
shaft_work_b1, …2      work of the shafts on the pinions since t = 0, ∫ T_b w_b dt [J]
=====================  ==========================================================================

:func:`power_balance` checks the run against the energy balance of the transmission
(:mod:`gearsim.plot.runup` plots it): Σ(T₁Δθ₁ + T₂Δθ₂) − ΣT_LΔθ₃ = ΔE + E_d − W_exc, and of
the whole drivetrain from the motors to the load with the shafts' stored and dissipated
energy in it.
"""

from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import subprocess
import sys
import time as _time
from typing import Any, Mapping

import numpy as np

from .. import atomic
from ..paths import DEFAULT_SSP, FMU_DIR, PACKAGE_SCRIPT, REPO_ROOT
from .drivetrain import (COMPONENTS, GEAR_COLUMNS, HISTORY_COLUMNS, SHAFT_COLUMNS, RunUp,
                         gear_constants, read_ssp, write_ssp)
from .master import CouplingError, Master, StepRejected
from .runup import column

__all__ = ["COLUMNS", "GEAR_OUTPUTS", "run", "power_balance", "default_ssp", "build_ssp",
           "compare_with_fmpy", "load_history", "column"]

#: history.csv columns, in order (:data:`gearsim.coupling.drivetrain.HISTORY_COLUMNS`).
COLUMNS = HISTORY_COLUMNS

#: Gear outputs read after every step: the columns of :data:`COLUMNS` that are the gear's
#: (the master checks them against the gear FMU's model description: Real outputs).
GEAR_OUTPUTS = GEAR_COLUMNS


# ------------------------------------------------------------------------------------------------
# The SSP files
# ------------------------------------------------------------------------------------------------


def partner_fmus(build: bool = True) -> dict[str, pathlib.Path]:
    """The three FMUs the drivetrain uses (``target/fmu``), built by ``./scripts/package``
    when one is missing and ``build`` is true."""
    paths = {m: FMU_DIR / f"{m}.fmu" for m in sorted(set(COMPONENTS.values()))}
    if build and not all(p.is_file() for p in paths.values()):
        print("gear couple: FMUs missing in target/fmu, running ./scripts/package", file=sys.stderr)
        subprocess.run([str(PACKAGE_SCRIPT)], cwd=REPO_ROOT, check=True)
    for m, p in paths.items():
        if not p.is_file():
            raise FileNotFoundError(f"{p} not found (./scripts/package builds it)")
    return paths


def build_ssp(path: str | os.PathLike, runup: RunUp = RunUp(),
              fmus: Mapping[str, str | os.PathLike] | None = None) -> pathlib.Path:
    """Write the drivetrain SSP of ``runup`` to ``path`` (FMUs from target/fmu unless given)."""
    fmus = dict(fmus) if fmus is not None else partner_fmus()
    constants = gear_constants(fmus["CombiningGear"], runup.gear)
    desc = (f"CombiningGear run-up: motors ramp the mesh frequency from omega = "
            f"{runup.omega_start:g} to {runup.omega_end:g} (x omega_n = {constants['omega_n']:.6g} "
            f"rad/s) between t = {runup.t_ramp_start:g} s and {runup.t_ramp_end:g} s; load "
            f"{1 - runup.quadratic_share:g} constant + {runup.quadratic_share:g} quadratic drag. "
            "Recommended master: Gauss-Seidel, communication step 1/16 of the mesh period.")
    return write_ssp(path, runup.parameters(constants), fmus, runup.stop, description=desc)


def default_ssp(build: bool = True) -> pathlib.Path:
    """``target/fmu/../ssp/Drivetrain.ssp`` (the default run-up), written when missing."""
    if not DEFAULT_SSP.is_file() and build:
        build_ssp(DEFAULT_SSP)
    if not DEFAULT_SSP.is_file():
        raise FileNotFoundError(f"{DEFAULT_SSP} not found (./scripts/package writes it)")
    return DEFAULT_SSP


# ------------------------------------------------------------------------------------------------
# The run
# ------------------------------------------------------------------------------------------------


def _row(m: Master, h: float) -> list[float]:
    v = m.values
    g = {n: v[("gear", n)] for n in GEAR_OUTPUTS}
    return [m.time, h, g["w1"], g["w2"], g["w3"], g["mesh_frequency"], g["delta13"],
            g["delta23"], g["delta13_rate"], g["delta23_rate"], g["F13"], g["F23"],
            m.applied("gear", "T1"), m.applied("gear", "T2"),
            m.applied("gear", "TL"), g["theta1"], g["theta2"], g["theta3"], g["phase"],
            g["energy"], g["dissipated_energy"], g["excitation_work"],
            v[("motor1", "w_ref")], v[("motor2", "w_ref")],
            m.applied("shaft1", "T_a"), m.applied("shaft2", "T_a"),
            *(v[src] for src in SHAFT_COLUMNS_IN_ORDER)]


#: The (component, output) of each shaft column, in history order.
SHAFT_COLUMNS_IN_ORDER = [SHAFT_COLUMNS[c] for c in HISTORY_COLUMNS if c in SHAFT_COLUMNS]


def run(ssp: str | os.PathLike, out: str | os.PathLike | None = None, *,
        stop: float | None = None, method: str = "gauss-seidel",
        steps_per_period: int = 16, step: float | None = None, start_inputs: str = "outputs",
        check_repeat: int = 0, rewind: bool = True, progress: bool = True,
        parameters: Mapping[str, Any] | None = None, max_steps: int = 50_000_000) -> dict:
    """Co-simulate the drivetrain of ``ssp`` from 0 to ``stop`` [s] (default: the SSP's
    default experiment) and return ``{"history": array (rows × COLUMNS), "summary": dict}``;
    with ``out``, also write ``out/history.csv`` as it goes and ``out/summary.json``.

    - ``steps_per_period``: communication steps per current mesh period (step =
      2π/(Ω · steps_per_period)); ``step`` [s] instead fixes it;
    - ``method``: ``gauss-seidel`` (SSD order: motors, load, then the gear) or ``jacobi``;
    - ``start_inputs``: ``outputs`` or ``zero`` (Jacobi; fmpy.ssp's convention);
    - ``check_repeat`` = k > 0: every k-th step is repeated from the saved FMU states and must
      be bit-identical (:class:`gearsim.coupling.master.CouplingError` otherwise);
    - ``rewind``: save the states before each step so a failed or rejected step is repeated
      with half the step size (off: a failure ends the run);
    - ``parameters``: overrides of the SSP's parameter set, by hierarchical name.
    """
    if steps_per_period < 1:
        raise ValueError(f"steps_per_period = {steps_per_period} must be >= 1")
    if step is not None and not (math.isfinite(step) and step > 0):
        raise ValueError(f"step = {step!r} s must be positive")
    system = read_ssp(ssp)
    missing = [c for c in COMPONENTS if c not in system.components]
    if missing:
        raise ValueError(f"{ssp}: the drivetrain needs components {', '.join(COMPONENTS)}; "
                         f"missing {', '.join(missing)}")
    stop = float(stop if stop is not None else (system.stop or 1.0))
    if not (math.isfinite(stop) and stop > 0):
        raise ValueError(f"stop = {stop!r} s must be positive")
    out_dir = pathlib.Path(out) if out is not None else None
    # With ``out``, the history streams to disk (history.csv, and a binary spool mapped back
    # as the returned array), so the run's memory does not grow with its steps.
    rows: list[list[float]] | _Spool = []
    started = _time.perf_counter()
    record = {"gear": list(GEAR_OUTPUTS), "motor1": ["w_ref"], "motor2": ["w_ref"]}
    for comp, name in SHAFT_COLUMNS.values():
        record.setdefault(comp, []).append(name)
    with Master(system, method=method, start_inputs=start_inputs, record=record,
                parameters=parameters) as m:
        constants = {n: m.get("gear", n) for n in ("omega_n", "r1", "r3", "b")}
        z3 = m.units["gear"].slave.getInteger([m.units["gear"].vr("z3")])[0]
        target = 2 * math.pi / steps_per_period

        def accept(master: Master, h: float) -> None:
            # The mesh phase advance over the step, from the mesh frequency at both ends.
            om0 = abs(omega_before)
            om1 = abs(master.values[("gear", "mesh_frequency")])
            if 0.5 * (om0 + om1) * h > 1.5 * target:
                raise StepRejected(f"mesh phase advanced {0.5 * (om0 + om1) * h:.3f} rad "
                                   f"(> 1.5 x {target:.3f})")

        writer = fh = None
        if out_dir is not None:
            out_dir.mkdir(parents=True, exist_ok=True)
            rows = _Spool(out_dir)
            # Rows are written as they come (history.csv.part), renamed when the run ends.
            fh = atomic.PartFile(out_dir / "history.csv", newline="")
            writer = csv.writer(fh.file)
            writer.writerow(COLUMNS)
        bar = None
        if progress:
            from ..progress import Progress

            bar = Progress(stop, desc="couple", unit="s", decimals=4)
        try:
            rows.append(_row(m, 0.0))
            if writer:
                writer.writerow(rows[-1])
            last_shown = 0.0
            while m.time < stop:
                if len(rows) > max_steps:
                    raise CouplingError(f"more than {max_steps} steps; stopping")
                omega_before = m.values[("gear", "mesh_frequency")]
                if step is not None:
                    h = step
                else:
                    h = target / max(abs(omega_before), 1e-9)
                    h = min(h, 1e-3)  # a gear at rest: still step (and see it move)
                    if m.time + h > stop or stop - (m.time + h) < 1e-3 * h:
                        h = stop - m.time
                verify = check_repeat > 0 and (m.steps + 1) % check_repeat == 0
                h = m.step(h, accept=None if step is not None else accept, rewind=rewind,
                           verify_repeat=verify, min_step=1e-6 * h)
                rows.append(_row(m, h))
                if writer:
                    writer.writerow(rows[-1])
                    if len(rows) % 2000 == 0:
                        fh.file.flush()
                if bar is not None and (m.time - last_shown > stop / 500 or m.time >= stop):
                    bar.set_note(f"Ω = {m.values[('gear', 'mesh_frequency')]:.0f} rad/s, "
                                 f"{m.steps} steps, {m.rejected} rejected")
                    bar.update(m.time - last_shown)
                    last_shown = m.time
        except BaseException:
            if isinstance(rows, _Spool):
                rows.discard()
            raise
        finally:
            if bar is not None:
                bar.close()
            if fh is not None:
                if m.time >= stop:
                    fh.commit()
                else:
                    fh.close()
        steps, rejected, repeated = m.steps, m.rejected, m.repeated
    elapsed = _time.perf_counter() - started
    history = rows.array() if isinstance(rows, _Spool) else np.asarray(rows, dtype=float)
    summary = {
        "ssp": str(ssp), "stop": stop, "method": method, "start_inputs": start_inputs,
        "steps_per_period": None if step is not None else steps_per_period, "step": step,
        "steps": steps, "rejected_steps": rejected, "repeated_steps": repeated,
        "cpu_seconds": elapsed, "omega_n": constants["omega_n"], "z3": z3,
        "r1": constants["r1"], "r3": constants["r3"], "b": constants["b"],
        "parameters": {k: v for k, (_t, v) in system.parameters.items()}
        | {k: str(v) for k, v in (parameters or {}).items()},
        "power_balance": power_balance(history),
    }
    if out_dir is not None:
        atomic.write_text(out_dir / "summary.json", json.dumps(summary, indent=2) + "\n")
    return {"history": history, "summary": summary}


class _Spool:
    """The rows of a history as float64 in a temporary file beside the results
    (``.history.f64.PID.tmp``, removed by :func:`gearsim.atomic.remove_stale` when its process
    was killed): ``append`` a row, ``len()``, ``[-1]`` the last row, ``array()`` the whole
    history mapped read-only (the file is unlinked at once; the mapping stays valid)."""

    def __init__(self, folder: pathlib.Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        atomic.remove_stale(folder)  # the spools and temporaries of killed runs
        self.path = atomic.temp_name(folder / "history.f64")
        self.file = open(self.path, "wb")  # atomic: a temporary file, never a result
        self.n = 0
        self.width = 0
        self.last: list[float] = []

    def append(self, row: list[float]) -> None:
        self.file.write(np.asarray(row, dtype=np.float64).tobytes())
        self.width = len(row)
        self.last = row
        self.n += 1

    def __len__(self) -> int:
        return self.n

    def __getitem__(self, index: int) -> list[float]:
        if index != -1:
            raise IndexError("a spool gives its last row only")
        return self.last

    def array(self) -> np.ndarray:
        self.file.close()
        try:
            return np.memmap(self.path, dtype=np.float64, mode="r", shape=(self.n, self.width))
        finally:
            self.path.unlink(missing_ok=True)

    def discard(self) -> None:
        self.file.close()
        self.path.unlink(missing_ok=True)


def load_history(path: str | os.PathLike) -> np.ndarray:
    """Read a history.csv written by :func:`run` (columns :data:`COLUMNS`)."""
    with open(path, newline="") as f:
        header = next(csv.reader(f))
    if tuple(header[:len(COLUMNS)]) != COLUMNS:
        raise ValueError(f"{path}: not a couple history (columns {header[:4]}...)")
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def power_balance(history: np.ndarray) -> dict:
    """The energy balance of the transmission over the history, at the gear's ports [J]:

    - ``input_work`` W_in = Σ (T₁ Δθ₁ + T₂ Δθ₂), ``load_work`` W_L = Σ T_L Δθ₃, exact for the
      torques held over each step;
    - ``delta_energy`` ΔE, ``dissipated`` E_d, ``excitation_work`` W_exc from the gear;
    - ``residual`` W_in − W_L − ΔE − E_d + W_exc, also relative to W_in and to E_d + |W_exc|;

    and of the whole drivetrain, from the motors through the shafts:

    - ``motor_work`` W_m = Σ (T_a1 Δθ_a1 + T_a2 Δθ_a2), exact for the motor torques held over
      each step; ``shaft_delta_energy`` ΔE_s, ``shaft_dissipated`` E_ds and
      ``shaft_output_work`` W_b (∫ T_b w_b dt) from the shafts;
    - ``shaft_residual`` W_m − W_b − ΔE_s − E_ds (the shafts' integration error);
    - ``interface_work`` W_in − W_b: what the gear received beyond what the shafts gave, the
      energy the explicit coupling of shaft and pinion creates (a co-simulation quantity: the
      shaft applies T_b against the held w_b, the gear the held T_b along its own rotation);
    - ``drivetrain_residual`` W_m + (W_in − W_b) − W_L − ΔE − E_d + W_exc − ΔE_s − E_ds, the
      balance from the motors to the load, also relative to W_m (with ``interface_work``).
    """
    c = lambda n: column(history, n)  # noqa: E731
    d = lambda n: np.diff(c(n))  # noqa: E731
    w_in = float(np.sum(c("T1")[1:] * d("theta1")) + np.sum(c("T2")[1:] * d("theta2")))
    w_load = float(np.sum(c("TL")[1:] * d("theta3")))
    de = float(c("energy")[-1] - c("energy")[0])
    ed = float(c("dissipated_energy")[-1] - c("dissipated_energy")[0])
    wx = float(c("excitation_work")[-1] - c("excitation_work")[0])
    r = w_in - w_load - de - ed + wx
    out = {"input_work": w_in, "load_work": w_load, "delta_energy": de, "dissipated": ed,
           "excitation_work": wx, "residual": r,
           "residual_per_input_work": r / w_in if w_in else float("nan"),
           "residual_per_dissipated_and_excitation": r / (ed + abs(wx)) if ed + abs(wx) else
           float("nan")}
    span = lambda n: float(c(n)[-1] - c(n)[0])  # noqa: E731
    w_m = float(sum(np.sum(c(f"T_a{k}")[1:] * d(f"theta_a{k}")) for k in (1, 2)))
    des = span("shaft_energy1") + span("shaft_energy2")
    eds = span("shaft_dissipated1") + span("shaft_dissipated2")
    w_b = span("shaft_work_b1") + span("shaft_work_b2")
    rs = w_m - w_b - des - eds
    interface = w_in - w_b
    rd = w_m + interface - w_load - de - ed + wx - des - eds
    nan = float("nan")
    out.update({"motor_work": w_m, "shaft_delta_energy": des, "shaft_dissipated": eds,
                "shaft_output_work": w_b, "shaft_residual": rs, "interface_work": interface,
                "interface_work_per_motor_work": interface / w_m if w_m else nan,
                "drivetrain_residual": rd,
                "drivetrain_residual_per_motor_work": rd / w_m if w_m else nan})
    return out


# ------------------------------------------------------------------------------------------------
# fmpy.ssp
# ------------------------------------------------------------------------------------------------


def compare_with_fmpy(ssp: str | os.PathLike, history: np.ndarray, step: float,
                      stop: float) -> dict:
    """Run ``fmpy.ssp.simulation.simulate_ssp`` on ``ssp`` with the same fixed ``step`` and
    ``stop`` (and the SSP's parameter set) and compare with a harness ``history`` computed with
    that step. fmpy labels each row with the start of the step whose end values it holds, so
    its row k is compared with the harness row k + 1. Returns the largest absolute and relative
    differences per compared column (relative to the column's range; every gear column fmpy
    recorded) and the fmpy result."""
    from fmpy.ssp.simulation import simulate_ssp

    from .drivetrain import fmpy_parameter_set

    result = simulate_ssp(str(ssp), stop_time=stop, step_size=step,
                          parameter_set=fmpy_parameter_set(ssp))
    # Every gear column of the history that fmpy recorded (the SSD's gear connectors).
    names = {c: f"gear.{c}" for c in GEAR_OUTPUTS if f"gear.{c}" in result.dtype.names}
    n = min(len(result), len(history) - 1)
    diffs = {}
    for col, path in names.items():
        ours = column(history, col)[1:n + 1]
        theirs = np.asarray(result[path][:n], dtype=float)
        span = float(np.ptp(ours)) or 1.0
        worst = float(np.max(np.abs(ours - theirs))) if n else float("nan")
        diffs[col] = {"max_abs": worst, "max_rel_to_range": worst / span}
    times = np.asarray(result["time"][:n], dtype=float) + step
    return {"rows": n, "time_offset_max": float(np.max(np.abs(times - column(history, "time")[1:n + 1]))),
            "columns": diffs, "result": result}
