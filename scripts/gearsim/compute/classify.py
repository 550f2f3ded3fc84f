"""Classification of a Poincaré sequence: Period-k, quasi-periodic, chaotic, unconverged, failed.

``classify(samples, lle, eps1=1e-2, eps2=1e-4, kmax=64) -> Classification``

This is the cell classification of the paper's section 3.2/3.4 (cell mapping: a cell is
Period-k when its Poincaré map returns after k iterations, X_{i+k} = C^k(X_i), with the
tolerances ε₁ = 10⁻² to detect periodicity and ε₂ = 10⁻⁴ to tell periods apart), with the
tolerances made relative to the attractor's size and with an explicit convergence test, since
slow transients look like long periods or chaos (modelDescription/documentation/model.md). Non-periodic sequences are told
apart by the sign of the largest Lyapunov exponent λ₁ (ChaosTools' ``lyapunov``), which the FMU
computes. The exact rule is in :func:`classify`.

References: Lin, Wang, Dowell, Dong, *Bifurcation Observation of Combining Spiral Gear
Transmission Based on Parameter Domain Structure Analysis*, sections 3.2 and 3.4; C. S. Hsu,
*Cell-to-Cell Mapping* (Springer, 1987); G. Datseris & U. Parlitz, *Nonlinear Dynamics: A Concise
Introduction Interlaced with Code* (Springer, 2022), ch. 3 and 5 (ChaosTools.jl vocabulary).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Classification", "classify", "CLASSES", "LLE_TOL", "LLE_NOISE", "SCALE_FLOOR"]

#: The classes, in the order figures list them.
CLASSES = ("P", "QP", "chaos", "unconverged", "failed")

#: |λ₁| below this (per unit of the exponent's time: τ for our FMUs) counts as zero. Chosen
#: between the exponents of slowly contracting periodic orbits of CombiningGear (≈ −10⁻³,
#: −9·10⁻⁴ at ω = 1.9, Eₙ = 1) and those of its chaotic cells (+10⁻² and more), and above the
#: finite-time scatter of λ₁ on a quasi-periodic torus over a few hundred mesh periods.
LLE_TOL = 1e-3

#: Finite-time scatter of λ₁: over a window of length T a zero exponent is estimated to about
#: ±LLE_NOISE/T (the log of the tangent vector's norm oscillates by O(1) along a torus or a
#: lightly damped orbit with complex multipliers), so the zero band is max(lle_tol, 2/T).
LLE_NOISE = 2.0

#: Floor of the attractor scale, as a fraction of the samples' magnitude max|x|: the scale is
#: never below the state's own size, so that a fixed point of the map (extent 0) or a small
#: cycle far from the origin has one. The paper applies ε₁, ε₂ to Δ = δ/b_c directly, whose
#: attractors are O(1); normalising by S ≥ max|x| applies them to a state of unit size.
SCALE_FLOOR = 1.0

#: Non-periodic windows count as the same attractor when their extents agree within a factor
#: 1/STAT_RATIO and their centroids within STAT_SHIFT of the extent.
STAT_RATIO = 0.5
STAT_SHIFT = 0.25


@dataclass(frozen=True)
class Classification:
    """Result of :func:`classify`.

    ``cls``: one of ``P``, ``QP``, ``chaos``, ``unconverged``, ``failed``; ``period``: k of a
    Period-k (also the candidate k of an ``unconverged`` periodic window), else None;
    ``detail``: a readable reason. Diagnostics: ``lle`` (as given), ``error`` (normalised return
    error eₖ at the period), ``drift`` (normalised drift D between the windows), ``scale`` (S).
    """

    cls: str
    period: int | None
    detail: str
    lle: float | None = None
    error: float | None = None
    drift: float | None = None
    scale: float | None = None

    @property
    def label(self) -> str:
        """``P3``, ``QP``, ``chaos``, … (what a map legend shows)."""
        return f"P{self.period}" if self.cls == "P" else self.cls


def _scale(w: np.ndarray, floor: float) -> float:
    """S(W) = max(diam∞ W, floor · max|W|): the attractor's size, floored by the state's."""
    diam = float(np.max(np.ptp(w, axis=0))) if len(w) else 0.0
    mag = float(np.max(np.abs(w))) if len(w) else 0.0
    return max(diam, floor * mag, np.finfo(float).tiny)


class _Returns:
    """e_k(W) for k = 1..kmax, max over i, j of |W[i+k, j] − W[i, j]| / S: e_1 when first
    asked for (``e[0]``; a Period-1 sequence needs no other), the others all at once
    (:meth:`_fill`) when one of them is asked for, each the same number either way."""

    def __init__(self, w: np.ndarray, kmax: int, s: float) -> None:
        self.w, self.kmax, self.s = w, kmax, s
        self.e = np.full(kmax, np.inf)
        self.known = np.zeros(kmax, dtype=bool)
        self.filled = False

    def __getitem__(self, i: int) -> float:
        if not self.known[i]:
            if i == 0:
                self.e[0] = float(np.max(np.abs(self.w[1:] - self.w[:-1]))) / self.s
                self.known[0] = True
            else:
                self._fill()
        return float(self.e[i])

    def _fill(self) -> None:
        """Every e_k in one pass: W padded with K rows of NaN, viewed as K + 1 copies of
        itself shifted by 0 … K rows, so that shifted copy k less W holds the differences of
        lag k; fmax ignores the padding's NaN (W itself is finite). About five times faster
        than one lag at a time for a 100-sample window, the same numbers."""
        if self.filled or self.kmax == 0:
            return
        w, k = self.w, self.kmax
        rows, cols = w.shape
        padded = np.concatenate([w, np.full((k, cols), np.nan)])
        step, col = padded.strides
        shifted = np.lib.stride_tricks.as_strided(padded, shape=(k + 1, rows, cols),
                                                  strides=(step, step, col), writeable=False)
        diff = np.abs(shifted[1:] - w)  # (k − 1, i, column)
        self.e[:] = np.fmax.reduce(diff.reshape(k, -1), axis=1) / self.s
        self.known[:] = True
        self.filled = True

    def first(self, eps: float) -> int | None:
        """The smallest k with e_k ≤ eps (None if none)."""
        if self.kmax == 0:
            return None
        if self[0] <= eps:
            return 1
        self._fill()
        hits = np.flatnonzero(self.e <= eps)
        return int(hits[0]) + 1 if hits.size else None

    def all(self) -> np.ndarray:
        self._fill()
        return self.e


def classify(
    samples,
    lle: float | None = None,
    eps1: float = 1e-2,
    eps2: float = 1e-4,
    kmax: int = 64,
    *,
    lle_tol: float = LLE_TOL,
    lle_time: float | None = None,
    floor: float = SCALE_FLOOR,
) -> Classification:
    r"""Classify a Poincaré sequence ``samples`` (n × d: n successive samples of d coordinates,
    e.g. Δ13, Δ13′, Δ23, Δ23′; a 1-D array is one coordinate) whose largest Lyapunov exponent
    is ``lle`` (None or NaN if not computed).

    Returns a :class:`Classification` (``cls``, ``period``, ``detail``, diagnostics).

    Keyword arguments: ``eps1 = 1e-2`` (ε₁, periodicity detection), ``eps2 = 1e-4`` (ε₂, period
    resolution), ``kmax = 64`` (largest period), ``lle_tol = 1e-3`` (|λ₁| counted as zero),
    ``lle_time = None`` (the length T of λ₁'s window, in the exponent's time unit; if given
    the zero band is widened to max(lle_tol, 2/T), the finite-time scatter of a zero exponent),
    ``floor = 1`` (scale floor relative to the samples' magnitude).

    The columns should share one scale (dimensionless Δ and Δ′ do): one scale S serves all,
    so a column in much smaller units (e.g. metres beside Δ) barely takes part.

    **Rule.** Columns that are all NaN (e.g. a missing rate) are dropped; any other non-finite
    sample gives ``failed``. The sequence is cut into an early window E (first ⌈n/2⌉ samples)
    and a late window L (last m = ⌊n/2⌋); n < 8 gives ``unconverged``. On a window W:

    - scale  S(W) = max( maxⱼ (maxᵢ Wᵢⱼ − minᵢ Wᵢⱼ),  floor · maxᵢⱼ |Wᵢⱼ| ): the attractor's
      extent in the ∞-norm (the paper's |λ₅(i) − λ₅(i+k)| is a norm over the sampled vector),
      floored at the state's magnitude (floor = 1) so that a fixed point of the map, or a small
      cycle far from the origin, has a size: the paper's ε₁, ε₂ act on Δ = O(1), and dividing by
      S applies them to a state of unit size;
    - return error  e_k(W) = maxᵢ maxⱼ |W_{i+k,j} − W_{i,j}| / S(W),  k = 1 … K,
      K = min(kmax, ⌊|W|/2⌋) (each point of a k-cycle is compared at least once).

    1. *Periodicity (ε₁)*: k₁ = the smallest k ≤ K with e_k(L) ≤ ε₁.
    2. *Period (ε₂)*: p = k₁ if e_{k₁}(L) ≤ ε₂. Otherwise the k₁-cycle is split by
       σ = e_{k₁} ∈ (ε₂, ε₁] and p is the smallest multiple q·k₁ ≤ K (q ≥ 2) with
       e_p ≤ ε₂ and e_p ≤ ε₁·σ: the finer cycle closes to ε₂ *and* to 1 % of the splitting it
       resolves — a Period-2k whose branches are closer than ε₁·S but farther than ε₂·S is
       Period-2k, not Period-k (the onset of a period doubling), while the near-return of a
       slowly ringing Period-k after some q periods is not taken for a Period-qk. If no
       multiple qualifies (noise or ringing between ε₂ and ε₁), p = k₁ and the detail says it
       is resolved to ε₁ only.
    3. *Convergence*: the drift D = max over the last p samples i of |Xᵢ − X_{i−ℓ}| / S(L),
       ℓ = p·⌊m/p⌋ (the same points of the cycle one window earlier, i.e. the last cycle of E
       against the last cycle of L), and the cycle's own size d_p = diam∞ of its last p points
       over S(L). D ≤ max(ε₁·d_p, ε₂) → ``P`` with period p: the cycle moved by less than 1 %
       of its own size, or by less than the period resolution. Otherwise ``unconverged``: the
       orbit is still moving (a slow transient, e.g. a slowly decaying spiral whose rotation
       nearly closes after p periods, which would otherwise pass for a small Period-p).
    4. *No period in L*: if E has a period (step 1 on E) the windows disagree → ``unconverged``
       (the motion left a periodic orbit, e.g. an orbit on the symmetric subspace that is
       unstable across it). If the two windows' extents differ by more than a factor 2 or their
       centroids by more than 0.25 of the extent → ``unconverged`` (non-stationary). Otherwise
       by λ₁ (with the zero band lle_tol, widened by ``lle_time``): λ₁ > lle_tol → ``chaos``;
       |λ₁| ≤ lle_tol → ``QP`` (a torus: λ₁ = 0);
       λ₁ < −lle_tol → ``unconverged`` (contracting, so a periodic attractor of period > K or
       not yet reached); λ₁ unknown → ``QP`` with a detail saying chaos is not excluded.

    A periodic sequence with λ₁ > lle_tol stays ``P`` (its detail says so): periodic on the
    sampled coordinates but unstable, as a Period-1 orbit on CombiningGear's symmetric subspace
    Δ13 = Δ23 is across it (modelDescription/documentation/model.md) — neither fact is hidden.

    Examples (see tests/python/test_classify.py): a k-cycle → ``P``/k; a circle rotation by an
    irrational angle with λ₁ = 0 → ``QP``; the logistic map at r = 4 with λ₁ = ln 2 → ``chaos``;
    xᵢ = cycle + A·e^{−i/400} → ``unconverged``.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise ValueError(f"samples must be n × d, got shape {x.shape}")
    lle_v = None if lle is None or (isinstance(lle, float) and math.isnan(lle)) else float(lle)
    keep = ~np.all(np.isnan(x), axis=0) if len(x) else np.zeros(x.shape[1], bool)
    x = x[:, keep]
    n = len(x)
    if x.shape[1] == 0 or n == 0:
        return Classification("failed", None, "no samples", lle_v)
    if not np.all(np.isfinite(x)):
        bad = int(np.argmax(~np.all(np.isfinite(x), axis=1)))
        return Classification("failed", None, f"non-finite sample at index {bad}", lle_v)
    if n < 8:
        return Classification("unconverged", None, f"only {n} samples (need ≥ 8)", lle_v)

    m = n // 2
    early, late = x[: n - m], x[n - m:]
    s_late = _scale(late, floor)
    kl = min(kmax, m // 2)
    e_late = _Returns(late, kl, s_late)
    k1 = e_late.first(eps1)
    if lle_time is not None and math.isfinite(lle_time) and lle_time > 0:
        lle_tol = max(lle_tol, LLE_NOISE / lle_time)
    unstable = lle_v is not None and lle_v > lle_tol
    lle_txt = "λ₁ not computed" if lle_v is None else f"λ₁ = {lle_v:.3g}"

    if k1 is not None:
        period, resolved = k1, bool(e_late[k1 - 1] <= eps2)
        if not resolved:
            split = e_late[k1 - 1]
            for q in range(2, kl // k1 + 1):
                e = e_late[q * k1 - 1]
                if e <= eps2 and e <= eps1 * split:
                    period, resolved = q * k1, True
                    break
        err = float(e_late[period - 1])
        lag = period * (m // period)
        d = float(np.max(np.abs(x[n - period:] - x[n - period - lag: n - lag]))) / s_late
        d_p = float(np.max(np.ptp(x[n - period:], axis=0))) / s_late
        how = (f"e_{period} = {err:.2g} ≤ ε₂" if resolved
               else f"e_{period} = {err:.2g} ≤ ε₁ but > ε₂ (resolved to ε₁ only)")
        if d > max(eps1 * d_p, eps2):
            return Classification(
                "unconverged", period,
                f"Period-{period} in the late window ({how}) but it moved by D = {d:.2g} of the "
                f"attractor scale since the early window, more than max(ε₁·d_p, ε₂) with cycle "
                f"size d_p = {d_p:.2g} (slow transient); {lle_txt}",
                lle_v, err, d, s_late)
        note = (f"; λ₁ = {lle_v:.3g} > 0: periodic on the sampled coordinates but unstable "
                "(e.g. across the symmetric subspace)" if unstable else f"; {lle_txt}")
        return Classification("P", period, f"Period-{period} ({how}, drift D = {d:.2g}){note}",
                              lle_v, err, d, s_late)

    s_early = _scale(early, floor)
    ke = min(kmax, len(early) // 2)
    k_e = _Returns(early, ke, s_early).first(eps1)
    if k_e is not None:
        return Classification(
            "unconverged", None,
            f"Period-{k_e} in the early window but no period ≤ {kl} in the late window "
            f"(the motion left a periodic orbit); {lle_txt}", lle_v, None, None, s_late)
    d_e = float(np.max(np.ptp(early, axis=0)))
    d_l = float(np.max(np.ptp(late, axis=0)))
    shift = float(np.max(np.abs(early.mean(axis=0) - late.mean(axis=0)))) / max(d_e, d_l, 1e-300)
    ratio = min(d_e, d_l) / max(d_e, d_l, 1e-300)
    if ratio < STAT_RATIO or shift > STAT_SHIFT:
        return Classification(
            "unconverged", None,
            f"non-periodic and non-stationary: extent ratio {ratio:.2g}, centroid shift "
            f"{shift:.2g} of the extent between the windows; {lle_txt}",
            lle_v, None, shift, s_late)
    emin = float(np.min(e_late.all())) if kl else float("nan")
    base = f"no period ≤ {kl} (min e_k = {emin:.2g} > ε₁)"
    if lle_v is None:
        return Classification("QP", None, f"{base}; λ₁ not computed, chaos not excluded",
                              None, emin, shift, s_late)
    if lle_v > lle_tol:
        return Classification("chaos", None, f"{base}, λ₁ = {lle_v:.3g} > {lle_tol:g}",
                              lle_v, emin, shift, s_late)
    if lle_v < -lle_tol:
        return Classification(
            "unconverged", None,
            f"{base} but λ₁ = {lle_v:.3g} < −{lle_tol:g}: contracting towards a periodic "
            f"attractor of period > {kl} or not yet reached", lle_v, emin, shift, s_late)
    return Classification("QP", None, f"{base}, |λ₁| = {abs(lle_v):.2g} ≤ {lle_tol:g}",
                          lle_v, emin, shift, s_late)
