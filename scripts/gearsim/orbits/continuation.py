"""Pseudo-arclength continuation of a branch of Period-k orbits in one parameter p, with event
location and branch switching at period doublings.

Unknowns u = (x, p), n + 1 of them, for the n equations G(x, p) = Pᵏ(x; p) − x = 0. From a
point u on the branch with unit tangent t (the null vector of [DPᵏ − I, ∂Pᵏ/∂p], oriented
like the previous one), the predictor is u + h t and the corrector Newton on

    G(u) = 0,     t·(u − (u₀ + h t)) = 0

(Keller's pseudo-arclength: the branch is followed by its arclength, so it goes round folds,
and its stable and unstable parts alike). h grows by 1.5 after an easy step (≤ 3 iterations)
up to ``h_max``, is halved when the corrector fails or the tangent turns by more than 30°,
and the branch stops with the reason when h falls below ``h_min``.

Between two points the events of :mod:`.bifurcations` are detected and each is located by
bisection of the step s ∈ (0, h) along the same predictor (a corrector at each trial point)
until the step is known to ``p_tol`` (an arclength, so the parameter is known at least as
well, and at a fold, where p varies quadratically along the branch, much better). At a period doubling of a Period-k orbit the
doubled branch starts at the PD point along the eigenvector v of μ = −1: a first point of
Period 2k with v·(x − x*) = ε (a corrector from x* + εv, not the Period-k orbit since that
one lies on the other side of the hyperplane's ε), checked to be no Period-k orbit, then
continued away from the PD point; its own PD point switches again, so a cascade
P1 → P2 → P4 → … is followed up to ``max_period``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Mapping

import numpy as np

from . import bifurcations as bif
from .shooting import OrbitPath, PoincareMap, orbit_path, sorted_multipliers

__all__ = ["BranchPoint", "Event", "Branch", "Continuation", "continue_branches"]


@dataclasses.dataclass
class BranchPoint:
    """One converged point of a branch: the section point x at parameter value p, DPᵏ, the
    unit tangent (x then p), the residual and corrector iterations, the sampled orbit."""

    x: np.ndarray
    p: float
    period: int
    monodromy: np.ndarray
    tangent: np.ndarray
    residual: float
    iterations: int
    path: OrbitPath
    multipliers: np.ndarray = dataclasses.field(init=False)
    vectors: np.ndarray = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        self.multipliers, self.vectors = sorted_multipliers(self.monodromy)

    @property
    def u(self) -> np.ndarray:
        return np.append(self.x, self.p)

    @property
    def stable(self) -> bool:
        return bif.leading(self.multipliers) < 1.0

    @property
    def signature(self) -> bif.Signature:
        return bif.signature(self.multipliers)

    @property
    def margins(self) -> np.ndarray:
        """Drive-side margins (min Δ − b) of every contact, then back-side ones (min Δ + b)."""
        return np.concatenate([self.path.drive_margin, self.path.back_margin])


@dataclasses.dataclass
class Event:
    """A located bifurcation: type (:data:`bifurcations.EVENT_TYPES`), the point, the
    multiplier concerned, the branch it lies on, and a detail (which boundary is grazed)."""

    kind: str
    point: BranchPoint
    multiplier: complex
    branch: int
    detail: str = ""


@dataclasses.dataclass
class Branch:
    """A branch: its points in order, its events, why it stopped, the branch it was switched
    from (None for the first one) and at which event."""

    index: int
    period: int
    points: list[BranchPoint]
    events: list[Event]
    stop_reason: str = ""
    parent: int | None = None


class Continuation:
    """The continuation of one parameter through one :class:`gearsim.fmu.GearFMU`.

    ``Continuation(g, settings, param, lo, hi, h0=…, h_min=…, h_max=…, tol=1e-10,
    p_tol=1e-7, max_steps=400, max_period=8, switch=True, jacobian="auto",
    on_point=None, on_event=None, deadline=None)``: ``settings`` as for
    :class:`PoincareMap`; the branch is followed while lo ≤ p ≤ hi. ``on_point(branch,
    point, h, seconds)`` and ``on_event(event)`` report progress, ``on_branch(branch)`` a
    branch finished (its events complete, switching included); ``deadline`` (a
    ``time.monotonic()`` value) ends every branch with the reason "time limit".
    """

    def __init__(self, g, settings: Mapping[str, Any] | None, param: str, lo: float, hi: float,
                 *, h0: float | None = None, h_min: float | None = None,
                 h_max: float | None = None, tol: float = 1e-10, p_tol: float = 1e-7,
                 max_steps: int = 400, max_period: int = 8, switch: bool = True,
                 jacobian: str = "auto", switch_size: float = 1e-3,
                 on_point: Callable | None = None, on_event: Callable | None = None,
                 on_branch: Callable | None = None, deadline: float | None = None) -> None:
        self.g = g
        self.settings = dict(settings or {})
        self.param = param
        self.lo, self.hi = min(lo, hi), max(lo, hi)
        width = max(self.hi - self.lo, 1e-12)
        self.h0 = h0 if h0 is not None else width / 50
        self.h_min = h_min if h_min is not None else width * 1e-6
        self.h_max = h_max if h_max is not None else width / 25
        self.tol, self.p_tol = tol, p_tol
        self.max_steps, self.max_period, self.switch = max_steps, max_period, switch
        self.jacobian = jacobian
        self.switch_size = switch_size
        self.on_point, self.on_event, self.on_branch = on_point, on_event, on_branch
        self.deadline = deadline
        self._maps: dict[int, PoincareMap] = {}
        self.branches: list[Branch] = []
        self._seen: list[Event] = []
        self.steps = 0
        self.step_seconds: list[float] = []

    # -- the map of each period -------------------------------------------------------------

    def pmap(self, period: int) -> PoincareMap:
        m = self._maps.get(period)
        if m is None:
            m = PoincareMap(self.g, self.settings, period, jacobian=self.jacobian)
            self._maps[period] = m
        return m

    @property
    def evaluations(self) -> int:
        return sum(m.evaluations for m in self._maps.values())

    # -- the extended system ----------------------------------------------------------------

    def _extended(self, pm: PoincareMap, u: np.ndarray):
        """(G, [DPᵏ − I | ∂Pᵏ/∂p], DPᵏ) at u."""
        x, p = u[:-1], float(u[-1])
        params = {self.param: p}
        px, m = pm.with_jacobian(x, params)
        gp = pm.parameter_derivative(x, params, self.param)
        a = np.hstack([m - np.eye(pm.n), gp[:, None]])
        return px - x, a, m

    @staticmethod
    def _null(a: np.ndarray, like: np.ndarray | None) -> np.ndarray:
        """The unit null vector of the n × (n+1) matrix ``a``, oriented like ``like``."""
        t = np.linalg.svd(a)[2][-1]
        if like is not None and float(t @ like) < 0:
            t = -t
        return t

    def correct(self, pm: PoincareMap, u_pred: np.ndarray, t: np.ndarray,
                max_iter: int = 8, like: np.ndarray | None = None) -> BranchPoint | None:
        """Newton on G(u) = 0, t·(u − u_pred) = 0 from u_pred; None when it does not
        converge within ``max_iter`` iterations (or the map fails)."""
        u = u_pred.copy()
        for it in range(max_iter + 1):
            try:
                g, a, m = self._extended(pm, u)
            except Exception:  # noqa: BLE001 - a failing FMU step: this predictor is too far
                return None
            if not np.all(np.isfinite(g)):
                return None
            res = float(np.max(np.abs(g)))
            if res <= self.tol:
                tangent = self._null(a, t if like is None else like)
                try:
                    path = orbit_path(pm, u[:-1], {self.param: float(u[-1])})
                except Exception:  # noqa: BLE001
                    return None
                return BranchPoint(u[:-1].copy(), float(u[-1]), pm.k, m, tangent, res, it,
                                   path)
            if it == max_iter:
                return None
            j = np.vstack([a, t[None, :]])
            rhs = -np.append(g, float(t @ (u - u_pred)))
            try:
                du = np.linalg.solve(j, rhs)
            except np.linalg.LinAlgError:
                return None
            u = u + du
        return None

    # -- following one branch ---------------------------------------------------------------

    def _out_of_time(self) -> bool:
        return self.deadline is not None and time.monotonic() > self.deadline

    def follow(self, branch: Branch, t: np.ndarray, *, skip_events: int = 0) -> Branch:
        """Continue ``branch`` from its last point along the tangent ``t``."""
        pm = self.pmap(branch.period)
        h = self.h0
        prev = branch.points[-1]
        steps = 0
        while True:
            if self._out_of_time():
                branch.stop_reason = "time limit"
                return branch
            if steps >= self.max_steps:
                branch.stop_reason = f"{self.max_steps} steps"
                return branch
            t0 = time.perf_counter()
            pt = self.correct(pm, prev.u + h * t, t)
            # A step of a doubled branch may land on the Period-k orbit it crosses at its
            # period doubling (a fixed point of P²ᵏ too): such a step is refused like one that
            # turns too far.
            onto_k = pt is not None and branch.parent is not None and \
                self._half_gap(pt) < 1e3 * self.tol
            if pt is None or onto_k or float(pt.tangent @ t) < math.cos(math.radians(30)):
                h *= 0.5
                if h < self.h_min:
                    branch.stop_reason = (
                        f"the corrector does not converge beyond {self.param} = "
                        f"{prev.p:.9g} (step below {self.h_min:.2g}; last point: min |Δ| − b "
                        f"= {prev.path.min_distance:+.3e}, max |μ| = "
                        f"{bif.leading(prev.multipliers):.6g})")
                    return branch
                continue
            steps += 1
            self.steps += 1
            rejoined = None
            if steps > skip_events:
                for kind, idx in bif.events_between(prev.signature, pt.signature,
                                                    float(prev.tangent[-1]),
                                                    float(pt.tangent[-1]), prev.margins,
                                                    pt.margins):
                    ev = self.locate(branch, prev, t, h, kind, idx, pt)
                    if kind in ("BP", "fold") and branch.parent is not None and \
                            self._half_gap(ev.point) < 2 * self._half_gap(branch.points[0]):
                        # A doubled branch ends where it meets the Period-k branch again (at
                        # that branch's other period doubling): μ = +1 of P²ᵏ there.
                        rejoined = ev.point
                        break
                    if not self.lo <= ev.point.p <= self.hi or self._seen_before(ev):
                        continue
                    branch.events.append(ev)
                    if self.on_event is not None:
                        self.on_event(ev)
            if rejoined is not None:
                branch.points.append(rejoined)
                if self.on_point is not None:
                    self.on_point(branch, rejoined, h, time.perf_counter() - t0)
                branch.stop_reason = (f"meets the Period-{branch.period // 2} branch at "
                                      f"{self.param} = {rejoined.p:.9g} (its period doubling)")
                return branch
            dt = time.perf_counter() - t0
            self.step_seconds.append(dt)
            inside = self.lo <= pt.p <= self.hi
            if not inside and self.lo <= prev.p <= self.hi and pt.p != prev.p:
                # The last step lands on the end of the range instead.
                end = self.hi if pt.p > self.hi else self.lo
                h_end = h * (end - prev.p) / (pt.p - prev.p)
                last = self.correct(pm, prev.u + h_end * t, t) if h_end > self.h_min else None
                if last is not None and self.lo - self.p_tol <= last.p <= self.hi + self.p_tol:
                    branch.points.append(last)
                    if self.on_point is not None:
                        self.on_point(branch, last, h_end, dt)
            if inside:
                branch.points.append(pt)
                if self.on_point is not None:
                    self.on_point(branch, pt, h, dt)
            if not inside:
                branch.stop_reason = f"left the range [{self.lo:g}, {self.hi:g}]"
                return branch
            if pt.iterations <= 3:
                h = min(1.5 * h, self.h_max)
            t = pt.tangent
            prev = pt

    @staticmethod
    def _same_orbit(a: BranchPoint, b: BranchPoint, tol: float) -> bool:
        """Two points of one period with the same orbit (section points equal up to a cyclic
        shift) at the same parameter value, within ``tol``."""
        if a.period != b.period or abs(a.p - b.p) > tol * (1.0 + abs(a.p)):
            return False
        sa, sb = a.path.section, b.path.section
        scale = tol * (1.0 + float(np.max(np.abs(sa))))
        return any(float(np.max(np.abs(sa - np.roll(sb, j, axis=0)))) <= scale
                   for j in range(len(sb)))

    def _seen_before(self, ev: Event) -> bool:
        """True if ``ev`` was located before (on another branch or another pass): the same
        type on the same orbit; else it is remembered."""
        for old in self._seen:
            if old.kind == ev.kind and self._same_orbit(old.point, ev.point, 1e-4):
                return True
        self._seen.append(ev)
        return False

    @staticmethod
    def _half_gap(pt: BranchPoint) -> float:
        """max |section[j] − section[j + k/2]|: how far a Period-k orbit is from a Period-k/2
        one."""
        k = len(pt.path.section)
        if k % 2:
            return math.inf
        sec = pt.path.section
        return float(np.max(np.abs(sec - np.roll(sec, k // 2, axis=0))))

    def _switch_eps(self, pt: BranchPoint) -> float:
        return self.switch_size * (1.0 + float(np.max(np.abs(pt.x))))

    def locate(self, branch: Branch, a: BranchPoint, t: np.ndarray, h: float, kind: str,
               idx: int, b: BranchPoint) -> Event:
        """Bisect the step from ``a`` (along ``t``) for the event ``kind`` seen between a and
        b (at step h)."""
        pm = self.pmap(branch.period)
        sa, dpa = a.signature, float(a.tangent[-1])
        ma = float(a.margins[idx]) if kind == "grazing" else 0.0
        origin = a.u
        lo, hi = 0.0, h
        near, best = a, b  # the last trial point on a's side, the first on b's side
        failed = ""
        for _ in range(60):
            if hi - lo <= self.p_tol:  # arclength: at least the change in p
                break
            mid = 0.5 * (lo + hi)
            pt = self.correct(pm, origin + mid * t, t, like=a.tangent)
            if pt is None:
                failed = f"located to ±{abs(best.p - near.p):.1e} only (the corrector failed)"
                break
            m = float(pt.margins[idx]) if kind == "grazing" else 0.0
            if bif.same_side(kind, idx, sa, pt.signature, dpa, float(pt.tangent[-1]), ma, m):
                lo, near = mid, pt
            else:
                hi, best = mid, pt
        detail = ""
        if kind == "grazing":
            lay = pm.layout
            nc = len(lay.contacts)
            side = "+b (contact loss)" if idx < nc else "−b (back flank)"
            detail = f"{lay.contacts[idx % nc]} = {side}"
        if failed:
            detail = f"{detail}; {failed}" if detail else failed
        return Event(kind, best, bif.crossing_multiplier(kind, best.multipliers), branch.index,
                     detail)

    # -- the whole computation --------------------------------------------------------------

    def point(self, x: np.ndarray, p: float, period: int) -> BranchPoint | None:
        """The branch point through a known orbit (x at p): its tangent and sampled path."""
        n = self.pmap(period).n
        fix_p = np.zeros(n + 1)
        fix_p[-1] = 1.0
        return self.correct(self.pmap(period), np.append(x, p), fix_p, max_iter=12)

    def run(self, start: BranchPoint, direction: float) -> list[Branch]:
        """Follow the branch through ``start`` in the direction of increasing p (``direction``
        > 0) or decreasing, then every doubled branch found."""
        t = start.tangent if start.tangent[-1] * direction >= 0 else -start.tangent
        start.tangent = t
        first = Branch(0, start.period, [start], [])
        self.branches.append(first)
        # Work items: ("follow", branch, tangent, steps without events) or ("switch",
        # event, parent); a doubled branch is followed as soon as it is found, before the
        # parent's next period doubling is tried, so that a doubled branch that ended at a
        # period doubling (a bubble between two) is not started again from that end.
        queue: list[tuple] = [("follow", first, t, 0)]
        while queue:
            item = queue.pop(0)
            if item[0] == "switch":
                _, ev, parent = item
                if self._out_of_time():
                    continue
                other = self._rejoined_at(ev)
                if other is not None:
                    ev.detail = (ev.detail + "; " if ev.detail else "") + \
                        f"the other end of branch {other}"
                    continue
                new = self.switch_at(ev, parent)
                if new is not None:
                    self.branches.append(new)
                    if self.on_point is not None:
                        self.on_point(new, new.points[0], 0.0, 0.0)
                    # Depth first for the new branch: it is followed before the parent's
                    # other period doublings are tried (one of them may be its other end).
                    queue.insert(0, ("follow", new, new.points[-1].tangent, 2))
                continue
            _, branch, tangent, skip = item
            self.follow(branch, tangent, skip_events=skip)
            for ev in branch.events if self.switch else ():
                if ev.kind == "PD" and 2 * branch.period <= self.max_period:
                    queue.append(("switch", ev, branch))
        for branch in self.branches:
            if self.on_branch is not None:
                self.on_branch(branch)
        return self.branches

    def _rejoined_at(self, ev: Event) -> int | None:
        """The doubled branch that ended at the period doubling ``ev`` (None if none did)."""
        pd = ev.point
        k = pd.period
        eps = 20 * self._switch_eps(pd)
        for b in self.branches:
            end = b.points[-1]
            if b.period != 2 * k or not b.stop_reason.startswith("meets") or \
                    abs(end.p - pd.p) > 1e-3 * (1.0 + abs(pd.p)):
                continue
            half = end.path.section[:k]
            if any(float(np.max(np.abs(half - np.roll(pd.path.section, j, axis=0)))) <= eps
                   for j in range(k)):
                return b.index
        return None

    def switch_at(self, ev: Event, parent: Branch) -> Branch | None:
        """The first point of the doubled branch at the PD point ``ev`` (None, with a note in
        the parent's events' detail, when the corrector finds only the Period-k orbit)."""
        pd = ev.point
        mus, vecs = pd.multipliers, pd.vectors
        j = int(np.argmin(np.abs(mus + 1.0)))
        v = np.real(vecs[:, j])
        v /= np.linalg.norm(v)
        k2 = 2 * parent.period
        pm2 = self.pmap(k2)
        pmk = self.pmap(parent.period)
        eps = self._switch_eps(pd)
        normal = np.append(v, 0.0)
        for scale in (1.0, 4.0, 0.25):
            e = eps * scale
            pt = self.correct(pm2, np.append(pd.x + e * v, pd.p), normal, max_iter=12)
            if pt is None:
                continue
            # On the doubled branch, not the Period-k orbit: Pᵏ(x) ≠ x.
            gap = float(np.max(np.abs(pmk(pt.x, {self.param: pt.p}) - pt.x)))
            if gap < 0.2 * e:
                continue
            t = pt.tangent
            if float(t[:-1] @ v) < 0:
                t = -t
            pt.tangent = t
            ev.detail = (ev.detail + "; " if ev.detail else "") + \
                f"switched to Period-{k2} (branch {len(self.branches)})"
            return Branch(len(self.branches), k2, [pt], [], parent=parent.index)
        ev.detail = (ev.detail + "; " if ev.detail else "") + \
            f"no Period-{k2} branch found next to it"
        return None


def continue_branches(g, settings: Mapping[str, Any] | None, param: str, lo: float, hi: float,
                      start: BranchPoint | None = None, **kwargs) -> Continuation:
    """Convenience: a :class:`Continuation` run from ``start``; returns it (``.branches``)."""
    c = Continuation(g, settings, param, lo, hi, **kwargs)
    if start is not None:
        c.run(start, 1.0 if hi >= lo else -1.0)
    return c
