"""Cells of a plane (or values of a fresh-start sweep) as the members of FMU ensembles.

An FMU with an ensemble surface (CombiningGear: ``ensemble_size``, the override slots
``member_vr[j]`` / ``member_value[k,j]``, the per-member recorder, status and λ₁ sums; README
"The FMU's contract" → Ensembles) integrates up to 64 members in lockstep in the lanes of the
CPU's vector unit, member k giving the bits a single instance with the same values and the same
communication steps gives. :func:`run_members` drives such an ensemble through the schedule of
doSteps that :func:`gearsim.compute.cells._run_cell` follows for one cell, so every member's
samples, λ₁ and class are those of the cell computed alone, bit for bit:

- the communication steps are counted in mesh periods of the ensemble's ``mesh_period`` (that
  of member 1), so the members of one ensemble must share the mesh period (:func:`period_axes`
  tells which axes change it; cells are grouped by their values);
- the recorder of a member holds the last 16 samples of a step, so recorded windows go in
  doSteps of at most :data:`MEMBER_CAPACITY` periods (the cell path does the same);
- ``lyapunov`` is switched for all members at once: where the cell path switches it on for
  one cell, the ensemble switches it on for every member, and the exponent of a member that
  would not have had it on is not used (the reference trajectory, hence every sample, is the
  same whether the perturbation is on or off). A member that needs λ₁ over a further window
  (a quasi-periodic sequence whose first half looked periodic) restarts it as the cell path
  does (off, then on: a fresh perturbation);
- a member that diverges stops alone (``ensemble_status[k]`` = 1): its cell fails with the
  FMU's message, the others go on.

Where an ensemble cannot serve (no ensemble surface, adaptive steps, the energy balance,
angle excitation, an axis that is not a Real parameter or input, values outside the axis'
range, options that need per-cell resets), :func:`reason_not` says why and the caller uses the
cell-by-cell path.
"""

from __future__ import annotations

import math
import os
from typing import Any, Callable, Mapping, Sequence

import numpy as np

#: Poincaré samples of a member readable after one doStep (``ensemble_poincare_*[k,i]``).
MEMBER_CAPACITY = 16
#: The largest ``ensemble_size``.
MAX_MEMBERS = 64
#: Members per SIMD lane that :func:`default_size` asks for (several registers' worth per
#: doStep spread the Python cost of a step over more cell-periods).
LANE_MULTIPLE = 8
#: Variables an override slot may not name (README: shared by all members).
_SHARED = ("tolerance", "lyapunov_d0")


