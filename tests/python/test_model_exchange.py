"""Model Exchange through fmpy: the importer's own solver (CVode) integrates the FMUs.

Both FMUs declare ``<ModelExchange>`` beside ``<CoSimulation>`` with the same model
identifier, binary and variable table. Checks:

- the description: the capability flags, the state vector (25 states of CombiningGear, 3 of
  SpurGearPair) and its derivatives, the event indicators (the backlash boundaries);
- ``simulate_fmu(fmi_type='ModelExchange')`` with the defaults runs, and every change of a
  contact state in the result sits at a state event (fmpy records two rows at an event);
- an independent integration: CVode (BDF, rtol = atol = 1e-10 with the nominals 1) on the
  Model Exchange FMU against the Co-Simulation FMU's located Gill stepping at 1024 substeps
  per mesh period, sampled at t = k mesh_period on periodic cases: the samples agree to
  better than 1e-6 (about 2e-7 measured), and both see the same number of contact changes
  per mesh;
- bad inputs are refused with the same messages as in Co-Simulation; the settings that need
  the FMU's own stepper (the Lyapunov and energy companions) are refused in Model Exchange;
- ``fmi2GetDirectionalDerivative`` (fmpy's ``getDirectionalDerivative``): the Jacobian of the
  derivatives with respect to the states equals central difference quotients of
  ``fmi2GetDerivatives`` through ``fmi2SetContinuousStates`` in every contact mode and at
  several phases; bad value references are refused with a message.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Model

from gearfmu import GearSlave, fmu_path, recorder, unpack

SPUR = fmu_path().parent / "SpurGearPair.fmu"
POINCARE = ("delta13", "delta13_rate", "delta23", "delta23_rate")
#: A periodic CombiningGear cell, stable in every direction (model.md §8: λ₁ ≈ −9e-4).
PERIODIC = {"omega": 1.9, "En": 1.0}
RTOL = 1e-10


@pytest.fixture(scope="module")
def spur(tmp_path_factory):
    if not SPUR.is_file():
        pytest.fail(f"{SPUR} not found: run ./scripts/package first", pytrace=False)
    return unpack(SPUR, tmp_path_factory.mktemp("SpurGearPair"))


def events_and_changes(result, contacts):
    """Times of the state events (two rows at one time) and, per contact output, whether
    each change of its value lies next to an event row."""
    t = result["time"]
    event_rows = np.flatnonzero(np.diff(t) == 0)
    event_times = set(t[event_rows])
    changes = {}
    for c in contacts:
        rows = np.flatnonzero(np.diff(result[c]) != 0)
        changes[c] = [(t[j] in event_times) or (t[j + 1] in event_times) for j in rows]
    return event_times, changes


def cs_run(fmu, settings, periods, substeps_per_sample, steps_per_period=1024, contacts=()):
    """Co-Simulation reference: located Gill at ``steps_per_period``, one doStep per
    1/substeps_per_sample of a mesh period; the Poincaré samples at t = k mesh_period and the
    number of changes of each contact output."""
    gear = GearSlave(fmu, name="cs-reference")
    try:
        gear.set(steps_per_period=steps_per_period, **settings)
        gear.initialize()
        period = gear.get("mesh_period")
        names = POINCARE if fmu.model_identifier == "CombiningGear" else ("x", "x_rate")
        last = [gear.get(c) for c in contacts]
        changes = [0] * len(contacts)
        samples = []
        for _ in range(periods):
            for _ in range(substeps_per_sample):
                gear.step(period / substeps_per_sample)
                now = [gear.get(c) for c in contacts]
                changes = [n + (a != b) for n, a, b in zip(changes, now, last)]
                last = now
            samples.append(gear.get_reals(names))
        return period, np.array(samples), changes
    finally:
        gear.close()


def me_run(path, settings, periods, period, names, rtol=RTOL, extra=()):
    result = simulate_fmu(str(path), fmi_type="ModelExchange", start_values=settings,
                          stop_time=periods * period, output_interval=period,
                          relative_tolerance=rtol, output=list(names) + list(extra))
    t = result["time"]
    samples = []
    for k in range(1, periods + 1):
        rows = np.flatnonzero(np.abs(t - k * period) <= 1e-9 * period)
        assert len(rows) > 0, f"no sample at t = {k} mesh periods"
        samples.append([result[n][rows[-1]] for n in names])
    return result, np.array(samples)


# --------------------------------------------------------------------------------------------
# The description
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which, states, indicators", [("gear", 25, 4), ("spur", 3, 2)])
def test_both_interfaces_share_identifier_binary_and_table(fmu, spur, which, states, indicators):
    md = (fmu if which == "gear" else spur).model_description
    me, cs = md.modelExchange, md.coSimulation
    assert me is not None and cs is not None
    assert me.modelIdentifier == cs.modelIdentifier == md.modelName
    assert me.canGetAndSetFMUstate and me.canSerializeFMUstate
    assert not me.needsCompletedIntegratorStep
    assert not me.needsExecutionTool and not me.canBeInstantiatedOnlyOncePerProcess
    # The Jacobian of the derivatives is provided in Model Exchange only (a Co-Simulation
    # instance refuses fmi2GetDirectionalDerivative).
    assert me.providesDirectionalDerivative and not cs.providesDirectionalDerivative
    assert md.numberOfEventIndicators == indicators
    assert md.numberOfContinuousStates == states
    derivatives = md.derivatives
    assert len(derivatives) == states
    for d in derivatives:
        assert d.variable.derivative is not None
        assert d.variable.derivative.variability == "continuous"
        assert d.variable.name == f"der({d.variable.derivative.name})"


# --------------------------------------------------------------------------------------------
# simulate_fmu with the defaults
# --------------------------------------------------------------------------------------------


def test_simulate_model_exchange_with_defaults_fires_an_event_at_every_crossing(fmu):
    result = simulate_fmu(str(fmu.path), fmi_type="ModelExchange",
                          output=["delta13", "delta23", "contact13", "contact23", "phase"])
    period = float(read_model_description(str(fmu.path)).defaultExperiment.stepSize)
    assert result["time"][-1] == pytest.approx(300 * period, rel=1e-12)
    events, changes = events_and_changes(result, ("contact13", "contact23"))
    for c, at_event in changes.items():
        # From rest the meshes go into and out of contact every period.
        assert len(at_event) > 300, (c, len(at_event))
        assert all(at_event), f"{c}: {at_event.count(False)} changes away from an event"
    assert len(events) >= max(len(v) for v in changes.values())
    # The output phase stays in [0, 2 pi) though the importer integrates phi unwrapped.
    assert np.all((result["phase"] >= 0) & (result["phase"] < 2 * np.pi))
    assert np.all(np.isfinite(result["delta13"]))


def test_simulate_spur_gear_pair_with_defaults(spur):
    result = simulate_fmu(str(spur.path), fmi_type="ModelExchange", output=["x", "contact"])
    events, changes = events_and_changes(result, ("contact",))
    assert len(changes["contact"]) > 0 and all(changes["contact"])
    assert np.all(np.isfinite(result["x"]))


# --------------------------------------------------------------------------------------------
# CVode on Model Exchange against located Gill in Co-Simulation
# --------------------------------------------------------------------------------------------


def test_cvode_agrees_with_located_gill_on_the_poincare_section(fmu):
    periods = 40
    period, gill, cs_changes = cs_run(fmu, PERIODIC, periods, 256,
                                      contacts=("contact13", "contact23"))
    result, cvode = me_run(fmu.path, PERIODIC, periods, period, POINCARE,
                           extra=("contact13", "contact23"))
    difference = np.abs(cvode - gill).max()
    print(f"CombiningGear {PERIODIC}, {periods} periods, rtol {RTOL:g}: "
          f"largest Poincare difference {difference:.3g}")
    assert difference < 1e-6
    # Impacts every period: the sample is far from trivially equal.
    assert np.ptp(gill[:, 0]) > 0.1
    _, changes = events_and_changes(result, ("contact13", "contact23"))
    assert [len(changes[c]) for c in ("contact13", "contact23")] == cs_changes
    assert all(changes["contact13"]) and all(changes["contact23"])


def test_spur_gear_pair_cvode_agrees_with_located_gill(spur):
    periods = 60
    period, gill, cs_changes = cs_run(spur, {}, periods, 256, contacts=("contact",))
    result, cvode = me_run(spur.path, {}, periods, period, ("x", "x_rate"), extra=("contact",))
    difference = np.abs(cvode - gill).max()
    print(f"SpurGearPair defaults, {periods} periods, rtol {RTOL:g}: "
          f"largest Poincare difference {difference:.3g}")
    assert difference < 1e-6
    _, changes = events_and_changes(result, ("contact",))
    assert len(changes["contact"]) == cs_changes[0] and all(changes["contact"])


# --------------------------------------------------------------------------------------------
# Refusals
# --------------------------------------------------------------------------------------------


def model(fmu, name):
    m = FMU2Model(guid=fmu.model_description.guid, modelIdentifier=fmu.model_identifier,
                  unzipDirectory=str(fmu.unzipdir), instanceName=name)
    m.instantiate(callbacks=recorder().callbacks)
    return m


def refusal(call, log, name):
    log.clear()
    with pytest.raises(FMICallException):
        call()
    errors = [r.message for r in log.of(name) if r.category == "logStatusError"]
    assert len(errors) == 1, errors
    return errors[0]


def test_bad_inputs_are_refused_with_the_messages_of_co_simulation(fmu, make_gear, log):
    vr = {n: v.valueReference for n, v in fmu.variables.items()}
    me = model(fmu, "me-bad")
    try:
        cs = make_gear("cs-bad")
        for name, value in (("xi", -1.0), ("m1", 0.0), ("omega", float("nan"))):
            want = refusal(lambda: cs.slave.setReal([vr[name]], [value]), log, "cs-bad")
            got = refusal(lambda: me.setReal([vr[name]], [value]), log, "me-bad")
            assert got == want
        assert refusal(lambda: me.setInteger([vr["lyapunov"]], [2]), log, "me-bad").startswith(
            "lyapunov = 2: the Lyapunov estimate")
        assert "allowed in Model Exchange: false" in refusal(
            lambda: me.setBoolean([vr["energy_balance"]], [True]), log, "me-bad")
        me.setupExperiment(startTime=0.0)
        me.enterInitializationMode()
        me.exitInitializationMode()
        me.enterContinuousTimeMode()
        x = (ctypes.c_double * 25)()
        me.getContinuousStates(x, 25)
        before = list(x)
        x[9] = float("nan")
        assert "x[9] (delta13) = nan is not finite" in refusal(
            lambda: me.setContinuousStates(x, 25), log, "me-bad").lower()
        assert "nx = 24, but CombiningGear has 25 continuous states" in refusal(
            lambda: me.setContinuousStates(x, 24), log, "me-bad")
        y = (ctypes.c_double * 25)()
        me.getContinuousStates(y, 25)
        assert list(y) == before
    finally:
        me.terminate()
        me.freeInstance()


# --------------------------------------------------------------------------------------------
# Directional derivatives
# --------------------------------------------------------------------------------------------


def jacobians(m, md):
    """The Jacobian through getDirectionalDerivative (one column per state) and central
    difference quotients of getDerivatives through setContinuousStates, at m's state."""
    states = [d.variable.derivative.valueReference for d in md.derivatives]
    ders = [d.variable.valueReference for d in md.derivatives]
    n = len(states)
    x0 = (ctypes.c_double * n)()
    m.getContinuousStates(x0, n)
    x0 = np.array(x0)
    analytic = np.array([m.getDirectionalDerivative(ders, [states[j]], [1.0])
                         for j in range(n)]).T
    difference = np.empty((n, n))
    h = 1e-6
    for j in range(n):
        rates = []
        for sign in (1.0, -1.0):
            x = x0.copy()
            x[j] += sign * h
            m.setContinuousStates((ctypes.c_double * n)(*x), n)
            dx = (ctypes.c_double * n)()
            m.getDerivatives(dx, n)
            rates.append(np.array(dx))
        difference[:, j] = (rates[0] - rates[1]) / (2 * h)
    m.setContinuousStates((ctypes.c_double * n)(*x0), n)
    return analytic, difference


