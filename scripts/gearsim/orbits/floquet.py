"""Floquet stability of a plane's periodic cells (``gear plane --stability``): the block task
:func:`compute_block_stability`.

A cell classified Period-k ends, after its ``transient`` + ``record`` (+ the λ₁ extension's)
whole mesh periods from t = 0, on the Poincaré section φ ≡ 0 mod 2π (time excitation: the
phase is ωt), within the classifier's tolerance of its cycle. From that end state x₀ — the
complete oscillatory state, read from ``state[i]`` — Newton shooting on Pᵏ(x) = x
(:func:`gearsim.orbits.shooting.newton`, the Jacobian DPᵏ from the FMU's monodromy outputs)
finds the Period-k orbit itself, and the eigenvalues of DPᵏ there are its Floquet
multipliers. The cell is

- ``stable`` when every |μ| ≤ 1 + :data:`STABILITY_TOL`,
- ``unstable`` when some |μ| > 1 + :data:`STABILITY_TOL` (e.g. the symmetric Period-1 at the
  defaults: μ₁ = −1.17321, a flip across the symmetric subspace, which the trajectory of the
  cell never leaves),
- ``newton_failed`` when Newton does not converge from the end state (the detail says why),
  ``no_state`` when the end state could not be had; never silently ``stable``.

The tolerance. The multipliers come from the variational equations integrated beside the
trajectory (model.md §16; they agree with difference quotients of the map to about 10⁻⁶), and
a converged attracting orbit of this model can have multipliers just inside the circle (the
slow bearing mode: |μ| = 0.99939 at ω = 1.9, Eₙ = 1). 10⁻³ keeps rounding from flagging such
orbits; an orbit that leaves the circle by less than that grows by a factor 1000 only after
ln 1000/ln 1.001 ≈ 6900 periods, more than any cell's window, so no cell map could have seen
it either.

Where the end state comes from. On the cell path the cell's own instance holds it after the
cell (:func:`end_state`). A cell computed as an ensemble member has it only inside the
ensemble (whose scalar outputs are member 1's, and which refuses ``monodromy``): its
trajectory is integrated again on a single instance through the same doSteps
(:func:`rerun_end_state`), which gives the member's bits (members give the bits of single
instances), and its last Poincaré sample is compared with the member's to show it. The
shooting itself always runs on a separate single instance (``monodromy`` on), so the cells of
``--init continuation`` go on from their neighbours' states untouched. All of it happens in the
block's task: parallel, written with the block, kept by ``--resume``.
"""

from __future__ import annotations

import atexit
import math
import os
import time
from typing import Any, Mapping, Sequence

import numpy as np

from ..compute.cells import LLE_WARMUP, _record, _worker_fmu, compute_block, failure_message
from ..compute.grid import CLASS_CODE, Block
from ..compute.stability import STABILITY_CODE, STABILITY_TOL
from .shooting import NewtonFailure, PoincareMap, newton, state_layout

__all__ = ["check_stability", "end_state", "rerun_end_state", "block_stability",
           "compute_block_stability"]
#: Newton's tolerance on max|Pᵏ(x) − x| and its iteration limit from a cell's end state.
NEWTON_TOL = 1e-10
NEWTON_MAX_ITER = 20

#: Per-process cache of the shooting instances (FMU sha256 → GearFMU).
_SHOOTERS: dict[str, Any] = {}


def _close() -> None:
    while _SHOOTERS:
        _, g = _SHOOTERS.popitem()
        try:
            g.close()
        except Exception:  # noqa: BLE001 - best effort at process exit
            pass


atexit.register(_close)


def _shooter(spec, blob: bytes | None):
    from ..fmu import GearFMU, local_fmu

    g = _SHOOTERS.get(spec.fmu_sha256)
    if g is None:
        g = GearFMU(local_fmu(spec.fmu, spec.fmu_sha256, blob),
                    instance_name=f"stability{os.getpid()}", lyapunov=0, observe=spec.observe)
        _SHOOTERS[spec.fmu_sha256] = g
    return g


