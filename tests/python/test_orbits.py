"""Periodic orbits by Newton shooting and their continuation (``gear orbit``, ``gear
continue``; :mod:`gearsim.orbits`), checked against what is known exactly and against the
sweeps.

SpurGearPair, x″ + 2ζx′ + (1 + α cos Ωτ) f(x) = F_m + F_a Ω² cos Ωτ with the dead zone |x| ≤ 1
(model.md §14), in units where the contact stiffness and the half backlash are 1, time τ:

- in contact without impact (α = 0) the motion about x = 1 + F_m is the linear oscillator
  y″ + 2ζy′ + y = F_a Ω² cos Ωτ, whose Floquet multipliers over one period T = 2π/Ω are
  exp((−ζ ± i√(1 − ζ²)) T) and whose steady amplitude is A = F_a Ω²/√((1 − Ω²)² + (2ζΩ)²);
- so the no-impact branch grazes the boundary x = 1 where A(Ω) = F_m (the smallest distance
  min x − 1 = F_m − A goes through 0);
- past it the branch loses contact and, softening, folds twice: an up-sweep jumps at the
  upper fold, a down-sweep leaves the contact-loss branch at the lower fold (jump-down);
- at F_a = 0.2 a period-doubling cascade, P1 → P2 → P4 → P8, which the sweep's
  classification shows on either side of each PD point.

The long form (the whole cascade with branch switching) runs with ``GEARSIM_SLOW=1``.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from gearsim.cli import main
from gearsim.compute.sweep import orbit_diagram
from gearsim.fmu import GearFMU
from gearsim.orbits.continuation import Continuation
from gearsim.orbits.shooting import PoincareMap, newton, orbit_path
from gearsim.paths import REPO_ROOT

SPUR = REPO_ROOT / "target" / "fmu" / "SpurGearPair.fmu"
GEAR = REPO_ROOT / "target" / "fmu" / "CombiningGear.fmu"
ZETA, FM, FA = 0.05, 0.1, 0.02

slow = pytest.mark.skipif(not os.environ.get("GEARSIM_SLOW"),
                          reason="long form: set GEARSIM_SLOW=1")


def amplitude(w: float, fa: float = FA, zeta: float = ZETA) -> float:
    return fa * w * w / math.sqrt((1 - w * w) ** 2 + (2 * zeta * w) ** 2)


def bisect(f, a: float, b: float) -> float:
    for _ in range(200):
        m = 0.5 * (a + b)
        if (f(a) > 0) == (f(m) > 0):
            a = m
        else:
            b = m
    return 0.5 * (a + b)


@pytest.fixture(scope="module")
def spur():
    if not SPUR.is_file():
        pytest.fail(f"{SPUR} not found: run ./scripts/package first", pytrace=False)
    g = GearFMU(SPUR, instance_name="orbits")
    yield g
    g.close()


def _continue(g, lo, hi, settings=None, **kw):
    c = Continuation(g, settings or {}, "omega", lo, hi, **kw)
    pm = c.pmap(1)
    g.reset({**(settings or {}), "omega": lo})
    g.advance(300)
    orbit = newton(pm, pm.read(), {"omega": lo})
    start = c.point(orbit.x, lo, 1)
    assert start is not None
    c.run(start, 1.0 if hi > lo else -1.0)
    return c


def _events(c, kind, period=None):
    return sorted(e.point.p for b in c.branches for e in b.events
                  if e.kind == kind and (period is None or e.point.period == period))


# ------------------------------------------------------------------------------------------------
# SpurGearPair: exact answers
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("omega", [0.5, 0.8, 1.3])
def test_linear_period1_multipliers_are_those_of_the_damped_oscillator(spur, omega):
    pm = PoincareMap(spur, {"omega": omega, "steps_per_period": 256}, 1)
    orbit = newton(pm, [1.0 + FM, 0.0])
    assert orbit.residual <= 1e-10
    T = 2 * math.pi / omega
    exact = np.exp((-ZETA + 1j * math.sqrt(1 - ZETA**2)) * T)
    mus = orbit.multipliers
    assert abs(mus[0] - exact) < 2e-6 or abs(mus[0] - exact.conjugate()) < 2e-6, (mus, exact)
    assert abs(mus[0] - mus[1].conjugate()) < 1e-12
    # Liouville: det DP = exp(−2ζT) (the divergence is −2ζ everywhere).
    assert np.prod(mus).real == pytest.approx(math.exp(-2 * ZETA * T), rel=1e-6)
    assert orbit.stable
    # In contact, no impact: min x − 1 = F_m − A.
    path = orbit_path(pm, orbit.x)
    assert path.drive_margin[0] == pytest.approx(FM - amplitude(omega), abs=1e-6)
    assert path.min_distance == pytest.approx(FM - amplitude(omega), abs=1e-6)


def test_continuation_reproduces_the_analytic_grazing_frequency(spur):
    exact = bisect(lambda w: amplitude(w) - FM, 0.5, 1.0)  # 0.925182
    c = _continue(spur, 0.5, 0.93)
    grazing = [e for e in c.branches[0].events if e.kind == "grazing"]
    assert len(grazing) == 1 and "x = +b" in grazing[0].detail
    assert grazing[0].point.p == pytest.approx(exact, abs=2e-6)
    assert abs(grazing[0].point.path.min_distance) < 1e-5
    # The no-impact branch before it is stable, with complex multipliers of modulus e^{−ζT}.
    first = c.branches[0].points[0]
    assert first.stable and abs(abs(first.multipliers[0]) - math.exp(-ZETA * 2 * math.pi / 0.5)) \
        < 1e-5


def _jump(points) -> tuple[float, float]:
    """The two consecutive sweep values between which the sample jumps most."""
    y = np.array([p.samples[-1, 0] for p in points])
    i = int(np.argmax(np.abs(np.diff(y))))
    return points[i].value, points[i + 1].value


def test_folds_of_the_contact_loss_branch_agree_with_the_sweeps_jumps(spur):
    c = _continue(spur, 0.85, 0.96)
    folds = _events(c, "fold")
    assert len(folds) == 2, folds  # 0.88720 and 0.92688
    lower, upper = folds
    # Between the folds the middle part of the branch is unstable, one real multiplier > 1.
    middle = [p for p in c.branches[0].points if lower < p.p < upper and not p.stable]
    assert middle and all(p.signature.n_pos == 1 for p in middle)
    step = 0.0025
    # Up-sweep from the no-impact branch (started below the lower fold).
    up = orbit_diagram(spur, "omega", np.arange(0.86, 0.9451, step), n=16, Ttr=300,
                       direction="up", lyapunov=0)
    a, b = _jump(up)
    assert a < upper < b, (a, upper, b)
    # Down-sweep from the contact-loss branch (started above the upper fold).
    down = orbit_diagram(spur, "omega", np.arange(0.87, 0.9601, step), n=16, Ttr=300,
                         direction="down", lyapunov=0)
    a, b = _jump(down)
    assert b < lower < a, (b, lower, a)


def test_period_doubling_agrees_with_the_sweeps_classification(spur):
    settings = {"Fa": 0.2}
    c = _continue(spur, 0.6, 0.85, settings, switch=False)
    pds = [e for b in c.branches for e in b.events if e.kind == "PD"]
    assert len(pds) == 1
    pd = pds[0]
    assert abs(pd.multiplier + 1) < 1e-4
    assert 0.79 < pd.point.p < 0.80  # 0.794632
    sw = orbit_diagram(spur, "omega", [pd.point.p - 0.01, pd.point.p + 0.01], n=64, Ttr=500,
                       settings=settings, lyapunov=0)
    assert [(p.classification.cls, p.classification.period) for p in sw] == [("P", 1),
                                                                            ("P", 2)]


@slow
def test_period_doubling_cascade_is_followed_by_branch_switching(spur):
    settings = {"Fa": 0.2}
    c = _continue(spur, 0.6, 1.03, settings, max_period=8)
    # The cascade along the attracting orbits: the PD of P1, of the stable P2 and of P4.
    p1 = _events(c, "PD", 1)
    assert len(p1) == 1
    p2 = [p for p in _events(c, "PD", 2) if 0.95 < p < 0.96]
    p4 = [p for p in _events(c, "PD", 4) if 1.0 < p < 1.02]
    assert len(p2) == 1 and len(p4) == 1, (_events(c, "PD", 2), _events(c, "PD", 4))
    # Fresh starts from rest on either side (just below the P2 doubling, at 0.935–0.945,
    # the rest state runs into another attractor: the P2 there is not the only one).
    expect = [(p1[0] - 0.01, 1), (p1[0] + 0.01, 2), (p2[0] + 0.005, 4), (p4[0] - 0.005, 4),
              (p4[0] + 0.005, 8)]
    sw = orbit_diagram(spur, "omega", [v for v, _ in expect], n=64, Ttr=1000,
                       settings=settings, lyapunov=0, u0=None)
    assert [p.classification.period for p in sw] == [k for _, k in expect]
    assert any(b.period == 8 for b in c.branches)


# ------------------------------------------------------------------------------------------------
# The commands
# ------------------------------------------------------------------------------------------------


def test_orbit_command_writes_orbit_json(tmp_path, capsys):
    out = tmp_path / "orbit"
    assert main(["orbit", str(SPUR), "--set", "omega=0.8", "--transient", "200",
                 "--out", str(out)]) == 0
    rec = json.loads((out / "orbit.json").read_text())
    for key in ("period", "fixed_point", "multipliers", "stable", "residual", "iterations",
                "leading_eigenvector", "min_distance"):
        assert key in rec, key
    assert rec["period"] == 1 and rec["stable"] is True
    assert set(rec["fixed_point"]) == {"x", "x_rate"}
    moduli = [math.hypot(*m) for m in rec["multipliers"]]
    assert moduli == sorted(moduli, reverse=True)
    assert rec["residual"] <= 1e-10
    assert rec["min_distance"] == pytest.approx(FM - amplitude(0.8), abs=1e-6)
    assert set(rec["leading_eigenvector"]) == {"x", "x_rate"}
    # Complex multipliers of modulus e^{−ζT}: the exponent is −ζ (λ₁ of model.md §14).
    assert rec["leading_exponent"] == pytest.approx(-ZETA, abs=1e-5)


def test_newton_failure_is_a_clear_error(tmp_path, capsys):
    out = tmp_path / "orbit"
    # From the gap (x = 0) in the cascade's region: one iteration cannot converge.
    code = main(["orbit", str(SPUR), "--set", "omega=1.0", "Fa=0.2", "--period", "1",
                 "--transient", "0", "--start", "x=0", "x_rate=0", "--max-iter", "1",
                 "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 3
    assert "gear orbit: no Period-1 orbit found" in err and "Newton did not converge" in err
    assert "residual" in err and "after 1 iterations" in err
    assert not (out / "orbit.json").exists()


def test_continue_command_writes_its_files(tmp_path):
    out = tmp_path / "cont"
    assert main(["continue", str(SPUR), "--param", "omega:0.85:0.95", "--transient", "300",
                 "--quiet", "--out", str(out)]) == 0
    branch = (out / "branch.csv").read_text().splitlines()
    assert branch[0].startswith("value,period,stable,y,y_rate,max_multiplier")
    bifs = (out / "bifurcations.csv").read_text().splitlines()
    assert bifs[0].startswith("type,value,period,multiplier_re,multiplier_im")
    kinds = [row.split(",")[0] for row in bifs[1:]]
    assert kinds.count("grazing") == 1 and kinds.count("fold") == 2, kinds
    assert (out / "branch.png").stat().st_size > 10_000
    meta = json.loads((out / "meta.json").read_text())
    assert meta["status"] == "complete" and meta["seconds_per_step"] > 0
    assert not list(out.glob("*.part"))


@pytest.mark.parametrize("argv, message", [
    (["--param", "omega:1:1"], "--param: omega:1:1: START and END different"),
    (["--param", "omega:0.5"], "--param: omega:0.5: NAME:START:END"),
    (["--param", "omegaa:0.5:1"], "did you mean omega"),
    (["--param", "omega:-1:1"], "--param omega START"),
    (["--param", "omega:0.5:1", "--period", "0"], "--period: 0: a whole number in [1, 4096]"),
    (["--param", "omega:0.5:1", "--step", "0.5", "--max-step", "0.1"],
     "--step: 0.5: between --min-step"),
    (["--param", "omega:0.5:1", "--max-period", "1", "--period", "2"], "--max-period"),
    (["--param", "omega:0.5:1", "--sweep", "/nonexistent"], "--sweep: /nonexistent"),
    (["--param", "omega:0.5:1", "--start", "nosuch=1"], "--start"),
])
def test_continue_refuses_bad_options(tmp_path, capsys, argv, message):
    out = tmp_path / "cont"
    with pytest.raises(SystemExit) as e:
        main(["continue", str(SPUR), *argv, "--out", str(out)])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1, err
    assert not out.exists()


# ------------------------------------------------------------------------------------------------
# Two parameters
# ------------------------------------------------------------------------------------------------


def test_the_pd_curve_in_two_parameters_is_the_p1_p2_boundary(spur):
    from gearsim.orbits.curves import trace_curve

    settings = {"Fa": 0.2}
    c = _continue(spur, 0.7, 0.85, settings, switch=False)
    pd = [e for e in c.branches[0].events if e.kind == "PD"][0]
    curve = trace_curve(c.pmap(1), "PD", "omega", "Fa", pd.point.x, pd.point.p, 0.2, 0.3,
                        steps=4)
    assert curve.stop_reason == "reached Fa = 0.3" and len(curve.points) == 5
    omegas = [p.a for p in curve.points]
    assert omegas == sorted(omegas, reverse=True)  # 0.7946 at Fa = 0.2 … 0.6460 at 0.3
    for p in curve.points[1::2]:
        assert abs(p.multiplier + 1) < 1e-6
        sw = orbit_diagram(spur, "omega", [p.a - 0.01, p.a + 0.01], n=64, Ttr=500,
                           settings={"Fa": p.b}, lyapunov=0, u0=None)
        assert [q.classification.period for q in sw] == [1, 2], (p.a, p.b)


def test_curves_command_writes_its_files(tmp_path, capsys):
    cont = tmp_path / "cont"
    assert main(["continue", str(SPUR), "--set", "Fa=0.2", "--param", "omega:0.7:0.85",
                 "--no-switch", "--quiet", "--out", str(cont)]) == 0
    out = tmp_path / "curves"
    assert main(["curves", "--from", str(cont), "--param2", "Fa:0.25", "--steps", "2",
                 "--quiet", "--out", str(out)]) == 0
    rows = (out / "curves.csv").read_text().splitlines()
    assert rows[0] == "type,x,y,curve,period,multiplier_re,multiplier_im"
    assert len(rows) == 4 and all(r.startswith("PD,") for r in rows[1:])
    assert (out / "curves.png").is_file()
    for argv, message in ((["--param2", "omega:1"], "a Real parameter other than the "
                                                    "continued omega"),
                          (["--param2", "Fa"], "NAME:END"),
                          (["--param2", "Fa:0.3", "--types", "NS"], "--types: NS")):
        with pytest.raises(SystemExit) as e:
            main(["curves", "--from", str(cont), *argv, "--out", str(tmp_path / "x")])
        assert e.value.code == 2 and message in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["curves", "--from", str(tmp_path), "--param2", "Fa:0.3", "--out",
              str(tmp_path / "x")])
    assert "completed `gear continue`" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------------
# CombiningGear (the complete state: state[1] … state[22])
# ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def gear():
    if not GEAR.is_file():
        pytest.fail(f"{GEAR} not found: run ./scripts/package first", pytrace=False)
    g = GearFMU(GEAR, instance_name="orbits-gear")
    if "state[1]" not in g.variables:
        g.close()
        pytest.skip("this CombiningGear has no state[i] start values")
    yield g
    g.close()


def _gear_orbit(g, settings, transient, jacobian="auto"):
    pm = PoincareMap(g, settings, 1, jacobian=jacobian)
    g.reset(settings)
    g.advance(transient)
    return pm, newton(pm, pm.read(), tol=1e-10)


def test_the_symmetric_period1_at_the_defaults_is_unstable_across_the_symmetric_subspace(gear):
    pm, orbit = _gear_orbit(gear, {}, 1500)
    labels = pm.layout.labels
    i13, i23 = labels.index("delta13"), labels.index("delta23")
    # On the symmetric subspace: Δ13 = Δ23.
    assert orbit.x[i13] == pytest.approx(orbit.x[i23], abs=1e-9)
    mu = orbit.multipliers[0]
    # Real and outside the unit circle (it is negative: −1.191, a flip across the subspace);
    # ln|μ|/T is the λ₁ = +0.027 of the symmetric run (model.md §11), T = 2π/ω = 2π.
    assert abs(mu.imag) < 1e-9 and abs(mu.real) > 1.0, orbit.multipliers[:4]
    assert math.log(abs(mu)) / (2 * math.pi) == pytest.approx(0.027, abs=0.002)
    assert not orbit.stable
    v = orbit.leading_vector.real
    # Antisymmetric: Δ13 and Δ23 (and their rates) opposite.
    assert abs(v[i13]) > 0.05 * np.max(np.abs(v))
    assert v[i13] == pytest.approx(-v[i23], rel=1e-4, abs=1e-9)
    j13, j23 = labels.index("delta13_rate"), labels.index("delta23_rate")
    assert v[j13] == pytest.approx(-v[j23], rel=1e-4, abs=1e-9)
    # Every other multiplier inside the unit circle: unstable only across the subspace.
    assert np.all(np.abs(orbit.multipliers[1:]) < 1.0)


def test_a_stable_period1_at_omega_1_9_en_1(gear):
    _, orbit = _gear_orbit(gear, {"omega": 1.9, "En": 1.0}, 1000)
    assert orbit.residual <= 1e-10 and orbit.stable
    # The slow modes: the leading multiplier is close to the unit circle (λ₁ ≈ −9·10⁻⁴).
    assert 0.98 < abs(orbit.multipliers[0]) < 1.0


# ------------------------------------------------------------------------------------------------
# The FMU's monodromy outputs against difference quotients of the map
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which, settings, transient", [
    ("spur", {"omega": 0.8}, 300),                 # in contact
    ("spur", {"omega": 0.95}, 300),                # the contact-losing orbit
    ("spur", {"omega": 1.2, "Fa": 0.2}, 300),      # chaotic: a point on the attractor
    ("gear", {"omega": 1.9, "En": 1.0}, 500),
    ("gear", {}, 500),
])
def test_monodromy_outputs_agree_with_difference_quotients(request, which, settings,
                                                           transient):
    g = request.getfixturevalue(which)
    if "monodromy[1,1]" not in g.variables:
        pytest.skip(f"this {g.path.stem} has no monodromy outputs")
    fmu = PoincareMap(g, settings, 1, jacobian="fmu")
    fd = PoincareMap(g, settings, 1, jacobian="central")
    g.reset(settings)
    g.advance(transient)
    x = fmu.read()
    if which == "gear" and not settings:
        # At the defaults the trajectory lies on the symmetric subspace, where both meshes
        # cross at the same instant and the perturbed runs of the difference quotients locate
        # two near-simultaneous crossings one after the other: a kink of the computed map of
        # order 1e-3 (model.md §16). The matrix is compared just off the subspace.
        x = np.array(x, dtype=float)
        x[list(fmu.layout.labels).index("delta23")] += 0.01
    px1, m1 = fmu.with_jacobian(x)
    px2, m2 = fd.with_jacobian(x)
    np.testing.assert_allclose(px1, px2, rtol=0, atol=1e-12)  # the map itself unchanged
    scale = np.max(np.abs(m2))
    assert np.max(np.abs(m1 - m2)) <= 1e-5 * scale, np.max(np.abs(m1 - m2)) / scale