def continuous_time(m):
    m.setupExperiment(startTime=0.0)
    m.enterInitializationMode()
    m.exitInitializationMode()
    m.newDiscreteStates()
    m.enterContinuousTimeMode()


@pytest.mark.parametrize("delta", [(0.25, 0.3), (-0.2, 0.18), (0.25, 0.01), (0.05, -0.04)],
                         ids=["both-in-contact", "back-and-drive", "one-in-gap", "both-in-gap"])
def test_directional_derivatives_are_the_jacobian_of_the_derivatives(fmu, delta):
    md = fmu.model_description
    m = model(fmu, "me-jacobian")
    try:
        continuous_time(m)
        x = (ctypes.c_double * 25)()
        m.getContinuousStates(x, 25)
        x = np.array(x)
        x[:22] = 0.01 * np.sin(0.7 * np.arange(22))
        x[9], x[10], x[20], x[21] = delta[0], delta[1], 0.05, -0.03
        worst = 0.0
        for phi in (0.3, 2.0, 4.5):
            x[24] = phi
            m.setContinuousStates((ctypes.c_double * 25)(*x), 25)
            analytic, difference = jacobians(m, md)
            scale = np.abs(analytic).max()
            error = np.abs(analytic - difference).max() / scale
            assert error < 1e-8, (delta, phi, error)
            worst = max(worst, error)
            # d der(delta13_rate) / d delta13 is the mesh stiffness in contact, 0 in the gap.
            contact = abs(delta[0]) > 0.093
            assert (analytic[20, 9] != 0.0) == contact
        print(f"\nCombiningGear {delta}: largest |J - difference| / max|J| = {worst:.1e}")
    finally:
        m.terminate()
        m.freeInstance()


