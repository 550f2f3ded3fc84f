#!/usr/bin/env python3
"""The baseline a user would write instead of the FMU: a plain numba loop, side by side with it.

A researcher who wants a parameter plane of the combining gear and does not use the FMU writes
the reduced dimensionless equations of the model specification (22 oscillatory states: the nine
bearing translations X, the mesh deflections Δ13, Δ23 and their rates; plus the gear rotation
θ₃, θ₃′ and the mesh phase φ) as a numba-jitted function, and integrates it one cell at a time
with fixed Gill steps of 1/128 mesh period, no location of the backlash crossings, sampling
(Δ13, Δ13′, Δ23, Δ23′) once per mesh period; the largest Lyapunov exponent from a second
trajectory L₀ = 1e-4 away, integrated with the first as one system (their mesh phase and its
sine shared) and renormalised back to L₀ after every mesh period (``--renorm substep``: after
every substep, as the FMU does). Time excitation, ψ₁ = ψ₂ = 0, everything
else at the FMU's defaults; the coefficients are formed from the same physical parameters with
the formulas of the specification (sections 2-7), checked against the FMU's calculated
parameters.

This script, run by ``./scripts/bench --numba`` (which installs numba into .venv from
scripts/requirements-bench.txt; the FMU never needs it):

1. checks the loop against the FMU (``locate_contacts = false``, ``steps_per_period = 128``,
   through fmpy): the Poincaré samples after ``--check-periods`` periods at the defaults and at a
   periodic, non-chaotic cell, and the two-trajectory λ₁ there (printed; a wrong baseline shows);
2. times the per-cell rate, mesh periods per second: one cell at a time, 500 periods, 128
   substeps, over 5 × 5 cells of En 0.1-0.6 × ω 0.7-0.9 and at the defaults; numba without and
   with λ₁, the FMU through fmpy (one ``doStep`` of 500 periods per cell, after a reset) with and
   without contact location and λ₁; and the FMU's ensembles (the harness's size for this CPU,
   one ω per ensemble: ω rows of that many En cells over the same ranges), with and without
   the variational λ₁;
3. times the 20 × 20 plane En:0.1:0.6:20 × omega:0.7:0.9:20 (300 transient + 200 recorded periods,
   fixed initial state): numba over the cells on ``--threads`` cores (``prange``; its import and
   JIT compile, which a user's run pays, reported apart, wall and CPU) against
   ``./scripts/gear plane`` end to end (start-up included) with
   ``--lyapunov 0 --set locate_contacts=false``, and numba with the two-trajectory λ₁ over the
   recorded window against the same command with its defaults (variational λ₁, contact location);
   each command also with ``--ensemble 1`` (cell by cell, the single-instance path);
4. prints a table with the ratios, all measured in this one run.

Measures only; asserts nothing. On a machine shared with other work only ratios measured in
the same run mean anything; ``--repeats`` alternates the two sides that many times and keeps
the best of each.
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import resource
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

# --- the model's coefficients (model.md sections 2-8, the FMU's defaults) -------------------

DEFAULTS = dict(
    z1=23, z3=67, mn=3e-3, alpha_n=math.radians(25.0), beta=math.radians(35.0),
    m1=2.6, m2=2.6, m3=6.8, J1=0.018, J2=0.018, J3=0.042, kb=2.08e8, km1=1.21e9, km2=1.21e9,
    bc=1e-4, xi_b=0.01, xi=0.01, mk=0.08, b=0.093, T1=400.0, T2=400.0,
)

# Layout of the coefficient vector the jitted code reads (slices of 9 per translation).
U13, U23, TWO_XI_OMEGA, OMEGA_SQ, GAIN = 0, 9, 18, 27, 36
B, MK, K23, C13, C23, DIRECT13, DIRECT23, CROSS, S13, S23, LOAD, TORQUE, Z3 = range(45, 58)
NCOEF = 58
NX, NY = 22, 25            # oscillatory states; all states (θ₃, θ₃′, φ appended)
D13, D23, D13_RATE, D23_RATE, THETA3, THETA3_RATE, PHI = 9, 10, 20, 21, 22, 23, 24
LIMIT = 1e8                # |state| beyond this: diverged (as the FMU)
L0 = 1e-4                  # two-trajectory separation (the FMU's lyapunov_d0)


def coefficients(p: dict | None = None) -> tuple[np.ndarray, dict]:
    """The coefficients of the reduced dimensionless equations, and the derived quantities
    (ωₙ [rad/s], r₁, r₃ [m], a₁…a₅) for the check against the FMU."""
    p = {**DEFAULTS, **(p or {})}
    z1, z3 = float(p["z1"]), float(p["z3"])
    r1, r3 = p["mn"] * z1 / 2.0, p["mn"] * z3 / 2.0
    g1 = math.atan(z1 / z3)
    g3 = math.pi / 2.0 - g1
    sa, ca, sb, cb = (math.sin(p["alpha_n"]), math.cos(p["alpha_n"]), math.sin(p["beta"]),
                      math.cos(p["beta"]))
    a1 = math.sin(g1) * sa + math.cos(g1) * sb * ca
    a2 = math.cos(g1) * sa - math.sin(g1) * sb * ca
    a3 = cb * ca
    a4 = math.cos(g3) * sb * ca - math.sin(g3) * sa
    a5 = math.cos(g3) * sa + math.sin(g3) * sb * ca
    M1, M2, M3 = p["J1"] / r1**2, p["J2"] / r1**2, p["J3"] / r3**2
    inv_pair = 1.0 / M1 + 1.0 / M3
    wn = math.sqrt(p["km1"] * inv_pair)
    nu1, nu2, nu3 = (1.0 / M1) / inv_pair, (1.0 / M2) / inv_pair, (1.0 / M3) / inv_pair
    c13 = 2.0 * p["xi"] * math.sqrt(p["km1"] / (1.0 / M1 + 1.0 / M3))
    c23 = 2.0 * p["xi"] * math.sqrt(p["km2"] / (1.0 / M2 + 1.0 / M3))
    TL = (p["T1"] + p["T2"]) * r3 / r1                     # balanced load
    c = np.zeros(NCOEF)
    c[U13:U13 + 9] = (-a2, -a3, -a1, 0.0, 0.0, 0.0, a3, -a5, a4)
    c[U23:U23 + 9] = (0.0, 0.0, 0.0, a3, a2, -a1, -a3, a5, a4)
    for k, m in enumerate((p["m1"], p["m1"], p["m1"], p["m2"], p["m2"], p["m2"],
                           p["m3"], p["m3"], p["m3"])):
        c[OMEGA_SQ + k] = p["kb"] / (m * wn**2)
        c[TWO_XI_OMEGA + k] = 2.0 * p["xi_b"] * math.sqrt(c[OMEGA_SQ + k])
        c[GAIN + k] = p["km1"] / (m * wn**2)
    c[B], c[MK], c[K23] = p["b"], p["mk"], p["km2"] / p["km1"]
    c[C13], c[C23] = c13 * wn / p["km1"], c23 * wn / p["km1"]
    c[DIRECT13], c[DIRECT23], c[CROSS] = a3**2 * (nu1 + nu3), a3**2 * (nu2 + nu3), a3**2 * nu3
    s_tl = a3 * r3 * TL / p["J3"]
    c[S13] = (a3 * r1 * p["T1"] / p["J1"] + s_tl) / (wn**2 * p["bc"])
    c[S23] = (a3 * r1 * p["T2"] / p["J2"] + s_tl) / (wn**2 * p["bc"])
    c[LOAD] = TL / (p["J3"] * wn**2)
    c[TORQUE] = a3 * r3 * p["km1"] * p["bc"] / (p["J3"] * wn**2)
    c[Z3] = z3
    derived = dict(omega_n=wn, r1=r1, r3=r3, a1=a1, a2=a2, a3=a3, a4=a4, a5=a5)
    return c, derived


def perturbation() -> np.ndarray:
    """Direction of the second trajectory's offset (unit length, every oscillatory state, off
    the symmetric subspace Δ13 = Δ23): the one the FMU uses, so finite-time λ₁ compare."""
    v = 1.0 + 0.1 * np.arange(NX)
    v[-1] = -v[-1]
    return v / np.sqrt(np.sum(v * v))


# --- the numba loop ---------------------------------------------------------------------------

def build(numba, threads: int):
    """The jitted functions: ``cell(...)`` for one cell, ``plane(...)`` over cells in prange."""
    njit, prange = numba.njit, numba.prange
    S = math.sqrt(0.5)
    TAU = 2.0 * math.pi

    @njit
    def oscillator(y, o, s, c, en, om, dy):
        """dy[o:o+22] from the oscillatory states y[o:o+22] at sin φ = s (time excitation,
        ψ₁ = ψ₂ = 0); returns P13 + P23."""
        b = c[B]
        d13, d23 = y[o + D13], y[o + D23]
        g13 = d13 - b if d13 > b else (d13 + b if d13 < -b else 0.0)
        g23 = d23 - b if d23 > b else (d23 + b if d23 < -b else 0.0)
        stiff = 1.0 + c[MK] * s
        p13 = stiff * g13 + c[C13] * y[o + D13_RATE]
        p23 = c[K23] * stiff * g23 + c[C23] * y[o + D23_RATE]
        for i in range(11):
            dy[o + i] = y[o + 11 + i]
        dot13 = 0.0
        dot23 = 0.0
        for i in range(9):
            acc = (-c[TWO_XI_OMEGA + i] * y[o + 11 + i] - c[OMEGA_SQ + i] * y[o + i]
                   - c[GAIN + i] * (c[U13 + i] * p13 + c[U23 + i] * p23))
            dy[o + 11 + i] = acc
            dot13 += c[U13 + i] * acc
            dot23 += c[U23 + i] * acc
        e = en * om * om * s
        dy[o + D13_RATE] = dot13 + c[S13] + e - c[DIRECT13] * p13 - c[CROSS] * p23
        dy[o + D23_RATE] = dot23 + c[S23] + e - c[DIRECT23] * p23 - c[CROSS] * p13
        return p13 + p23

    @njit
    def rhs(y, c, en, om, dy):
        """dy = F(y): the 25 states of the model, and with 47 a second trajectory's
        oscillatory states in y[25:47] (same mesh phase, one sine for both)."""
        s = math.sin(y[PHI])
        p = oscillator(y, 0, s, c, en, om, dy)
        dy[THETA3] = y[THETA3_RATE]
        dy[THETA3_RATE] = -c[LOAD] + c[TORQUE] * p
        dy[PHI] = om
        if y.size > NY:
            oscillator(y, NY, s, c, en, om, dy)

    @njit
    def gill(y, h, c, en, om, k1, k2, k3, k4, w):
        """One Gill step of h (model.md section 10), in place; φ kept in [0, 2π)."""
        n = y.size
        rhs(y, c, en, om, k1)
        for i in range(n):
            w[i] = y[i] + 0.5 * h * k1[i]
        rhs(w, c, en, om, k2)
        for i in range(n):
            w[i] = y[i] + h * ((-0.5 + S) * k1[i] + (1.0 - S) * k2[i])
        rhs(w, c, en, om, k3)
        for i in range(n):
            w[i] = y[i] + h * (-S * k2[i] + (1.0 + S) * k3[i])
        rhs(w, c, en, om, k4)
        for i in range(n):
            y[i] += h * (k1[i] + 2.0 * (1.0 - S) * k2[i] + 2.0 * (1.0 + S) * k3[i] + k4[i]) / 6.0
        if y[PHI] >= TAU:
            y[PHI] -= TAU

    @njit
    def bad(y):
        for i in range(NX):
            if not abs(y[i]) < LIMIT:      # also NaN
                return True
        return False

    @njit
    def cell(c, en, om, transient, record, spp, lyapunov, renorm, direction, out):
        """One cell from rest: ``transient`` periods, then ``record`` periods sampled into
        out[k] = (Δ13, Δ13′, Δ23, Δ23′). With ``lyapunov``, a second trajectory over the
        recorded window, renormalised to L₀ every ``renorm`` substeps. Returns (Σ ln(L/L₀),
        its time τ, ok)."""
        n = NY + NX if lyapunov else NY
        y = np.zeros(n)
        y[THETA3_RATE] = om / c[Z3]
        k1, k2, k3, k4, w = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        h = TAU / om / spp
        head = y[:NY]
        hk = (k1[:NY], k2[:NY], k3[:NY], k4[:NY], w[:NY])
        for _ in range(transient):
            for _ in range(spp):
                gill(head, h, c, en, om, hk[0], hk[1], hk[2], hk[3], hk[4])
            if bad(y):
                return 0.0, 0.0, False
        if lyapunov:
            for i in range(NX):
                y[NY + i] = y[i] + L0 * direction[i]
        total, tau = 0.0, 0.0
        count = 0
        for k in range(record):
            for _ in range(spp):
                gill(y, h, c, en, om, k1, k2, k3, k4, w)
                if lyapunov:
                    count += 1
                    if count == renorm:
                        count = 0
                        d = 0.0
                        for i in range(NX):
                            d += (y[NY + i] - y[i]) ** 2
                        d = math.sqrt(d)
                        if d > 0.0 and d < LIMIT:
                            total += math.log(d / L0)
                            for i in range(NX):
                                y[NY + i] = y[i] + (y[NY + i] - y[i]) * (L0 / d)
                        tau += renorm * h
            out[k, 0], out[k, 1] = y[D13], y[D13_RATE]
            out[k, 2], out[k, 3] = y[D23], y[D23_RATE]
            if bad(y):
                out[k:, :] = np.nan
                return total, tau, False
        return total, tau, True

    @njit(parallel=True)
    def plane(c, en, om, transient, record, spp, lyapunov, renorm, direction, out, lam, ok):
        """Every cell k (parameters en[k], om[k]) on the threads numba runs prange on."""
        for k in prange(en.size):
            total, tau, good = cell(c, en[k], om[k], transient, record, spp, lyapunov, renorm,
                                    direction, out[k])
            lam[k] = total / tau if tau > 0.0 else np.nan
            ok[k] = good

    numba.set_num_threads(threads)
    return cell, plane


# --- the FMU through fmpy ---------------------------------------------------------------------

POINCARE = ("poincare_delta13", "poincare_delta13_rate", "poincare_delta23",
            "poincare_delta23_rate")


class Fmu:
    """One FMU2Slave, reset and initialized per run (as a user does per cell)."""

    def __init__(self, path: pathlib.Path) -> None:
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.unzipdir = extract(str(path))
        md = read_model_description(str(path))
        self.var = {v.name: v for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=self.unzipdir,
                               modelIdentifier=md.coSimulation.modelIdentifier,
                               instanceName="bench_numba")
        self.slave.instantiate()
        self.fresh = True
        self.t = 0.0
        self.T = math.nan
        self.capacity = sum(1 for n in self.var if n.startswith(POINCARE[0] + "["))

    def vr(self, name: str) -> int:
        return self.var[name].valueReference

    def start(self, values: dict) -> None:
        """Reset, set ``values`` (Real, Integer or Boolean by the variable's type), initialize."""
        s = self.slave
        if not self.fresh:
            s.reset()
        self.fresh = False
        s.setupExperiment(startTime=0.0)
        for name, value in values.items():
            kind = self.var[name].type
            if kind == "Real":
                s.setReal([self.vr(name)], [float(value)])
            elif kind == "Boolean":
                s.setBoolean([self.vr(name)], [bool(value)])
            else:
                s.setInteger([self.vr(name)], [int(value)])
        s.enterInitializationMode()
        s.exitInitializationMode()
        self.T = s.getReal([self.vr("mesh_period")])[0]
        self.t = 0.0

    def advance(self, periods: int) -> None:
        """One doStep of ``periods`` mesh periods."""
        h = periods * self.T
        self.slave.doStep(self.t, h)
        self.t += h

    def poincare(self, periods: int) -> np.ndarray:
        """``periods`` samples from the recorder (record_poincare = true), doSteps of ≤ its
        capacity."""
        out = np.empty((periods, 4))
        pos = 0
        while pos < periods:
            n = min(self.capacity, periods - pos)
            self.advance(n)
            vrs = [self.vr(f"{col}[{k}]") for col in POINCARE for k in range(1, n + 1)]
            out[pos:pos + n] = np.asarray(self.slave.getReal(vrs)).reshape(4, n).T
            pos += n
        return out

    def marks(self) -> tuple[float, float]:
        return tuple(self.slave.getReal([self.vr("lyapunov_sum"), self.vr("lyapunov_time")]))

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


# --- checks and workloads ---------------------------------------------------------------------

def centres(start: float, stop: float, n: int) -> np.ndarray:
    """Cell centres of the harness's axis NAME:START:STOP:N."""
    return np.array([start + (i + 0.5) * (stop - start) / n for i in range(n)])


def grid(n_en: int, n_om: int) -> tuple[np.ndarray, np.ndarray]:
    """En and ω of the cells of En 0.1-0.6 × ω 0.7-0.9, row by row (ω rows, En columns)."""
    om, en = np.meshgrid(centres(0.7, 0.9, n_om), centres(0.1, 0.6, n_en), indexing="ij")
    return np.ascontiguousarray(en.ravel()), np.ascontiguousarray(om.ravel())


def check(fmu: Fmu, cell, c: np.ndarray, derived: dict, periods: int, renorm: int) -> list[str]:
    """The loop against the FMU; returns the lines to print."""
    lines = []
    fmu.start({})
    got = dict(zip(derived, fmu.slave.getReal([fmu.vr(n) for n in derived])))
    worst = max(abs(got[n] - derived[n]) / abs(derived[n]) for n in derived)
    lines.append(f"coefficients: ωₙ, r₁, r₃, a₁…a₅ equal the FMU's calculated parameters to "
                 f"{worst:.1e} (relative)")
    direction = perturbation()
    half = periods // 2
    for label, en, om in (("defaults (ω = 1, En = 0.3)", 0.3, 1.0),
                          ("periodic cell (ω = 0.8, En = 0.1)", 0.1, 0.8)):
        out = np.empty((periods - half, 4))
        total, tau, ok = cell(c, en, om, half, periods - half, 128, True, renorm, direction, out)
        fmu.start({"En": en, "omega": om, "locate_contacts": False, "steps_per_period": 128,
                   "record_poincare": True})
        fmu.advance(half)
        fmu.slave.setInteger([fmu.vr("lyapunov")], [1])
        m0 = fmu.marks()
        ref = fmu.poincare(periods - half)
        m1 = fmu.marks()
        lam_fmu = (m1[0] - m0[0]) / (m1[1] - m0[1])
        diff = np.abs(out - ref)
        lines.append(
            f"{label}: after {periods} periods the samples (Δ13, Δ13′, Δ23, Δ23′) differ from "
            f"the FMU's by {diff[-1].max():.1e} (max over the last {periods - half}: "
            f"{diff.max():.1e}; |Δ13| = {abs(ref[-1, 0]):.4f}); λ₁ over those periods: numba "
            f"{total / tau:+.5f}, FMU two-trajectory {lam_fmu:+.5f}" + ("" if ok else "; DIVERGED"))
    return lines


def clocks() -> np.ndarray:
    """(wall, CPU) seconds: CPU of this process's threads and of its waited-for children."""
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return np.array([time.perf_counter(), time.process_time() + kids.ru_utime + kids.ru_stime])


def rate_numba(cell, c, en, om, periods: int, lyapunov: bool, renorm: int) -> np.ndarray:
    """Mesh periods per (wall, CPU) second, one cell at a time, λ₁ (when on) over all
    ``periods``."""
    out = np.empty((periods, 4))
    direction = perturbation()
    t0 = clocks()
    for e, w in zip(en, om):
        cell(c, e, w, 0, periods, 128, lyapunov, renorm, direction, out)
    return len(en) * periods / (clocks() - t0)


def rate_fmu(fmu: Fmu, en, om, periods: int, locate: bool, lyapunov: int) -> np.ndarray:
    """Mesh periods per (wall, CPU) second: per cell a reset, initialization and one doStep of
    ``periods``."""
    t0 = clocks()
    for e, w in zip(en, om):
        fmu.start({"En": e, "omega": w, "locate_contacts": locate, "lyapunov": lyapunov})
        fmu.advance(periods)
    return len(en) * periods / (clocks() - t0)


def rate_fmu_ensemble(fmu: Fmu, en, om, periods: int, locate: bool, lyapunov: int,
                      size: int) -> np.ndarray:
    """Mesh periods per (wall, CPU) second of the same cells as members of ensembles of at most
    ``size`` members of one ω (the FMU's ``ensemble_size`` and override slots for En and ω):
    per ensemble a reset, initialization and one doStep of ``periods``."""
    rows: dict[float, list[float]] = {}
    for e, w in zip(en, om):
        rows.setdefault(float(w), []).append(float(e))
    t0 = clocks()
    for w, ens in rows.items():
        for i in range(0, len(ens), size):
            part = ens[i:i + size]
            values = {"locate_contacts": locate, "lyapunov": lyapunov,
                      "ensemble_size": len(part), "member_vr[1]": fmu.vr("En"),
                      "member_vr[2]": fmu.vr("omega"), "omega": w}
            for k, e in enumerate(part, 1):
                values[f"member_value[{k},1]"] = e
                values[f"member_value[{k},2]"] = w
            fmu.start(values)
            fmu.advance(periods)
    return len(en) * periods / (clocks() - t0)


def run_gear_plane(extra: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(wall, CPU) seconds of ``./scripts/gear plane`` on the 20 × 20 plane, start-up included
    (CPU: of the command and its worker processes), and the Poincaré samples it stored (ω rows
    × En columns × its last samples × 4)."""
    out = tempfile.mkdtemp(prefix="bench_numba_plane_")
    cmd = [str(ROOT / "scripts" / "gear"), "plane", "CombiningGear", "--x", "En:0.1:0.6:20",
           "--y", "omega:0.7:0.9:20", "--transient", "300", "--record", "200", *extra,
           "--out", out]
    try:
        t0 = clocks()
        done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
        wall = clocks() - t0
        if done.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({done.returncode}):\n"
                               f"{done.stderr[-2000:]}")
        import xarray

        with xarray.open_dataset(pathlib.Path(out) / "plane.nc") as ds:
            samples = ds["samples"].values
    finally:
        shutil.rmtree(out, ignore_errors=True)
    return wall, samples


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--fmu", type=pathlib.Path,
                    default=ROOT / "target" / "fmu" / "CombiningGear.fmu")
    ap.add_argument("--threads", type=int, default=2, help="numba threads for the plane "
                    "(default %(default)s: the harness's two workers)")
    ap.add_argument("--renorm", choices=("period", "substep"), default="period",
                    help="renormalise the second trajectory after every mesh period (default) "
                         "or every substep")
    ap.add_argument("--check-periods", type=int, default=1000,
                    help="periods of the agreement check (default %(default)s)")
    ap.add_argument("--repeats", type=int, default=1,
                    help="timed runs of each side, alternating; the best is kept "
                         "(default %(default)s)")
    ap.add_argument("--skip-plane", action="store_true", help="only the check and per-cell rates")
    args = ap.parse_args(argv)
    if not args.fmu.is_file():
        print(f"bench_numba.py: {args.fmu} not found; run ./scripts/package first",
              file=sys.stderr)
        return 2
    renorm = 128 if args.renorm == "period" else 1

    c_import = clocks()
    t0 = time.perf_counter()
    import numba
    t_import = time.perf_counter() - t0
    c, derived = coefficients()
    cell, plane = build(numba, args.threads)
    # Compile (numba compiles at the first call): a one-period cell, then a two-cell plane.
    t0 = time.perf_counter()
    scratch = np.empty((1, 4))
    cell(c, 0.3, 1.0, 1, 1, 128, True, renorm, perturbation(), scratch)
    t_cell = time.perf_counter() - t0
    t0 = time.perf_counter()
    plane(c, np.array([0.3, 0.3]), np.array([1.0, 1.0]), 0, 1, 128, True, renorm,
          perturbation(), np.empty((2, 1, 4)), np.empty(2), np.zeros(2, dtype=np.bool_))
    t_plane = time.perf_counter() - t0
    # (wall, CPU) seconds of numba's import and compilation: what a user's script pays on
    # every run unless it caches the compiled code (cache=True), and the plane timings below
    # leave out.
    compile_clocks = clocks() - c_import
    print(f"numba {numba.__version__}: import {t_import:.2f} s, JIT compile {t_cell:.2f} s "
          f"(cell) + {t_plane:.2f} s (parallel plane); {numba.get_num_threads()} threads "
          f"({numba.threading_layer()} layer); λ₁ renormalised every {args.renorm}")
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the start "
          "(shared: ratios from this run only)")

    fmu = Fmu(args.fmu)
    try:
        print("\n== agreement with the FMU (locate_contacts = false, steps_per_period = 128)")
        for line in check(fmu, cell, c, derived, args.check_periods, renorm):
            print("  " + line)

        print("\n== per-cell rate: one cell at a time, 500 periods, 128 substeps")
        en, om = grid(5, 5)
        # Ensembles of the harness's size for this CPU; ω rows of that many En cells (same
        # ranges; the rate compares with the 5 x 5 cells' as long as the classes mix alike).
        from gearsim.compute.ensemble import default_size

        size = default_size()
        en_e, om_e = grid(size, 5)
        cases = [
            ("numba, no λ₁", "cells", lambda: rate_numba(cell, c, en, om, 500, False, renorm)),
            ("numba, two-trajectory λ₁", "cells",
             lambda: rate_numba(cell, c, en, om, 500, True, renorm)),
            ("FMU fmpy, locate off", "cells", lambda: rate_fmu(fmu, en, om, 500, False, 0)),
            ("FMU fmpy, locate on", "cells", lambda: rate_fmu(fmu, en, om, 500, True, 0)),
            ("FMU fmpy, locate off, two-trajectory λ₁", "cells",
             lambda: rate_fmu(fmu, en, om, 500, False, 1)),
            ("FMU fmpy, locate on, variational λ₁", "cells",
             lambda: rate_fmu(fmu, en, om, 500, True, 2)),
            (f"FMU fmpy ensembles of {size}, locate on", "cells",
             lambda: rate_fmu_ensemble(fmu, en_e, om_e, 500, True, 0, size)),
            (f"FMU fmpy ensembles of {size}, locate on, variational λ₁", "cells",
             lambda: rate_fmu_ensemble(fmu, en_e, om_e, 500, True, 2, size)),
            ("numba, no λ₁", "defaults",
             lambda: rate_numba(cell, c, [0.3] * 5, [1.0] * 5, 500, False, renorm)),
            ("FMU fmpy, locate off", "defaults",
             lambda: rate_fmu(fmu, [0.3] * 5, [1.0] * 5, 500, False, 0)),
            ("FMU fmpy, locate on", "defaults",
             lambda: rate_fmu(fmu, [0.3] * 5, [1.0] * 5, 500, True, 0)),
        ]
        rates: dict[tuple[str, str], np.ndarray] = {}
        for _ in range(args.repeats):
            for label, where, fn in cases:
                r = fn()
                rates[label, where] = np.maximum(r, rates.get((label, where), 0.0))
    finally:
        fmu.close()
    base = {w: rates["numba, no λ₁", w] for w in ("cells", "defaults")}
    base_l = rates["numba, two-trajectory λ₁", "cells"]
    print(f"  {'what':<56}{'where':<10}{'periods/s':>11}{'/ numba':>9}{'/ numba λ₁':>12}"
          f"{'per CPU s':>11}{'/ numba':>9}{'/ numba λ₁':>12}")
    for (label, where), r in rates.items():
        cols = ""
        for j in (0, 1):
            vs_l = f"{r[j] / base_l[j]:>12.2f}" if where == "cells" else f"{'':>12}"
            cols += f"{r[j]:>11,.0f}{r[j] / base[where][j]:>9.2f}{vs_l}"
        print(f"  {label:<56}{where:<10}{cols}")
    print("  (cells: 5 x 5 centres of En 0.1-0.6 x ω 0.7-0.9, for the ensembles "
          f"{size} x 5; defaults: ω = 1, En = 0.3, 5 runs;"
          " per CPU s: periods per second of CPU time, less sensitive to other load)")
    if args.skip_plane:
        return 0

    print("\n== 20 x 20 plane En:0.1:0.6:20 x omega:0.7:0.9:20, 300 transient + 200 recorded")
    en, om = grid(20, 20)
    n = en.size
    direction = perturbation()
    best: dict[str, np.ndarray] = {}

    kept: dict[str, np.ndarray] = {}

    def numba_plane(key: str, lyapunov: bool) -> np.ndarray:
        out = np.empty((n, 200, 4))
        lam, ok = np.empty(n), np.zeros(n, dtype=np.bool_)
        t0 = clocks()
        plane(c, en, om, 300, 200, 128, lyapunov, renorm, direction, out, lam, ok)
        wall = clocks() - t0
        kept[key], kept[key + " lam"], kept[key + " ok"] = out.reshape(20, 20, 200, 4), lam, ok
        return wall

    def gear_plane(key: str, extra: list[str]) -> np.ndarray:
        wall, kept[key] = run_gear_plane(extra)
        return wall

    for _ in range(args.repeats):
        for key, fn in (
            ("numba", lambda: numba_plane("numba", False)),
            ("gear", lambda: gear_plane("gear", ["--lyapunov", "0", "--set",
                                                 "locate_contacts=false"])),
            ("gear cells", lambda: gear_plane("gear cells", [
                "--lyapunov", "0", "--set", "locate_contacts=false", "--ensemble", "1"])),
            ("numba λ₁", lambda: numba_plane("numba λ₁", True)),
            ("gear defaults", lambda: gear_plane("gear defaults", [])),
            ("gear defaults cells", lambda: gear_plane("gear defaults cells",
                                                       ["--ensemble", "1"])),
        ):
            s = fn()
            best[key] = np.minimum(s, best.get(key, math.inf))
    failed = int(n - kept["numba λ₁ ok"].sum())
    lam = kept["numba λ₁ lam"]
    # Same cells, same discretisation: the last samples the harness stored agree with numba's
    # on every cell that is not chaotic (there the two roundings part).
    theirs = kept["gear"]
    diff = np.nanmax(np.abs(kept["numba"][:, :, -theirs.shape[2]:, :] - theirs), axis=(2, 3))
    compile_s = t_import + t_cell + t_plane
    rows = [
        (f"numba, {args.threads} threads, no λ₁", best["numba"], None),
        ("gear plane --lyapunov 0 --set locate_contacts=false", best["gear"], best["numba"]),
        ("  the same, --ensemble 1 (cell by cell)", best["gear cells"], best["numba"]),
        (f"numba, {args.threads} threads, two-trajectory λ₁ (recorded window)",
         best["numba λ₁"], None),
        ("gear plane (defaults: variational λ₁, locate on)", best["gear defaults"],
         best["numba λ₁"]),
        ("  the same, --ensemble 1 (cell by cell)", best["gear defaults cells"],
         best["numba λ₁"]),
    ]
    print(f"  {'what':<62}{'wall s':>8}{'periods/s':>11}{'numba s / this':>16}"
          f"{'CPU s':>8}{'numba / this':>14}")
    for label, s, ref in rows:
        ratio = f"{ref[0] / s[0]:>16.2f}" if ref is not None else f"{'':>16}"
        cpu = f"{ref[1] / s[1]:>14.2f}" if ref is not None else f"{'':>14}"
        print(f"  {label:<62}{s[0]:>8.2f}{n * 500 / s[0]:>11,.0f}{ratio}{s[1]:>8.1f}{cpu}")
    cc = compile_clocks
    print(f"  numba times exclude its import and JIT compile ({compile_s:.1f} s wall, "
          f"{cc[1]:.1f} CPU s in all); with them the wall ratios are "
          f"{(best['numba'][0] + compile_s) / best['gear'][0]:.2f} and "
          f"{(best['numba λ₁'][0] + compile_s) / best['gear defaults'][0]:.2f}, the CPU "
          f"ratios {(best['numba'][1] + cc[1]) / best['gear'][1]:.2f} and "
          f"{(best['numba λ₁'][1] + cc[1]) / best['gear defaults'][1]:.2f}. gear plane: the "
          "command end to end, start-up included. Target: wall ratio ≥ 2.5. CPU s: of all "
          "threads and processes (on an idle machine wall ≈ CPU / 2 where both cores are busy)")
    print(f"  numba plane: {failed} cells diverged; λ₁ > 0.01 on "
          f"{int(np.sum(lam > 0.01))} of {n} cells. Its last {theirs.shape[2]} samples per cell "
          f"against those gear plane --lyapunov 0 stored: within 1e-6 on "
          f"{int(np.sum(diff <= 1e-6))} of {n} cells (median difference {np.median(diff):.1e}"
          + (f"; the others have numba λ₁ ≥ {np.min(lam[diff.ravel() > 1e-6]):+.4f})"
             if np.any(diff > 1e-6) else ")"))
    print(f"  load average at the end {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