def lanes() -> int:
    """f64 lanes of the vector unit the FMU's ensembles run on on this CPU
    (``Unit::for_ensembles`` in src/simd.rs, the widest): 8 with AVX-512 (F, DQ and VL), 4
    with AVX2, else 1 (read from /proc/cpuinfo; 4 where it cannot be read)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("flags"):
                    flags = set(line.split(":", 1)[1].split())
                    if {"avx512f", "avx512dq", "avx512vl"} <= flags:
                        return 8
                    return 4 if "avx2" in flags else 1
    except OSError:
        pass
    return 4


def default_size() -> int:
    """The ``ensemble_size`` the harness asks for: :data:`LANE_MULTIPLE` members per lane of
    the unit the ensembles run on, at most :data:`MAX_MEMBERS` (64 on AVX-512, 32 on AVX2, 8
    on the baseline). ``GEARSIM_ENSEMBLE`` overrides it (1: no ensembles)."""
    text = os.environ.get("GEARSIM_ENSEMBLE")
    if text:
        return max(1, min(MAX_MEMBERS, int(text)))
    return min(MAX_MEMBERS, LANE_MULTIPLE * lanes())


def has_ensembles(fmu) -> bool:
    """True if the FMU (a :class:`gearsim.fmu.GearFMU`) has the ensemble surface."""
    v = fmu.variables
    return all(n in v for n in ("ensemble_size", "member_vr[1]", "member_value[1,1]",
                                "ensemble_status[1]", "ensemble_poincare_count[1]",
                                "ensemble_lyapunov_sum[1]", "ensemble_lyapunov_time[1]"))


def _truthy(value: Any) -> bool:
    from ..settings import parse_value

    return bool(parse_value(value, "Boolean"))


def _time_excitation(value: Any) -> bool:
    """Whether an ``excitation`` value is time excitation (1, the default; 2 is angle)."""
    text = str(value).strip().lower()
    if text == "time":
        return True
    try:
        return float(text) == 1.0
    except ValueError:
        return False


def reason_not(fmu, axes: Sequence[str], settings: Mapping[str, Any], lyapunov: int,
               switchable: bool) -> str | None:
    """Why cells with per-cell values of ``axes`` and the common ``settings`` cannot be members
    of an ensemble of ``fmu`` (None if they can)."""
    if not has_ensembles(fmu):
        return f"{fmu.path.name} has no ensembles"
    if not fmu.has_recorder:
        return "no Poincaré recorder for the observed variable"
    for name in ("ensemble_size",) + tuple(n for n in settings if n.startswith("member_")):
        if name in settings:
            return f"{name} is set"
    if "adaptive" in settings and _truthy(settings["adaptive"]):
        return "adaptive steps"
    if "energy_balance" in settings and _truthy(settings["energy_balance"]):
        return "the energy balance"
    if "record_poincare" in settings and not _truthy(settings["record_poincare"]):
        return "record_poincare is off"
    if "excitation" in settings and not _time_excitation(settings["excitation"]):
        return "angle excitation (the mesh period follows each member's state)"
    if lyapunov and not switchable:
        return "lyapunov is not tunable"
    if len(axes) > 4:
        return "more than four per-member variables"
    columns = [c for c in fmu.columns if c is not None]
    for c in columns:
        if f"ensemble_poincare_{c}[1,1]" not in fmu.variables:
            return f"no per-member recorder of {c}"
    for name in axes:
        v = fmu.variables.get(name)
        if v is None or v.type != "Real" or name in _SHARED or not (
                v.causality == "input" or v.causality == "parameter"):
            return f"{name} is not a Real parameter or input an ensemble member can override"
    return None


def in_range(fmu, name: str, value: float) -> bool:
    """True if ``value`` lies in the declared range of ``name`` (the FMU refuses a member value
    outside it for the whole ensemble; such a cell runs alone and fails as it always did)."""
    v = fmu.variables[name]
    lo = float(v.min) if v.min is not None else -math.inf
    hi = float(v.max) if v.max is not None else math.inf
    return lo <= value <= hi


def period_axes(fmu, settings: Mapping[str, Any], axes: Mapping[str, Sequence[float]]
                ) -> tuple[str, ...]:
    """The names in ``axes`` whose value changes the FMU's ``mesh_period`` at ``settings``
    (probed at each axis' first and last value with the others at their first)."""
    base = {name: float(vals[0]) for name, vals in axes.items()}
    fmu.reset({**settings, **base})
    t0 = fmu.mesh_period()
    out = []
    for name, vals in axes.items():
        if len(vals) < 2:
            continue
        fmu.reset({**settings, **base, name: float(vals[-1])})
        if fmu.mesh_period() != t0:
            out.append(name)
    return tuple(out)


class _Vrs:
    """Value references of an ensemble's per-member outputs (cached per FMU instance)."""

    def __init__(self, fmu) -> None:
        vr = fmu.vr
        self.columns = [c for c in fmu.columns if c is not None]
        self.col_idx = [i for i, c in enumerate(fmu.columns) if c is not None]
        self.ncols = len(fmu.columns)
        self.status = [vr(f"ensemble_status[{k}]") for k in range(1, MAX_MEMBERS + 1)]
        self.count = [vr(f"ensemble_poincare_count[{k}]") for k in range(1, MAX_MEMBERS + 1)]
        self.lsum = [vr(f"ensemble_lyapunov_sum[{k}]") for k in range(1, MAX_MEMBERS + 1)]
        self.ltime = [vr(f"ensemble_lyapunov_time[{k}]") for k in range(1, MAX_MEMBERS + 1)]
        # samples[c, k, i]: column c, member k, sample i (all from 0).
        self.samples = np.array(
            [[[vr(f"ensemble_poincare_{c}[{k},{i}]") for i in range(1, MEMBER_CAPACITY + 1)]
              for k in range(1, MAX_MEMBERS + 1)] for c in self.columns], dtype=np.int64)
        self._readers: dict[tuple[str, int, int], Callable[[], np.ndarray]] = {}

    def _reader(self, fmu, key: tuple[str, int, int], vrs: Callable[[], list[int]],
                kind: str) -> Callable[[], np.ndarray]:
        got = self._readers.get(key)
        if got is None or got.slave is not fmu.slave:  # type: ignore[attr-defined]
            got = self._readers[key] = fmu.reader(vrs(), kind)
        return got

    def read_samples(self, fmu, n: int, c: int) -> np.ndarray:
        """The first ``c`` samples of members 1..n of every column, shape (columns, n, c)
        (the reader's array: valid until the next read)."""
        vals = self._reader(fmu, ("samples", n, c),
                            lambda: self.samples[:, :n, :c].ravel().tolist(), "Real")()
        return vals.reshape(len(self.columns), n, c)

    def read_status(self, fmu, n: int) -> np.ndarray:
        """``ensemble_status[k]`` then ``ensemble_poincare_count[k]`` of members 1..n."""
        return self._reader(fmu, ("status", n, 0),
                            lambda: self.status[:n] + self.count[:n], "Integer")()


def _vrs(fmu) -> _Vrs:
    got = getattr(fmu, "_ensemble_vrs", None)
    if got is None:
        got = _Vrs(fmu)
        fmu._ensemble_vrs = got
    return got


def _num(x: float) -> str:
    """A float as the FMU writes it (the shortest text that reads back; no ".0")."""
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


class _Reasons:
    """Collects the FMU's "ensemble member k stopped …: REASON" warnings of one instance (a
    listener of the process's FMI log, which keeps only the last few messages itself)."""

    MARK = "the other members go on: "

    def __init__(self, instance: str) -> None:
        self.instance = instance
        self.got: dict[int, str] = {}

    def __call__(self, instance: str, status: int, category: str, text: str) -> None:
        if instance != self.instance or self.MARK not in text:
            return
        head, _, reason = text.partition(self.MARK)
        word = head.split("ensemble member ", 1)[-1].split(" ", 1)[0]
        if word.isdigit():
            self.got[int(word)] = reason.strip()


def _reasons(fmu) -> _Reasons:
    got = getattr(fmu, "_ensemble_reasons", None)
    if got is None:
        got = _Reasons(fmu.instance_name)
        fmu._log.listen(got)
        fmu._ensemble_reasons = got
    return got


class Ensemble:
    """One running ensemble of ``n`` members on a :class:`gearsim.fmu.GearFMU`, driven in
    whole mesh periods; a member that stops is marked failed with the FMU's reason."""

    def __init__(self, fmu, settings: Mapping[str, Any], axes: Sequence[str],
                 values: Sequence[Sequence[float]]) -> None:
        self.fmu = fmu
        self.n = n = len(values)
        self.vrs = _vrs(fmu)
        start: dict[str, Any] = {**settings, "ensemble_size": n}
        for j, name in enumerate(axes, 1):
            start[f"member_vr[{j}]"] = fmu.vr(name)
        for k, vals in enumerate(values, 1):
            for j, x in enumerate(vals, 1):
                start[f"member_value[{k},{j}]"] = float(x)
        self.reasons = _reasons(fmu)
        fmu.reset(start)
        self.reasons.got.clear()
        # The reasons of stopped members are logged under logStatusWarning.
        fmu.slave.setDebugLogging(True, ["logStatusWarning"])
        #: None while member k runs (and its cell still needs it), else the failure message.
        self.failed: list[str | None] = [None] * n
        #: Members whose results are still wanted (a done member's stop is not a failure).
        self.wanted = [True] * n

    def alive(self) -> list[int]:
        return [k for k in range(self.n) if self.failed[k] is None and self.wanted[k]]

    def _step(self, periods: int) -> list[int]:
        """One doStep of ``periods`` mesh periods; returns the members' sample counts."""
        g = self.fmu
        t = g.time
        try:
            g.advance(periods)
        except Exception as exc:  # noqa: BLE001 - the step failed for every member
            from .cells import failure_message

            msg = failure_message(exc)
            for k in self.alive():
                self.failed[k] = msg
            return [0] * self.n
        ints = self.vrs.read_status(g, self.n).tolist()
        status, counts = ints[:self.n], ints[self.n:]
        if any(status):
            reasons = self.reasons.got
            g._log.clear(g.instance_name)
            h = g.time - t
            for k in range(self.n):
                if status[k] and self.failed[k] is None and self.wanted[k]:
                    reason = reasons.get(k + 1, "the member stopped (no reason logged)")
                    self.failed[k] = (f"ensemble member {k + 1} of {self.n}: fmi2DoStep from "
                                      f"t = {_num(t)} s with h = {_num(h)} s failed: {reason}")
        return list(counts)

    def advance(self, periods: int) -> None:
        """Integrate ``periods`` mesh periods in doSteps of at most the recorder's capacity
        (as :meth:`gearsim.fmu.GearFMU.advance`)."""
        periods = int(periods)
        cap = self.fmu.recorder_capacity
        while periods > 0 and self.alive():
            c = min(periods, cap)
            self._step(c)
            periods -= c

    def record(self, periods: int) -> np.ndarray:
        """``periods`` Poincaré samples of every member, shape (n, periods, columns), in doSteps
        of at most :data:`MEMBER_CAPACITY` periods (NaN for failed members)."""
        periods = int(periods)
        v = self.vrs
        out = np.full((self.n, periods, v.ncols), np.nan)
        pos = 0
        while pos < periods and self.alive():
            c = min(periods - pos, MEMBER_CAPACITY)
            counts = self._step(c)
            alive = self.alive()
            for k in alive:
                if counts[k] != c:
                    self.failed[k] = (f"GearFMU: the recorder of ensemble member {k + 1} took "
                                      f"{counts[k]} samples in a doStep of {c} mesh periods "
                                      f"at t = {self.fmu.time:.9g} s (expected {c})")
            if alive:
                block = v.read_samples(self.fmu, self.n, c)
                out[:, pos:pos + c, v.col_idx] = block.transpose(1, 2, 0)
            pos += c
        return out

    def marks(self) -> list[tuple[float, float]]:
        """(``ensemble_lyapunov_sum[k]``, ``ensemble_lyapunov_time[k]``) of every member."""
        v = self.vrs
        vals = self.fmu.slave.getReal(v.lsum[:self.n] + v.ltime[:self.n])
        return list(zip(vals[:self.n], vals[self.n:]))

    def set_lyapunov(self, code: int) -> None:
        self.fmu.set("lyapunov", int(code))


def run_members(fmu, spec, axes: Sequence[str], values: Sequence[Sequence[float]],
                settings: Mapping[str, Any], classify: Callable, warmup: int) -> list[Any]:
    """Simulate the cells with per-cell ``values`` of ``axes`` as one ensemble, following the
    schedule of :func:`gearsim.compute.cells._run_cell` (fixed initial state, ``lyapunov``
    tunable); returns per cell (samples, λ₁, window in mesh periods, classification) or the
    failure message (str). Raises only if the ensemble cannot be set up (the caller then runs
    the cells one by one)."""
    opts = dict(eps1=spec.eps1, eps2=spec.eps2, kmax=spec.kmax)
    ens = Ensemble(fmu, settings, axes, values)
    n = ens.n
    lyap = spec.lyapunov
    mode = spec.lyapunov_cells if lyap else "fixed"
    state = {"on": False}

    def turn(value: bool) -> None:
        if lyap and value != state["on"]:
            ens.set_lyapunov(lyap if value else 0)
            state["on"] = value

    def guarded(k: int, f: Callable):
        """f() for member k; a failure of the classification fails that cell only."""
        try:
            return f()
        except Exception as exc:  # noqa: BLE001 - as a cell of the cell path
            from .cells import failure_message

            ens.failed[k] = failure_message(exc)
            return None

    warm = min(warmup, spec.transient)
    ens.advance(spec.transient - warm)
    turn(mode == "all")
    ens.advance(warm)
    first = spec.record // 2
    rest = spec.record - first
    w2 = min(warmup, rest - 1)
    m_start = ens.marks()
    head = ens.record(first)
    on = [mode == "all"] * n
    if mode == "aperiodic":
        for k in ens.alive():
            c = guarded(k, lambda k=k: classify(head[k], None, **opts))
            on[k] = c is not None and c.cls != "P"
        if any(on[k] for k in ens.alive()):
            turn(True)
    mid = ens.record(w2)
    m_mid = ens.marks()
    tail = ens.record(rest - w2)
    m_end = ens.marks()
    samples = np.concatenate([head, mid, tail], axis=1)
    lam = [math.nan] * n
    t_win: list[float | None] = [None] * n
    window = [0] * n
    for k in ens.alive():
        if mode in ("all", "fixed"):
            lam[k], t_win[k] = _rate(m_start[k], m_end[k]) if lyap else (math.nan, None)
            window[k] = spec.record
        else:
            lam[k], t_win[k] = _rate(m_mid[k], m_end[k]) if on[k] else (math.nan, None)
            window[k] = rest - w2
    if mode == "aperiodic":
        extend = []
        for k in ens.alive():
            if not on[k]:
                c = guarded(k, lambda k=k: classify(samples[k], None, **opts))
                if c is not None and c.cls == "QP":
                    extend.append(k)
        if extend:
            # As the cell path: λ₁ restarted (a fresh perturbation) over as many further
            # periods; only these members are still wanted.
            for k in range(n):
                ens.wanted[k] = k in extend
            turn(False)
            turn(True)
            ens.advance(w2)
            m_mid2 = ens.marks()
            ens.advance(rest - w2)
            m_end2 = ens.marks()
            for k in extend:
                if ens.failed[k] is None:
                    lam[k], t_win[k] = _rate(m_mid2[k], m_end2[k])
            for k in range(n):
                ens.wanted[k] = True
    out: list[Any] = []
    for k in range(n):
        if ens.failed[k] is not None:
            out.append(ens.failed[k])
            continue
        known = math.isfinite(lam[k])
        result = guarded(k, lambda k=k: classify(
            samples[k], lam[k] if known else None, lle_time=t_win[k] if known else None,
            **opts))
        if result is None:
            out.append(ens.failed[k])
        else:
            out.append((samples[k], lam[k], window[k] if known else 0, result))
    return out


def _rate(m0: tuple[float, float], m1: tuple[float, float]) -> tuple[float, float | None]:
    """λ₁ = Δsum/Δtime between two marks and the window Δtime (NaN, None if empty)."""
    dt = m1[1] - m0[1]
    return ((m1[0] - m0[0]) / dt, dt) if dt > 0 else (math.nan, None)
