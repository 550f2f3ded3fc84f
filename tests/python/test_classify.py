"""Classification of synthetic Poincaré sequences (gearsim.compute.classify): Period-k cycles, a
quasi-periodic circle rotation, the chaotic logistic map, slow transients, noise, the roles of
ε₁ and ε₂. No FMU needed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gearsim.compute.classify import Classification, classify

N = 1000  # samples per sequence (the paper's 1000 recorded periods)


def cycle(k: int, n: int = N, d: int = 4, seed: int = 0) -> np.ndarray:
    """k distinct random points in [−1, 1]^d, repeated: an exact Period-k sequence."""
    rng = np.random.default_rng(seed + k)
    pts = rng.uniform(-1.0, 1.0, (k, d))
    return pts[np.arange(n) % k]


def logistic(r: float, n: int = N, transient: int = 5000, x0: float = 0.3):
    """Samples of x ↦ r x (1 − x) after a transient, and its Lyapunov exponent
    λ = ⟨ln |r (1 − 2x)|⟩ over the samples (per iteration)."""
    x = x0
    for _ in range(transient):
        x = r * x * (1.0 - x)
    xs = np.empty(n)
    for i in range(n):
        x = r * x * (1.0 - x)
        xs[i] = x
    lle = float(np.mean(np.log(np.abs(r * (1.0 - 2.0 * xs)))))
    return xs, lle


@pytest.mark.parametrize("k", [1, 3, 8, 11])
def test_period_k_cycles(k):
    c = classify(cycle(k), lle=-0.01)
    assert isinstance(c, Classification)
    assert (c.cls, c.period) == ("P", k), c.detail
    assert c.label == f"P{k}"


def test_period_up_to_kmax_and_beyond():
    assert classify(cycle(64), -0.01).period == 64
    # A 70-cycle has no period ≤ kmax = 64: with λ₁ < 0 it is reported as not converged
    # (contracting towards a periodic attractor of period > kmax), never as a short period.
    c = classify(cycle(70), -0.01)
    assert c.cls == "unconverged" and c.period is None, c.detail


def test_logistic_periodic_windows():
    x3, lle3 = logistic(3.83)  # the period-3 window
    assert lle3 < 0
    assert (classify(x3, lle3).cls, classify(x3, lle3).period) == ("P", 3)
    x8, lle8 = logistic(3.56)  # after the third doubling: Period-8
    c = classify(x8, lle8)
    assert (c.cls, c.period) == ("P", 8), c.detail


def test_quasi_periodic_circle_rotation():
    rho = (math.sqrt(5.0) - 1.0) / 2.0  # golden-mean rotation number: never closes
    th = 2.0 * math.pi * rho * np.arange(N)
    x = np.c_[np.cos(th), np.sin(th)]
    c = classify(x, lle=0.0)
    assert c.cls == "QP" and c.period is None, c.detail
    # Without λ₁ a non-periodic sequence stays QP but says that chaos is not excluded.
    c = classify(x, lle=None)
    assert c.cls == "QP" and "not computed" in c.detail


def test_chaotic_logistic_map():
    x, lle = logistic(4.0)
    assert lle == pytest.approx(math.log(2.0), abs=0.05)
    c = classify(x, lle)
    assert c.cls == "chaos" and c.period is None, c.detail


def test_slow_transient_is_unconverged():
    # A Period-2 approached slowly: x_i = cycle + A e^{−i/400}. The late window alone returns
    # after 2 samples to within ε₁, but the cycle has moved since the early window.
    i = np.arange(N)
    x = cycle(2, d=2) + 0.2 * np.exp(-i / 400.0)[:, None]
    c = classify(x, lle=-0.001)
    assert c.cls == "unconverged" and c.period == 2, c.detail
    # The same orbit after the transient has died out is a Period-2.
    assert classify(cycle(2, d=2) + 0.2 * np.exp(-(i + 20000) / 400.0)[:, None], -0.001).cls == "P"


def test_slowly_decaying_spiral_is_not_a_long_period():
    # A fixed point approached along a slowly decaying spiral whose rotation nearly closes
    # after 7 samples: not a Period-7, and not converged.
    i = np.arange(N)
    z = 0.05 * 0.999 ** i * np.exp(2j * math.pi * i * (1.0 / 7.0 + 1e-4))
    x = np.c_[0.3 + z.real, 0.1 + z.imag]
    c = classify(x, lle=-1e-3)
    assert c.cls == "unconverged", c.detail


def test_period_k_with_noise_below_eps2():
    rng = np.random.default_rng(7)
    x = cycle(11)
    s = np.ptp(x, axis=0).max()
    noisy = x + 0.4e-4 * s * rng.uniform(-1.0, 1.0, x.shape)  # |Δ| ≤ 0.8·10⁻⁴ S < ε₂ S
    c = classify(noisy, lle=-0.01)
    assert (c.cls, c.period) == ("P", 11), c.detail
    assert "ε₁ only" not in c.detail
    # Noise between ε₂ and ε₁: still Period-11, flagged as resolved to ε₁ only.
    c = classify(x + 1e-3 * s * rng.uniform(-1.0, 1.0, x.shape), lle=-0.01)
    assert (c.cls, c.period) == ("P", 11) and "ε₁ only" in c.detail, c.detail


def test_eps2_tells_period_doubling_from_period_1():
    # A Period-2 whose two points are 10⁻³ of the scale apart: within ε₁ of a Period-1, but
    # resolved by ε₂ as the Period-2 it is (the onset of a period doubling).
    x = np.tile([[0.5, 0.2], [0.5005, 0.2]], (N // 2, 1))
    c = classify(x, lle=-0.01)
    assert (c.cls, c.period) == ("P", 2), c.detail
    # Closer than ε₂: a Period-1 at this resolution.
    y = np.tile([[0.5, 0.2], [0.5 + 1e-6, 0.2]], (N // 2, 1))
    assert classify(y, lle=-0.01).period == 1


def test_unstable_periodic_orbit_is_reported_with_its_exponent():
    # model.md §11: a Period-1 on the symmetric subspace with λ₁ > 0 stays P, and says so.
    c = classify(cycle(1), lle=0.027)
    assert (c.cls, c.period) == ("P", 1)
    assert "unstable" in c.detail and c.lle == pytest.approx(0.027)


def test_leaving_a_periodic_orbit_is_unconverged():
    # Periodic in the early window, chaotic in the late one (an unstable orbit left behind).
    x, lle = logistic(4.0)
    seq = np.r_[np.full(N // 2, 0.75), x[: N // 2]]
    c = classify(seq, lle)
    assert c.cls == "unconverged", c.detail


def test_contracting_but_not_periodic_is_unconverged():
    rho = (math.sqrt(5.0) - 1.0) / 2.0
    th = 2.0 * math.pi * rho * np.arange(N)
    x = np.c_[np.cos(th), np.sin(th)]
    assert classify(x, lle=-0.05).cls == "unconverged"


def test_lle_zero_band_widens_with_a_short_window():
    rho = (math.sqrt(5.0) - 1.0) / 2.0
    th = 2.0 * math.pi * rho * np.arange(N)
    x = np.c_[np.cos(th), np.sin(th)]
    assert classify(x, lle=0.003).cls == "chaos"
    assert classify(x, lle=0.003, lle_time=600.0).cls == "QP"  # 2/600 > 0.003


def test_failed_and_degenerate_inputs():
    x = cycle(3)
    x[500, 1] = np.nan
    assert classify(x, -0.01).cls == "failed"
    # A column that is all NaN (e.g. an FMU without the rate) is ignored.
    y = np.c_[cycle(3, d=1), np.full(N, np.nan)]
    assert classify(y, -0.01).period == 3
    assert classify(np.empty((0, 2)), None).cls == "failed"
    assert classify(cycle(1, n=5), None).cls == "unconverged"
    # A 1-D sequence is one coordinate.
    assert classify(cycle(3, d=1)[:, 0], -0.01).period == 3


@pytest.mark.parametrize("n, d, kmax", [(100, 4, 50), (500, 4, 64), (17, 2, 8), (9, 1, 4)])
def test_return_errors_all_at_once_are_those_of_one_lag_at_a_time(n, d, kmax):
    """The return errors computed in one pass (all lags at once) are, bit for bit, the
    definition's max over i, j of |W[i+k, j] − W[i, j]| / S taken lag by lag, asked for in any
    order."""
    from gearsim.compute.classify import _Returns

    w = np.random.default_rng(n * d).standard_normal((n, d))
    s = 0.7
    want = [float(np.max(np.abs(w[k:] - w[:-k]))) / s for k in range(1, kmax + 1)]
    assert _Returns(w, kmax, s).all().tolist() == want
    r = _Returns(w, kmax, s)
    assert [r[i] for i in reversed(range(kmax))] == want[::-1]
    assert _Returns(w, kmax, s).first(max(want) * 2) == 1
    assert _Returns(w, kmax, s).first(min(want) / 2) is None
