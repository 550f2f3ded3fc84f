"""Newton shooting for Period-k orbits of the Poincaré map, through the FMU.

The Poincaré section is φ ≡ 0 (mod 2π) of the mesh phase, where every reset of the FMU starts
(time excitation: the phase is 0 at t = 0 and the mesh period is fixed by ω). A point x of the
section is the oscillatory state (CombiningGear: the 22 states X, Δ13, Δ23, X′, Δ13′, Δ23′;
SpurGearPair: x, x′), and the map Pᵏ is evaluated as

    reset → start values x (and the parameters) → initialize → doStep k mesh periods → read x

so Pᵏ is exactly the FMU's own trajectory, integrator and contact location included. Its
Jacobian DPᵏ (the monodromy matrix of the k periods) comes from the FMU's variational
equations when the FMU has them (Boolean parameter ``monodromy``, outputs ``monodromy[i,j]``,
∂xᵢ(end)/∂xⱼ(start) of each doStep), otherwise from central difference quotients of Pᵏ.
A Period-k orbit is a zero of G(x) = Pᵏ(x) − x, found by damped Newton; its Floquet
multipliers are the eigenvalues of DPᵏ.

The dead zone makes the vector field continuous with a jump in its Jacobian at Δ = ±b, so
Pᵏ is continuous and piecewise smooth; away from grazing it is smooth, and at a transversal
crossing the saltation matrix is the identity (the field is continuous), so DPᵏ is the
product of the smooth pieces. Near a grazing orbit the map is still C¹ (the correction is of
order d^{3/2} in the distance d to grazing, for a field whose Jacobian jumps), so Newton keeps
converging there, only the multipliers change at a rate that is unbounded at the grazing point.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Mapping, Sequence

import numpy as np

from ..fmu import GearFMU

__all__ = ["StateLayout", "state_layout", "MissingState", "NewtonFailure", "PoincareMap",
           "Orbit", "newton", "sorted_multipliers", "OrbitPath", "orbit_path"]


class MissingState(RuntimeError):
    """The FMU does not expose the complete oscillatory state as start values and outputs."""


class NewtonFailure(RuntimeError):
    """Newton did not converge: ``residual`` (max-norm of Pᵏ(x) − x) reached after
    ``iterations`` iterations, ``x`` the last iterate, ``why`` what stopped it."""

    def __init__(self, why: str, residual: float, iterations: int, x: np.ndarray,
                 tol: float) -> None:
        self.why, self.residual, self.iterations, self.x, self.tol = \
            why, residual, iterations, x, tol
        super().__init__(f"Newton did not converge ({why}): residual |Pᵏ(x) − x| = "
                         f"{residual:.3e} after {iterations} iterations (tolerance {tol:.1e})")


@dataclasses.dataclass(frozen=True)
class StateLayout:
    """Where a model's state lives in the FMU: ``names`` the variables that are both start
    values and outputs, together the complete oscillatory state (``labels``: their names in
    the model's notation); ``contacts`` the mesh deflections with their backlash boundaries at
    ±``backlash`` (a parameter name, or a number in the deflections' unit); ``observe`` the
    state reported as y and y_rate (the Poincaré plots' Δ13 and Δ13′)."""

    names: tuple[str, ...]
    labels: tuple[str, ...]
    contacts: tuple[str, ...]
    backlash: str | float
    observe: tuple[str, str]
    full: bool = True

    @property
    def observe_label(self) -> str:
        """The observed state's name in the model's notation (``delta13``, ``x``)."""
        o = self.observe[0]
        return self.labels[self.names.index(o)] if o in self.names else o


#: CombiningGear's 22 oscillatory states (model.md §7, the order of src/model/dynamics.rs).
GEAR_STATES = ("x1", "y1", "zb1", "x2", "y2", "zb2", "x3", "y3", "zb3", "delta13", "delta23",
               "x1_rate", "y1_rate", "zb1_rate", "x2_rate", "y2_rate", "zb2_rate", "x3_rate",
               "y3_rate", "zb3_rate", "delta13_rate", "delta23_rate")


def state_layout(g: GearFMU) -> StateLayout:
    """The state layout of the FMU ``g`` (:class:`StateLayout`): the vector ``state[i]`` when
    the FMU has one, else SpurGearPair's ``x``, ``x_rate``; CombiningGear without
    ``state[i]`` exposes only Δ13, Δ13′, Δ23, Δ23′ as start values (``full`` false)."""
    v = g.variables
    if "state[1]" in v:
        n = 0
        while f"state[{n + 1}]" in v:
            n += 1
        names = tuple(f"state[{i}]" for i in range(1, n + 1))
        if "delta13" in v:
            labels = GEAR_STATES if n == len(GEAR_STATES) else names
            observe = (names[labels.index("delta13")], names[labels.index("delta13_rate")]) \
                if labels is GEAR_STATES else ("delta13", "delta13_rate")
            return StateLayout(names, labels, ("delta13", "delta23"), "b", observe)
        labels = ("x", "x_rate") if n == 2 and "x" in v else names
        return StateLayout(names, labels, ("x",) if "x" in v else (), 1.0, (names[0], names[1]))
    if "x" in v and "x_rate" in v and "delta13" not in v:
        return StateLayout(("x", "x_rate"), ("x", "x_rate"), ("x",), 1.0, ("x", "x_rate"))
    if "delta13" in v:
        names = ("delta13", "delta13_rate", "delta23", "delta23_rate")
        return StateLayout(names, names, ("delta13", "delta23"), "b",
                           ("delta13", "delta13_rate"), full=False)
    raise MissingState(f"{g.path.name}: no known state variables (state[i], x or delta13)")


def sorted_multipliers(m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The eigenvalues of ``m`` by decreasing modulus (ties: larger real part first) and the
    matching eigenvectors (columns, unit length, the largest component real and positive)."""
    w, v = np.linalg.eig(m)
    order = sorted(range(len(w)), key=lambda i: (-abs(w[i]), -w[i].real, -w[i].imag))
    w, v = w[order], v[:, order]
    for j in range(v.shape[1]):
        c = v[:, j]
        big = c[np.argmax(np.abs(c))]
        v[:, j] = c / np.linalg.norm(c) * (abs(big) / big if big != 0 else 1.0)
    return w, v


class PoincareMap:
    """Pᵏ at parameters through one FMU instance.

    ``PoincareMap(g, settings, period, jacobian="auto", fd_step=1e-6)``: ``g`` a
    :class:`gearsim.fmu.GearFMU`, ``settings`` applied before initialization at every
    evaluation (then the parameters of the call, then the start state), ``period`` k. ``jacobian``:
    ``"fmu"`` (the FMU's monodromy outputs), ``"central"`` (2n + 0 extra maps) or ``"auto"``
    (the FMU's when it has them). ``fd_step``: the relative step of the difference quotients,
    h = fd_step·(1 + |xᵢ|).
    """

    def __init__(self, g: GearFMU, settings: Mapping[str, Any] | None, period: int, *,
                 jacobian: str = "auto", fd_step: float = 1e-6,
                 layout: StateLayout | None = None) -> None:
        self.g = g
        self.base = dict(settings or {})
        self.k = int(period)
        if self.k < 1:
            raise ValueError(f"period {period}: a whole number ≥ 1")
        self.layout = layout or state_layout(g)
        if not self.layout.full:
            raise MissingState(
                f"{g.path.name} exposes only {', '.join(self.layout.names)} of its "
                "oscillatory state as start values; shooting needs the complete state "
                "(an FMU with state[i])")
        self.names = self.layout.names
        self.n = len(self.names)
        self._vrs = [g.vr(nm) for nm in self.names]
        self.has_monodromy = "monodromy" in g.variables and "monodromy[1,1]" in g.variables
        if jacobian == "auto":
            jacobian = "fmu" if self.has_monodromy else "central"
        if jacobian not in ("fmu", "central"):
            raise ValueError(f"jacobian {jacobian!r}: auto, fmu or central")
        if jacobian == "fmu" and not self.has_monodromy:
            raise MissingState(f"{g.path.name} has no monodromy outputs (use central)")
        self.jacobian = jacobian
        if self.has_monodromy:
            self._mono_vrs = [g.vr(f"monodromy[{i},{j}]") for i in range(1, self.n + 1)
                              for j in range(1, self.n + 1)]
        self.fd_step = float(fd_step)
        #: Map evaluations so far (k mesh periods each).
        self.evaluations = 0
        # The largest doStep the FMU's recorder takes (or GearFMU's chunk).
        self._chunk = g.recorder_capacity if g.has_recorder else g.chunk

    # -- evaluation -------------------------------------------------------------------------

    def start(self, x: Sequence[float], params: Mapping[str, Any] | None = None, *,
              monodromy: bool = False) -> None:
        """Reset the FMU to the section point ``x`` at ``params`` (t = 0, φ = 0)."""
        s = {**self.base, **dict(params or {})}
        if self.has_monodromy:
            s["monodromy"] = bool(monodromy)
        s.update(zip(self.names, (float(v) for v in x)))
        self.g.reset(s)

    def read(self) -> np.ndarray:
        """The state now."""
        return np.array(self.g.slave.getReal(self._vrs))

    def __call__(self, x: Sequence[float], params: Mapping[str, Any] | None = None
                 ) -> np.ndarray:
        """Pᵏ(x) at ``params``."""
        self.start(x, params)
        self.g.advance(self.k)
        self.evaluations += 1
        return self.read()

    def with_jacobian(self, x: Sequence[float], params: Mapping[str, Any] | None = None
                      ) -> tuple[np.ndarray, np.ndarray]:
        """(Pᵏ(x), DPᵏ(x)) at ``params``."""
        x = np.asarray(x, dtype=float)
        if self.jacobian == "fmu":
            return self._fmu_jacobian(x, params)
        return self(x, params), self.difference_jacobian(x, params)

    def _fmu_jacobian(self, x: np.ndarray, params) -> tuple[np.ndarray, np.ndarray]:
        self.start(x, params, monodromy=True)
        m = np.eye(self.n)
        left = self.k
        while left > 0:  # the FMU's matrix is over one doStep: multiply the chunks
            c = min(left, self._chunk)
            self.g.advance(c)
            step = np.array(self.g.slave.getReal(self._mono_vrs)).reshape(self.n, self.n)
            m = step @ m
            left -= c
        self.evaluations += 1
        return self.read(), m

    def difference_jacobian(self, x: Sequence[float], params: Mapping[str, Any] | None = None
                            ) -> np.ndarray:
        """DPᵏ(x) by central difference quotients (2n maps)."""
        x = np.asarray(x, dtype=float)
        jac = np.empty((self.n, self.n))
        for j in range(self.n):
            h = self.fd_step * (1.0 + abs(x[j]))
            xp, xm = x.copy(), x.copy()
            xp[j] += h
            xm[j] -= h
            jac[:, j] = (self(xp, params) - self(xm, params)) / (2.0 * h)
        return jac

    def parameter_derivative(self, x: Sequence[float], params: Mapping[str, Any], name: str
                             ) -> np.ndarray:
        """∂Pᵏ/∂p at (x, params) for the parameter ``name`` (in ``params``), by a central
        difference quotient."""
        p = float(params[name])
        h = self.fd_step * (1.0 + abs(p))
        hi = self(x, {**params, name: p + h})
        lo = self(x, {**params, name: p - h})
        return (hi - lo) / (2.0 * h)


# ------------------------------------------------------------------------------------------------
# Newton
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class Orbit:
    """A Period-k orbit: the section point ``x`` (by :attr:`names`), the parameters, the
    residual max|Pᵏ(x) − x|, Newton's iterations, and DPᵏ(x) (``monodromy``)."""

    period: int
    x: np.ndarray
    params: dict
    residual: float
    iterations: int
    monodromy: np.ndarray
    names: tuple[str, ...]

    @property
    def multipliers(self) -> np.ndarray:
        return sorted_multipliers(self.monodromy)[0]

    @property
    def leading_vector(self) -> np.ndarray:
        return sorted_multipliers(self.monodromy)[1][:, 0]

    @property
    def stable(self) -> bool:
        return bool(np.max(np.abs(self.multipliers)) < 1.0)


def newton(pmap: PoincareMap, x0: Sequence[float], params: Mapping[str, Any] | None = None, *,
           tol: float = 1e-10, max_iter: int = 40, on_iteration=None) -> Orbit:
    """A zero of G(x) = Pᵏ(x) − x from ``x0`` by damped Newton: the full step
    dx = −(DPᵏ − I)⁻¹ G, halved (up to 12 times) until |G| decreases by a fraction of the step
    (Armijo on the 2-norm). Converged when max|G| ≤ ``tol``. Raises :class:`NewtonFailure`
    with the residual reached. ``on_iteration(i, residual, damping)`` reports progress."""
    params = dict(params or {})
    x = np.array(x0, dtype=float)
    eye = np.eye(pmap.n)
    res = math.inf
    for it in range(max_iter + 1):
        px, m = pmap.with_jacobian(x, params)
        g = px - x
        if not np.all(np.isfinite(g)):
            raise NewtonFailure("the map is not finite", math.inf, it, x, tol)
        res = float(np.max(np.abs(g)))
        if res <= tol:
            return Orbit(pmap.k, x, params, res, it, m, pmap.names)
        if it == max_iter:
            break
        try:
            dx = np.linalg.solve(m - eye, -g)
        except np.linalg.LinAlgError:
            dx = np.linalg.lstsq(m - eye, -g, rcond=None)[0]
        norm = float(np.linalg.norm(g))
        lam = 1.0
        for _ in range(13):
            xt = x + lam * dx
            try:
                gt = pmap(xt, params) - xt
            except Exception:  # noqa: BLE001 - a diverging trial step: shorten it
                gt = None
            if gt is not None and np.all(np.isfinite(gt)) and \
                    np.linalg.norm(gt) <= (1.0 - 0.25 * lam) * norm:
                break
            lam *= 0.5
        else:
            raise NewtonFailure("no step along the Newton direction reduces the residual",
                                res, it, x, tol)
        x = xt
        if on_iteration is not None:
            on_iteration(it + 1, res, lam)
    raise NewtonFailure(f"iteration limit {max_iter} reached", res, max_iter, x, tol)


# ------------------------------------------------------------------------------------------------
# Along the orbit: the distance to the backlash boundaries
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass
class OrbitPath:
    """One Period-k orbit sampled finely: ``t`` in mesh periods from the section, ``contact``
    the mesh deflections (one column per :attr:`StateLayout.contacts`), ``section`` the
    observed state and its rate at the k section points, ``backlash`` b; the smallest
    distances to the boundaries (refined by a parabola through the smallest sample and its
    neighbours): ``min_distance`` = min |Δ| − b over the orbit and every mesh (negative: the
    orbit enters the gap), ``drive_margin`` = min Δ − b (the contact-loss margin) and
    ``back_margin`` = min Δ + b (negative: it strikes the back flank), per contact."""

    t: np.ndarray
    contact: np.ndarray
    section: np.ndarray
    backlash: float
    drive_margin: np.ndarray
    back_margin: np.ndarray

    @property
    def min_distance(self) -> float:
        absmin = [_refined_min(self.t, np.abs(self.contact[:, j]))
                  for j in range(self.contact.shape[1])]
        return float(min(absmin) - self.backlash) if absmin else math.nan


def _refined_min(t: np.ndarray, y: np.ndarray) -> float:
    """The minimum of the periodic samples ``y`` (the last one is the first again, one period
    later) refined by the parabola through the smallest sample and its two neighbours."""
    ring = y[:-1]
    m = len(ring)
    i = int(np.argmin(ring))
    if m < 3:
        return float(ring[i])
    y0, y1, y2 = ring[(i - 1) % m], ring[i], ring[(i + 1) % m]
    den = y0 - 2.0 * y1 + y2
    if den <= 0.0:
        return float(y1)
    return float(y1 - (y2 - y0) ** 2 / (8.0 * den))


def orbit_path(pmap: PoincareMap, x: Sequence[float], params: Mapping[str, Any] | None = None,
               per_period: int | None = None) -> OrbitPath:
    """Integrate the orbit through ``x`` over its k periods in ``per_period`` doSteps per mesh
    period (default: the FMU's ``steps_per_period``, so each doStep is one of the substeps a
    whole period takes) and read the deflections after each; see :class:`OrbitPath`."""
    lay = pmap.layout
    g = pmap.g
    pmap.start(x, params)
    if per_period is None:
        per_period = int(g.get("steps_per_period")) if "steps_per_period" in g.variables else 128
    b = float(g.get(lay.backlash)) if isinstance(lay.backlash, str) else float(lay.backlash)
    vr_c = [g.vr(c) for c in lay.contacts]
    vr_o = [g.vr(o) for o in lay.observe]
    T = g.mesh_period()
    h = T / per_period
    n = pmap.k * per_period
    contact = np.empty((n + 1, len(vr_c)))
    section = np.empty((pmap.k, 2))
    contact[0] = g.slave.getReal(vr_c)
    t = 0.0
    slave = g.slave
    for i in range(1, n + 1):
        # The communication point is where the last step ended (t accumulated as the FMU
        # accumulates it).
        slave.doStep(t, h)
        t += h
        contact[i] = slave.getReal(vr_c)
        if i % per_period == 0 and i // per_period <= pmap.k:
            section[i // per_period - 1] = slave.getReal(vr_o)
    # (GearFMU's period count is not advanced: the next evaluation resets the FMU anyway.)
    tt = np.arange(n + 1) / per_period
    drive = np.array([_refined_min(tt, contact[:, j]) - b for j in range(contact.shape[1])])
    back = np.array([_refined_min(tt, contact[:, j]) + b for j in range(contact.shape[1])])
    return OrbitPath(tt, contact, np.roll(section, 1, axis=0), b, drive, back)
