"""Curves of period doublings and folds in two parameters.

A located PD or fold point of a Period-k orbit (x*, a*) at b₀ is continued in the second
parameter b by solving, at each b, the minimally augmented system in z = (x, a)

    Pᵏ(x; a, b) − x = 0,      ψ(x; a, b) = 0,

with ψ = μ + 1 for the real multiplier μ of DPᵏ nearest −1 (PD) or μ − 1 for the one nearest
+1 (fold). Its Jacobian is [[DPᵏ − I, ∂Pᵏ/∂a], [∂ψ/∂x, ∂ψ/∂a]], the last row by forward
difference quotients of ψ (each a monodromy matrix at a shifted point). b advances in steps
with a secant predictor for z; a step whose Newton fails is halved, and the curve stops with the
reason below ``min_step`` (it turns back in b there, or the multiplier leaves the real axis).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Callable

import numpy as np

from .shooting import PoincareMap

__all__ = ["CurvePoint", "Curve", "trace_curve", "psi_value", "curve_rows"]


def psi_value(kind: str, monodromy: np.ndarray) -> tuple[float, complex]:
    """(ψ, μ): μ the multiplier nearest −1 (``PD``) or +1 (``fold``), ψ = Re μ ± 1."""
    mus = np.linalg.eigvals(monodromy)
    target = -1.0 if kind == "PD" else 1.0
    mu = complex(mus[int(np.argmin(np.abs(mus - target)))])
    return mu.real - target, mu


@dataclasses.dataclass
class CurvePoint:
    a: float
    b: float
    x: np.ndarray
    multiplier: complex
    residual: float
    iterations: int


@dataclasses.dataclass
class Curve:
    kind: str
    period: int
    points: list[CurvePoint]
    stop_reason: str = ""


def _solve(pm: PoincareMap, kind: str, pa: str, pb: str, x: np.ndarray, a: float, b: float,
           tol: float, max_iter: int) -> CurvePoint | None:
    z = np.append(x, a)
    n = pm.n
    for it in range(max_iter + 1):
        params = {pa: float(z[-1]), pb: b}
        try:
            px, m = pm.with_jacobian(z[:-1], params)
        except Exception:  # noqa: BLE001 - the FMU failed: too far off
            return None
        g = px - z[:-1]
        psi, mu = psi_value(kind, m)
        if not (np.all(np.isfinite(g)) and math.isfinite(psi)):
            return None
        res = max(float(np.max(np.abs(g))), abs(psi))
        if res <= tol:
            return CurvePoint(float(z[-1]), b, z[:-1].copy(), mu, res, it)
        if it == max_iter or abs(mu.imag) > 1e-6:
            return None
        ga = pm.parameter_derivative(z[:-1], params, pa)
        dpsi = np.empty(n + 1)
        for j in range(n + 1):
            h = pm.fd_step * 10 * (1.0 + abs(z[j]))
            zj = z.copy()
            zj[j] += h
            try:
                _, mj = pm.with_jacobian(zj[:-1], {pa: float(zj[-1]), pb: b})
            except Exception:  # noqa: BLE001
                return None
            dpsi[j] = (psi_value(kind, mj)[0] - psi) / h
        jac = np.zeros((n + 1, n + 1))
        jac[:n, :n] = m - np.eye(n)
        jac[:n, n] = ga
        jac[n] = dpsi
        try:
            dz = np.linalg.solve(jac, -np.append(g, psi))
        except np.linalg.LinAlgError:
            return None
        z = z + dz
    return None


def trace_curve(pm: PoincareMap, kind: str, pa: str, pb: str, x0: np.ndarray, a0: float,
                b0: float, b_end: float, *, steps: int = 20, tol: float = 1e-9,
                max_iter: int = 12, on_point: Callable | None = None,
                deadline: Callable[[], bool] | None = None) -> Curve:
    """Trace the ``kind`` (``PD`` or ``fold``) curve of ``pm``'s period from (x0, a0) at
    b = b0 to b_end in ``steps`` equal steps (halved where needed)."""
    curve = Curve(kind, pm.k, [])
    first = _solve(pm, kind, pa, pb, np.asarray(x0, float), a0, b0, tol, max_iter)
    if first is None:
        curve.stop_reason = f"the {kind} point at {pb} = {b0:g} does not solve the augmented system"
        return curve
    curve.points.append(first)
    if on_point is not None:
        on_point(curve, first)
    h0 = (b_end - b0) / steps
    h = h0
    min_step = abs(h0) * 1e-3
    while True:
        last = curve.points[-1]
        if (h > 0 and last.b >= b_end) or (h < 0 and last.b <= b_end):
            curve.stop_reason = f"reached {pb} = {b_end:g}"
            return curve
        if deadline is not None and deadline():
            curve.stop_reason = "time limit"
            return curve
        b = last.b + h
        if (h > 0 and b > b_end) or (h < 0 and b < b_end):
            b = b_end
        # Secant predictor from the last two points.
        if len(curve.points) >= 2:
            prev = curve.points[-2]
            f = (b - last.b) / (last.b - prev.b)
            x_pred = last.x + f * (last.x - prev.x)
            a_pred = last.a + f * (last.a - prev.a)
        else:
            x_pred, a_pred = last.x, last.a
        pt = _solve(pm, kind, pa, pb, x_pred, a_pred, b, tol, max_iter)
        if pt is None:
            h *= 0.5
            if abs(h) < min_step:
                curve.stop_reason = (f"no {kind} point found beyond {pb} = {last.b:.6g} "
                                     f"({pa} = {last.a:.6g}): the curve turns back in {pb} or "
                                     "its multiplier leaves the real axis")
                return curve
            continue
        curve.points.append(pt)
        if on_point is not None:
            on_point(curve, pt)
        if abs(h) < abs(h0) and pt.iterations <= 3:
            h = math.copysign(min(abs(h) * 2, abs(h0)), h0)


def curve_rows(curve: Curve, index: int) -> list[dict[str, Any]]:
    """Rows of ``curves.csv`` for one curve."""
    return [{"type": curve.kind, "x": p.a, "y": p.b, "curve": index, "period": curve.period,
             "multiplier_re": p.multiplier.real, "multiplier_im": p.multiplier.imag}
            for p in curve.points]
