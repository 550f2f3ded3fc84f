"""FMI 3.0 through fmpy's FMI 3 classes: ``target/fmu/fmi3/CombiningGear.fmu`` and
``SpurGearPair.fmu`` hold the same binary and variable table as the FMI 2.0 FMUs, with the
numbered families as arrays. Checks, on short runs:

- the description fmpy reads: version, the FMI 2.0 GUID as instantiation token, both
  interfaces, the recorder, monodromy and ensemble families as arrays, the state vector and
  the event indicators;
- Co-Simulation gives the FMI 2.0 Co-Simulation results bit for bit (the same engine), the
  recorder read as arrays in one call, and ``simulate_fmu`` the same result through both;
- Model Exchange with CVode agrees with FMI 2.0 Model Exchange, and the events fire at the
  contact changes;
- bad inputs are refused with the same messages as through FMI 2.0; illegal calls are refused;
- the FMU state round-trips (serialized) and the run goes on bit for bit;
- the partner FMUs run through ``simulate_fmu`` as FMI 3.0 Co-Simulation.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

from gearfmu import fmu_path

FMI2 = fmu_path().parent
FMI3 = FMI2 / "fmi3"
POINCARE = ("delta13", "delta13_rate", "delta23", "delta23_rate")
PERIODIC = {"omega": 1.9, "En": 1.0}


def require(path):
    if not path.is_file():
        pytest.fail(f"{path} not found: run ./scripts/package first", pytrace=False)
    return str(path)


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """``{(version, model): (path, model description, unzip directory)}``."""
    out = {}
    for version, folder in (("2", FMI2), ("3", FMI3)):
        for model in ("CombiningGear", "SpurGearPair"):
            path = require(folder / f"{model}.fmu")
            out[version, model] = (path, read_model_description(path),
                                   extract(path, str(tmp_path_factory.mktemp(f"{model}{version}"))))
    return out


class Messages:
    """An FMI 3.0 logMessage callback that keeps the messages."""

    def __init__(self):
        self.messages: list[tuple[int, str, str]] = []

        def log(_env, status, category, message):
            self.messages.append((status, category.decode(), message.decode()))

        self.callback = log

    def errors(self):
        return [m for s, c, m in self.messages if c == "logStatusError"]


def slave3(fmus, model="CombiningGear", name="gear3", messages=None):
    path, md, unzipdir = fmus["3", model]
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate(logMessage=(messages or Messages()).callback)
    return s


def slave2(fmus, model="CombiningGear", name="gear2"):
    path, md, unzipdir = fmus["2", model]
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    return s


def model_exchange(fmus, version, model="CombiningGear", name="me", messages=None):
    """A Model Exchange instance through fmpy's FMI 3 (or FMI 2) class, instantiated; an FMI
    3.0 one logs into ``messages`` if given."""
    from fmpy.fmi2 import FMU2Model
    path, md, unzipdir = fmus[version, model]
    cls = FMU3Model if version == "3" else FMU2Model
    m = cls(guid=md.guid, unzipDirectory=unzipdir,
            modelIdentifier=md.modelExchange.modelIdentifier, instanceName=name)
    if messages is None:
        m.instantiate()
    else:
        m.instantiate(logMessage=messages.callback)
    return m


def vrs(fmus, version, model="CombiningGear"):
    return {v.name: v for v in fmus[version, model][1].modelVariables}


# --------------------------------------------------------------------------------------------
# The description
# --------------------------------------------------------------------------------------------


def test_description_has_both_interfaces_arrays_states_and_event_indicators(fmus):
    md2, md3 = fmus["2", "CombiningGear"][1], fmus["3", "CombiningGear"][1]
    assert md3.fmiVersion == "3.0"
    assert md3.instantiationToken == md2.guid
    assert md3.coSimulation is not None and md3.modelExchange is not None
    assert md3.modelExchange.modelIdentifier == md3.coSimulation.modelIdentifier == "CombiningGear"
    v = vrs(fmus, "3")
    for name in POINCARE:
        array = v[f"poincare_{name}"]
        assert [d.start for d in array.dimensions] == [128]
        assert array.valueReference == vrs(fmus, "2")[f"poincare_{name}[1]"].valueReference
        assert [d.start for d in v[f"ensemble_poincare_{name}"].dimensions] == [64, 16]
    assert [d.start for d in v["monodromy_matrix"].dimensions] == [22, 22]
    assert v["monodromy"].type == "Boolean"
    assert [d.start for d in v["member_value"].dimensions] == [64, 4]
    assert v["time"].causality == "independent"
    assert md3.numberOfContinuousStates == md2.numberOfContinuousStates == 25
    assert md3.numberOfEventIndicators == md2.numberOfEventIndicators == 4
    assert [d.variable.name for d in md3.derivatives] == [d.variable.name for d in md2.derivatives]
    # The 5781 FMI 2.0 scalars are 154 FMI 3.0 variables.
    assert len(md2.modelVariables) > 30 * len(md3.modelVariables)


# --------------------------------------------------------------------------------------------
# Co-Simulation: the FMI 2.0 results, bit for bit
# --------------------------------------------------------------------------------------------


def test_co_simulation_equals_fmi2_bit_for_bit_with_the_recorder_as_arrays(fmus):
    v2, v3 = vrs(fmus, "2"), vrs(fmus, "3")
    s2, s3 = slave2(fmus), slave3(fmus)
    try:
        settings = dict(PERIODIC, steps_per_period=256)
        s2.setupExperiment(startTime=0.0)
        for name, value in settings.items():
            if v2[name].type == "Real":
                s2.setReal([v2[name].valueReference], [value])
                s3.setFloat64([v3[name].valueReference], [value])
            else:
                s2.setInteger([v2[name].valueReference], [value])
                s3.setInt32([v3[name].valueReference], [value])
        s2.setBoolean([v2["record_poincare"].valueReference], [True])
        s3.setBoolean([v3["record_poincare"].valueReference], [True])
        s2.enterInitializationMode(); s2.exitInitializationMode()
        s3.enterInitializationMode(startTime=0.0); s3.exitInitializationMode()
        period = s2.getReal([v2["mesh_period"].valueReference])[0]
        scalars = [v2[f"poincare_{n}[{k}]"].valueReference for n in POINCARE for k in range(1, 129)]
        arrays = [v3[f"poincare_{n}"].valueReference for n in POINCARE]
        outputs = [n for n, x in v2.items() if x.type == "Real" and x.causality == "output"
                   and "[" not in n]
        t = 0.0
        for _ in range(3):
            h = 20 * period
            s2.doStep(t, h)
            event, terminate, early, last = s3.doStep(t, h)
            t += h
            assert (event, terminate, early) == (False, False, False) and last == t
            a = s2.getReal([v2[n].valueReference for n in outputs])
            b = s3.getFloat64([v3[n].valueReference for n in outputs])
            assert np.array_equal(np.array(a), np.array(b)), "outputs differ"
            r2 = np.array(s2.getReal(scalars))
            r3 = np.array(s3.getFloat64(arrays, nValues=512))
            assert np.array_equal(r2, r3), "recorder differs"
            assert np.all(r3.reshape(4, 128)[:, :20] != 0) and np.all(r3.reshape(4, 128)[:, 20:] == 0)
    finally:
        for s in (s2, s3):
            s.terminate(); s.freeInstance()


def test_simulate_fmu_gives_the_same_co_simulation_result(fmus):
    out = ["delta13", "delta23_rate", "contact13", "w3"]
    r2 = simulate_fmu(fmus["2", "CombiningGear"][0], stop_time=0.02, output=out)
    r3 = simulate_fmu(fmus["3", "CombiningGear"][0], stop_time=0.02, output=out)
    assert len(r2) == len(r3) > 50
    for name in ["time"] + out:
        assert np.array_equal(r2[name], r3[name]), name


# --------------------------------------------------------------------------------------------
# Model Exchange: CVode on FMI 3.0 against CVode on FMI 2.0
# --------------------------------------------------------------------------------------------


def events_at_changes(result, contacts):
    t = result["time"]
    event_times = set(t[np.flatnonzero(np.diff(t) == 0)])
    out = {}
    for c in contacts:
        rows = np.flatnonzero(np.diff(result[c]) != 0)
        out[c] = [(t[j] in event_times) or (t[j + 1] in event_times) for j in rows]
    return event_times, out


@pytest.mark.parametrize("model, settings, names, contacts", [
    ("CombiningGear", PERIODIC, POINCARE, ("contact13", "contact23")),
    ("SpurGearPair", {}, ("x", "x_rate"), ("contact",)),
])
def test_model_exchange_with_cvode_agrees_with_fmi2_and_events_fire(fmus, model, settings,
                                                                    names, contacts):
    period = float(fmus["2", model][1].defaultExperiment.stepSize)
    if model == "CombiningGear":
        period /= PERIODIC["omega"]  # mesh_period = 2 pi / (omega omega_n)
    runs = {}
    for version in ("2", "3"):
        runs[version] = simulate_fmu(fmus[version, model][0], fmi_type="ModelExchange",
                                     start_values=settings, stop_time=20 * period,
                                     output_interval=period, relative_tolerance=1e-8,
                                     output=list(names) + list(contacts))
    r2, r3 = runs["2"], runs["3"]
    difference = max(np.abs(r3[n][-1] - r2[n][-1]) for n in names)
    print(f"{model}: FMI 3.0 against FMI 2.0 Model Exchange after 20 periods: {difference:.3g}")
    assert difference < 1e-12  # measured: 0 (the same calls, the same CVode steps)
    events, changes = events_at_changes(r3, contacts)
    for c, at_event in changes.items():
        assert len(at_event) >= 5, (c, len(at_event))
        assert all(at_event), f"{c}: {at_event.count(False)} changes away from an event"


# --------------------------------------------------------------------------------------------
# Refusals
# --------------------------------------------------------------------------------------------


def test_bad_inputs_are_refused_with_the_messages_of_fmi2(fmus, make_gear, log):
    v2, v3 = vrs(fmus, "2"), vrs(fmus, "3")
    cs2 = make_gear("cs2-bad")
    messages = Messages()
    s3 = slave3(fmus, name="cs3-bad", messages=messages)
    try:
        for name, value in (("xi", -1.0), ("m1", 0.0), ("omega", float("nan"))):
            log.clear()
            with pytest.raises(FMICallException):
                cs2.slave.setReal([v2[name].valueReference], [value])
            want = [r.message for r in log.of("cs2-bad") if r.category == "logStatusError"]
            with pytest.raises(FMICallException):
                s3.setFloat64([v3[name].valueReference], [value])
            assert want == [messages.errors()[-1]], (want, messages.errors())
        # Illegal calls name the FMI 3.0 function and state.
        with pytest.raises(FMICallException):
            s3.doStep(0.0, 1e-4)
        assert messages.errors()[-1] == (
            "Illegal call sequence: fmi3DoStep is not allowed in state Instantiated")
        s3.enterInitializationMode(startTime=0.0)
        with pytest.raises(FMICallException):
            s3.getFloat64([v3["poincare_delta13"].valueReference], nValues=1)
        assert "nValues = 1" in messages.errors()[-1]
    finally:
        s3.freeInstance()


def test_model_exchange_refusals(fmus):
    messages = Messages()
    m = model_exchange(fmus, "3", name="me3", messages=messages)
    try:
        v = vrs(fmus, "3")
        with pytest.raises(FMICallException):
            m.setInt32([v["lyapunov"].valueReference], [1])
        assert messages.errors()[-1].startswith("lyapunov = 1: the Lyapunov estimate")
        m.enterInitializationMode(startTime=0.0)
        m.exitInitializationMode()
        m.enterContinuousTimeMode()
        x = (ctypes.c_double * 25)()
        m.getContinuousStates(x, 25)
        before = list(x)
        x[9] = float("nan")
        with pytest.raises(FMICallException):
            m.setContinuousStates(x, 25)
        assert "x[9] (delta13) = nan is not finite" in messages.errors()[-1].lower()
        with pytest.raises(FMICallException):
            m.setContinuousStates(x, 24)
        assert "nContinuousStates = 24, but CombiningGear has 25 continuous states" in \
            messages.errors()[-1]
        y = (ctypes.c_double * 25)()
        m.getContinuousStates(y, 25)
        assert list(y) == before
    finally:
        m.terminate()
        m.freeInstance()


# --------------------------------------------------------------------------------------------
# Directional derivatives (Model Exchange)
# --------------------------------------------------------------------------------------------


def model3(fmus, version, model="CombiningGear", name="dd"):
    """A Model Exchange instance through fmpy's FMI 3 (or FMI 2) class, in Continuous-Time
    Mode."""
    m = model_exchange(fmus, version, model, name)
    if version == "2":
        m.setupExperiment(startTime=0.0)
        m.enterInitializationMode()
    else:
        m.enterInitializationMode(startTime=0.0)
    m.exitInitializationMode()
    if version == "2":
        m.newDiscreteStates()
    else:
        m.updateDiscreteStates()
    m.enterContinuousTimeMode()
    return m


def test_fmi3_directional_derivatives_are_fmi2s_and_the_jacobian(fmus):
    md2, md3 = fmus["2", "CombiningGear"][1], fmus["3", "CombiningGear"][1]
    # fmpy reads only FMI 2.0's providesDirectionalDerivative: FMI 3.0's flags from the XML.
    import xml.etree.ElementTree as ET
    import zipfile
    with zipfile.ZipFile(fmus["3", "CombiningGear"][0]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    assert root.find("ModelExchange").get("providesDirectionalDerivatives") == "true"
    assert root.find("CoSimulation").get("providesDirectionalDerivatives") == "false"
    assert md2.modelExchange.providesDirectionalDerivative
    states = [d.variable.derivative.valueReference for d in md3.derivatives]
    ders = [d.variable.valueReference for d in md3.derivatives]
    assert ders == [d.variable.valueReference for d in md2.derivatives]
    m2, m3 = model3(fmus, "2", name="dd2"), model3(fmus, "3", name="dd3")
    try:
        n = len(states)
        x = np.zeros(n)
        x[:22] = 0.01 * np.sin(0.7 * np.arange(22))
        x[9], x[10], x[23], x[24] = 0.25, 0.01, 1 / 67, 1.0  # mesh 1-3 in contact, 2-3 in the gap
        m2.setContinuousStates((ctypes.c_double * n)(*x), n)
        m3.setContinuousStates((ctypes.c_double * n)(*x), n)
        v = vrs(fmus, "3")
        knowns = states + [v[t].valueReference for t in ("T1", "T2", "TL")]
        jacobian = []
        for k in knowns:
            a = m3.getDirectionalDerivative(ders, [k], [1.0])
            assert a == m2.getDirectionalDerivative(ders, [k], [1.0]), k  # bit for bit
            jacobian.append(a)
        jacobian = np.array(jacobian).T
        seed = list(np.linspace(-1.0, 1.0, len(knowns)))
        assert m3.getDirectionalDerivative(ders, knowns, seed) == \
            m2.getDirectionalDerivative(ders, knowns, seed)
        # Central differences of fmi3GetContinuousStateDerivatives in each state.
        difference = np.empty((n, n))
        h = 1e-6
        for j in range(n):
            rates = []
            for sign in (1.0, -1.0):
                y = x.copy()
                y[j] += sign * h
                m3.setContinuousStates((ctypes.c_double * n)(*y), n)
                dx = (ctypes.c_double * n)()
                m3.getContinuousStateDerivatives(dx, n)
                rates.append(np.array(dx))
            difference[:, j] = (rates[0] - rates[1]) / (2 * h)
        scale = np.abs(jacobian).max()
        error = np.abs(jacobian[:, :n] - difference).max() / scale
        print(f"CombiningGear FMI 3.0: largest |J - central difference| / max|J| = {error:.1e}")
        assert error < 1e-8
    finally:
        for m in (m2, m3):
            m.terminate()
            m.freeInstance()


def test_fmi3_directional_derivative_refusals(fmus):
    messages = Messages()
    m = model_exchange(fmus, "3", name="dd-bad", messages=messages)
    try:
        v = vrs(fmus, "3")
        der, phi = v["der(delta13_rate)"].valueReference, v["phi"].valueReference
        with pytest.raises(FMICallException):
            m.getDirectionalDerivative([der], [phi], [1.0])
        assert "fmi3GetDirectionalDerivative is not allowed in state Instantiated" in \
            messages.errors()[-1]
        m.enterInitializationMode(startTime=0.0)
        m.exitInitializationMode()
        m.enterContinuousTimeMode()
        with pytest.raises(FMICallException):
            m.getDirectionalDerivative([v["omega"].valueReference], [phi], [1.0])
        assert "unknowns[0] = {} (omega) is not the derivative".format(
            v["omega"].valueReference) in messages.errors()[-1]
        with pytest.raises(FMICallException):
            m.getDirectionalDerivative([der], [phi], [float("nan")])
        assert "seed[0] = NaN" in messages.errors()[-1]
        with pytest.raises(FMICallException):
            m.getDirectionalDerivative([der], [phi], [1.0], nSensitivity=2)
        assert "nSensitivity = 2, but the unknowns have 1 elements" in messages.errors()[-1]
        assert m.getDirectionalDerivative([der], [v["T1"].valueReference], [1.0])[0] > 0
    finally:
        m.terminate()
        m.freeInstance()


# --------------------------------------------------------------------------------------------
# FMU state
# --------------------------------------------------------------------------------------------


def test_fmu_state_round_trip_goes_on_bit_for_bit(fmus):
    v = vrs(fmus, "3")
    a, b = slave3(fmus, name="a"), slave3(fmus, name="b")
    try:
        a.enterInitializationMode(startTime=0.0); a.exitInitializationMode()
        period = a.getFloat64([v["mesh_period"].valueReference])[0]
        for k in range(5):
            a.doStep(k * period, period)
        state = a.getFMUState()
        blob = a.serializeFMUState(state)
        a.freeFMUState(state)
        names = [v[n].valueReference for n in POINCARE]
        a.doStep(5 * period, 3 * period)
        want = a.getFloat64(names)
        restored = b.deserializeFMUState(blob)
        b.setFMUState(restored)
        b.freeFMUState(restored)
        b.doStep(5 * period, 3 * period)
        assert b.getFloat64(names) == want
    finally:
        for s in (a, b):
            s.terminate(); s.freeInstance()


@pytest.mark.parametrize("model", ["Motor", "Load", "Shaft"])
def test_partners_run_as_fmi3_co_simulation(model):
    r2 = simulate_fmu(require(FMI2 / f"{model}.fmu"), stop_time=0.01)
    r3 = simulate_fmu(require(FMI3 / f"{model}.fmu"), stop_time=0.01)
    assert r2.dtype.names == r3.dtype.names
    for name in r2.dtype.names:
        assert np.array_equal(r2[name], r3[name]), name