def test_spur_gear_pair_directional_derivatives(spur):
    md = spur.model_description
    m = model(spur, "spur-jacobian")
    try:
        continuous_time(m)
        for x, phi in ((1.6, 0.2), (-1.4, 1.9), (0.3, 5.0)):
            m.setContinuousStates((ctypes.c_double * 3)(x, 0.4, phi), 3)
            analytic, difference = jacobians(m, md)
            assert np.abs(analytic - difference).max() < 1e-8, (x, phi)
    finally:
        m.terminate()
        m.freeInstance()


def test_directional_derivative_refusals_name_the_argument(fmu, log):
    vr = {n: v.valueReference for n, v in fmu.variables.items()}
    m = model(fmu, "me-dd-bad")
    try:
        continuous_time(m)
        der = vr["der(delta13_rate)"]
        assert "vUnknown_ref[0] = {} (omega) is not the derivative".format(vr["omega"]) in refusal(
            lambda: m.getDirectionalDerivative([vr["omega"]], [vr["delta13"]], [1.0]),
            log, "me-dd-bad")
        assert "(xi) is neither a continuous state nor a Real input" in refusal(
            lambda: m.getDirectionalDerivative([der], [vr["xi"]], [1.0]), log, "me-dd-bad")
        assert "dvKnown[0] = NaN" in refusal(
            lambda: m.getDirectionalDerivative([der], [vr["phi"]], [float("nan")]),
            log, "me-dd-bad")
        # The torques are knowns too: T1 moves der(delta13_rate), not der(delta13).
        d = m.getDirectionalDerivative([der, vr["der(delta13)"]], [vr["T1"]], [1.0])
        assert d[0] > 0 and d[1] == 0.0
    finally:
        m.terminate()
        m.freeInstance()