def check_stability(fmu_path, md, settings: Mapping[str, Any], corner: Mapping[str, Any],
                    *, tol: float = STABILITY_TOL) -> None:
    """Refuse (ValueError, one line naming ``--stability``) what the shooting cannot do:
    angle excitation (the section is not t = kT), ``energy_balance`` or a Lyapunov method set
    through ``--set`` (the FMU's monodromy excludes both), ensemble variables set through
    ``--set`` (the shooting runs single instances; ``--ensemble N`` is fine), an FMU without
    its complete state as start values, a tolerance outside [0, 1); then the FMU's own check of
    ``monodromy`` at one corner of the plane (``corner``)."""
    from ..settings import parse_value

    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0 <= tol < 1):
        raise ValueError(f"--stability-tol {tol!r}: a number in [0, 1) (|μ| > 1 + tol is "
                         "unstable)")
    names = {v.name: v for v in md.modelVariables}
    exc = str(settings.get("excitation", 1)).strip().lower()
    if exc not in ("1", "1.0", "time"):  # 1 time excitation, 2 angle excitation
        raise ValueError("--stability: needs time excitation (with excitation = angle the mesh "
                         "period follows the state, so k mesh periods from t = 0 are not a "
                         "Poincaré section and there is no monodromy); drop --set excitation "
                         "or --stability")
    if "energy_balance" in settings and parse_value(settings["energy_balance"], "Boolean"):
        raise ValueError("--stability: not with --set energy_balance=true (the FMU's monodromy "
                         "and the energy balance use the same state slots)")
    if "lyapunov" in settings:
        raise ValueError("--stability: not with --set lyapunov (use --lyapunov; the shooting "
                         "needs lyapunov = 0 on its own instance)")
    for key in settings:
        if key == "ensemble_size" or key.startswith("member_"):
            raise ValueError(f"--stability: not with --set {key} (the Newton shooting runs a "
                             "single instance per periodic cell; an ensemble has no monodromy "
                             "and its state is member 1's); use --ensemble N for the cells")
    if "state[1]" not in names and not ("x" in names and "x_rate" in names
                                        and "delta13" not in names):
        raise ValueError(f"--stability: {md.modelName} does not expose its complete "
                         "oscillatory state (state[i]) as start values; shooting needs it")
    from ..fmu import GearFMU

    with GearFMU(fmu_path, instance_name="stability-check", lyapunov=0) as g:
        s = {**settings, **corner}
        if "monodromy" in g.variables:
            s["monodromy"] = True
        try:
            g.reset(s)
            g.advance(1)
        except Exception as e:  # noqa: BLE001 - the FMU's own refusal, one line
            raise ValueError(f"--stability: the FMU refuses its monodromy with these settings: "
                             f"{failure_message(e)}") from None


def _state_vrs(g) -> list[int]:
    return [g.vr(n) for n in state_layout(g).names]


def end_state(g) -> np.ndarray:
    """The complete oscillatory state of instance ``g`` now."""
    return np.array(g.slave.getReal(_state_vrs(g)), dtype=float)


def rerun_end_state(g, spec, values: Mapping[str, Any], settings: Mapping[str, Any],
                    warmup: int) -> tuple[np.ndarray, np.ndarray]:
    """(end state, last Poincaré sample) of the cell at ``values`` integrated again on the
    single instance ``g`` (``lyapunov`` off: the trajectory does not depend on it) through
    the doSteps of :func:`gearsim.compute.cells._run_cell` for a periodic cell."""
    g.reset({**settings, **values})
    warm = min(warmup, spec.transient)
    g.advance(spec.transient - warm)
    g.advance(warm)
    first = spec.record // 2
    rest = spec.record - first
    w2 = min(warmup, rest - 1)
    _record(g, first)
    _record(g, w2)
    tail = _record(g, rest - w2)
    return end_state(g), np.asarray(tail[-1], dtype=float)


def _shoot(g, spec, values: Mapping[str, Any], settings: Mapping[str, Any], k: int,
           x0: np.ndarray, tol: float) -> tuple[int, float, complex, int, float, str]:
    """(code, max |μ|, μ₁, iterations, residual, detail) of the Period-k orbit near ``x0``."""
    pmap = PoincareMap(g, {**settings, **values}, k)
    try:
        orbit = newton(pmap, x0, None, tol=NEWTON_TOL, max_iter=NEWTON_MAX_ITER)
    except NewtonFailure as e:
        return (STABILITY_CODE["newton_failed"], math.nan, complex(math.nan, math.nan),
                e.iterations, e.residual, f"Period-{k}: {e}")
    except Exception as e:  # noqa: BLE001 - a failed map call: flagged, not silent
        return (STABILITY_CODE["newton_failed"], math.nan, complex(math.nan, math.nan), 0,
                math.nan, f"Period-{k}: the map failed: {failure_message(e)}")
    mu = orbit.multipliers
    top = float(np.max(np.abs(mu)))
    code = STABILITY_CODE["unstable" if top > 1.0 + tol else "stable"]
    lead = complex(mu[0])
    shift = float(np.max(np.abs(orbit.x - x0)))
    detail = (f"Period-{k} orbit: {orbit.iterations} Newton iterations, residual "
              f"{orbit.residual:.1e}, {shift:.1e} from the cell's end state; μ₁ = "
              + (f"{lead.real:+.6g}" if abs(lead.imag) < 1e-12 else
                 f"{lead.real:+.6g}{lead.imag:+.6g}i")
              + f", max |μ| = {top:.6g}")
    return code, top, lead, orbit.iterations, orbit.residual, detail


