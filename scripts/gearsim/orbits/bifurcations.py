"""What changes between two points of a branch: the Floquet multipliers' positions against the
unit circle, the direction of the branch in the parameter, and the distances to the backlash
boundaries; the events these changes mean.

The multipliers μ of a Period-k orbit (eigenvalues of DPᵏ) are counted by where they leave the
unit circle (:class:`Signature`): real ones beyond +1 (``n_pos``), real ones beyond −1
(``n_neg``), complex ones outside (``n_cplx``, both of each pair). Between two points:

- **PD** (period doubling): ``n_neg`` changes by an odd number — a real multiplier passed −1;
- **fold** (saddle-node): the branch turns back in the parameter (the tangent's parameter
  component changes sign); a real multiplier passes +1 there;
- **BP** (branch point): ``n_pos`` changes by an odd number without a fold — a real multiplier
  passes +1 and the branch goes on (a pitchfork, e.g. the symmetric orbit of CombiningGear
  losing stability across the symmetric subspace);
- **NS** (Neimark–Sacker): the number of multipliers outside the circle changes by what neither
  of the above explains — a complex pair crossed it (a pair meeting on the real axis outside
  the circle changes ``n_cplx`` and ``n_pos`` by 2 each and is no event);
- **grazing**: a distance to a backlash boundary changes sign (min Δ − b: the orbit starts to
  leave drive-side contact; min Δ + b: it starts to strike the back flank).

Each event is located between the two points by bisection of the arclength step on the same
predicate (:func:`same_side`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

__all__ = ["Signature", "signature", "events_between", "same_side", "crossing_multiplier",
           "EVENT_TYPES"]

#: Event types, as written to bifurcations.csv.
EVENT_TYPES = ("PD", "fold", "BP", "NS", "grazing")

#: A multiplier with |Im μ| ≤ IMAG_TOL·max(1, |μ|) counts as real.
IMAG_TOL = 1e-8


@dataclasses.dataclass(frozen=True)
class Signature:
    """Multipliers outside the unit circle: real beyond +1, real beyond −1, complex."""

    n_pos: int
    n_neg: int
    n_cplx: int

    @property
    def unstable(self) -> int:
        return self.n_pos + self.n_neg + self.n_cplx


def _is_real(mu: complex) -> bool:
    return abs(mu.imag) <= IMAG_TOL * max(1.0, abs(mu))


def signature(multipliers: Sequence[complex]) -> Signature:
    """The :class:`Signature` of ``multipliers``."""
    pos = neg = cplx = 0
    for mu in multipliers:
        mu = complex(mu)
        if abs(mu) <= 1.0:
            continue
        if _is_real(mu):
            if mu.real > 0:
                pos += 1
            else:
                neg += 1
        else:
            cplx += 1
    return Signature(pos, neg, cplx)


def events_between(sa: Signature, sb: Signature, dp_a: float, dp_b: float,
                   margins_a: Sequence[float], margins_b: Sequence[float]) -> list[tuple[str, int]]:
    """The events between points a and b: ``(type, index)`` with index the margin's for
    ``grazing`` (else 0). ``dp_*``: the tangent's parameter component; ``margins_*``: the
    distances to the boundaries (drive then back side of every contact)."""
    out: list[tuple[str, int]] = []
    d_neg = sb.n_neg - sa.n_neg
    d_pos = sb.n_pos - sa.n_pos
    pd = d_neg % 2 == 1
    fold = dp_a * dp_b < 0
    bp = d_pos % 2 == 1 and not fold
    if pd:
        out.append(("PD", 0))
    if fold:
        out.append(("fold", 0))
    if bp:
        out.append(("BP", 0))
    explained = (int(math.copysign(1, d_neg)) if pd else 0) + \
        (int(math.copysign(1, d_pos)) if (d_pos % 2 == 1) else 0)
    if sb.unstable - sa.unstable - explained != 0 and sb.n_cplx != sa.n_cplx:
        out.append(("NS", 0))
    for j, (ma, mb) in enumerate(zip(margins_a, margins_b)):
        if (ma > 0) != (mb > 0):
            out.append(("grazing", j))
    return out


def same_side(kind: str, index: int, sa: Signature, s: Signature, dp_a: float, dp: float,
              margin_a: float, margin: float) -> bool:
    """True if a point (signature ``s``, tangent component ``dp``, margin ``margin``) lies on
    the same side of the event ``kind`` as point a."""
    if kind == "PD":
        return (s.n_neg - sa.n_neg) % 2 == 0
    if kind == "fold":
        return dp * dp_a > 0
    if kind == "BP":
        return (s.n_pos - sa.n_pos) % 2 == 0
    if kind == "NS":
        return s.n_cplx == sa.n_cplx
    if kind == "grazing":
        return (margin > 0) == (margin_a > 0)
    raise ValueError(kind)


def crossing_multiplier(kind: str, multipliers: Sequence[complex]) -> complex:
    """The multiplier an event is about: the real one nearest −1 (PD), nearest +1 (fold, BP),
    the complex one (Im > 0) nearest the unit circle (NS), the leading one (grazing)."""
    mus = [complex(m) for m in multipliers]
    if kind == "PD":
        return min(mus, key=lambda m: abs(m + 1))
    if kind in ("fold", "BP"):
        return min(mus, key=lambda m: abs(m - 1))
    if kind == "NS":
        cplx = [m for m in mus if m.imag > 0 and not _is_real(m)]
        return min(cplx or mus, key=lambda m: abs(abs(m) - 1))
    return max(mus, key=abs)


def leading(multipliers: Sequence[complex]) -> float:
    """max |μ|."""
    return float(np.max(np.abs(np.asarray(multipliers))))