def block_stability(spec, blob: bytes | None, cells: Sequence[tuple[int, int]],
                    cell_values, codes: np.ndarray, period: np.ndarray,
                    ends: Mapping[int, np.ndarray], samples: np.ndarray, warmup: int,
                    rerun_fmu) -> dict[str, np.ndarray]:
    """The stability entries of a block's result (arrays in the block's cell order):
    ``stability`` (codes of :data:`STABILITY_NAMES`), ``max_multiplier`` (max |μ|, NaN
    where none), ``multiplier_re``, ``multiplier_im`` (the leading multiplier μ₁),
    ``newton_iterations``, ``stability_detail`` and ``stability_seconds``. ``ends``: the end
    states the cell path read (cell index → state); the other periodic cells are integrated
    again on ``rerun_fmu()`` (a single instance)."""
    n = len(cells)
    stab = np.zeros(n, dtype=np.int8)
    top = np.full(n, np.nan)
    mre = np.full(n, np.nan)
    mim = np.full(n, np.nan)
    iters = np.zeros(n, dtype=np.int16)
    detail = [""] * n
    secs = np.zeros(n)
    settings = dict(spec.settings)
    tol = float(getattr(spec, "stability_tol", STABILITY_TOL))
    for k in range(n):
        if int(codes[k]) != CLASS_CODE["P"] or int(period[k]) < 1:
            continue
        t0 = time.perf_counter()
        values = cell_values(k)
        note = ""
        x0 = ends.get(k)
        if x0 is None:
            try:
                x0, last = rerun_end_state(rerun_fmu(), spec, values, settings, warmup)
            except Exception as e:  # noqa: BLE001 - flagged, not silent
                stab[k] = STABILITY_CODE["no_state"]
                detail[k] = f"the end state could not be integrated again: {failure_message(e)}"
                secs[k] = time.perf_counter() - t0
                continue
            member = samples[k, -1, :len(last)]
            if not np.array_equal(member, last[:len(member)]):
                note = (f" (the single-instance rerun's last sample differs from the member's "
                        f"by {float(np.max(np.abs(member - last[:len(member)]))):.1e})")
        code, mu_max, lead, its, _res, text = _shoot(_shooter(spec, blob), spec, values,
                                                      settings, int(period[k]), x0, tol)
        stab[k], top[k], mre[k], mim[k], iters[k] = code, mu_max, lead.real, lead.imag, its
        detail[k] = text + note
        secs[k] = time.perf_counter() - t0
    return {"stability": stab, "max_multiplier": top, "multiplier_re": mre,
            "multiplier_im": mim, "newton_iterations": iters,
            "stability_detail": np.array(detail, dtype=str), "stability_seconds": secs}



def compute_block_stability(spec, block: Block, blob: bytes | None = None) -> dict[str, Any]:
    """:func:`gearsim.compute.cells.compute_block` and the Floquet stability of the block's
    periodic cells (:func:`block_stability`): the block task of a ``--stability`` plane."""
    ends: dict[int, np.ndarray] = {}

    def keep_end(k: int, g) -> None:
        try:
            ends[k] = end_state(g)
        except Exception:  # noqa: BLE001 - not the cell's failure: integrated again instead
            pass

    res = compute_block(spec, block, blob, on_periodic=keep_end)
    cells = block.cells()
    res.update(block_stability(
        spec, blob, cells, lambda k: spec.cell_values(cells[k][1], cells[k][0]), res["class"],
        res["period"], ends, res["samples"], LLE_WARMUP,
        lambda: _worker_fmu(spec, blob, lyapunov=0)))
    return res
