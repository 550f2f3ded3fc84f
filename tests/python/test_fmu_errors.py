"""Bad input through fmpy: every rejected call raises ``FMICallException`` (fmi2Error), logs a
message naming the variable or the problem, and changes nothing: the instance keeps working
and continues exactly as an instance that never saw the bad call."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Error

from gearfmu import POINCARE, GearSlave, bits

#: Real outputs compared bit for bit between an instance that saw bad calls and one that did not.
COMPARED = list(POINCARE) + ["F13", "F23", "w1", "w2", "w3", "theta3", "phase"]


def start_value(gear: GearSlave, name: str):
    v = gear.fmu.variables[name]
    return {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1")}[v.type](v.start)


def assert_rejected(call, *args, **kwargs) -> FMICallException:
    with pytest.raises(FMICallException) as info:
        call(*args, **kwargs)
    assert info.value.status == fmi2Error
    return info.value


INVALID_VALUES = [
    ("m1", -1.0), ("m3", 0.0), ("J3", 0.0), ("kb2", -2.0e8), ("km1", 0.0), ("bc", 0.0),
    ("mk", 1.0), ("mk", -0.01), ("omega", 0.0), ("omega", -1.0), ("omega", math.nan),
    ("b", -0.1), ("En", math.nan), ("En", math.inf), ("xi", -0.01), ("xi_b", -0.01),
    ("steps_per_period", 2), ("z1", 0), ("z3", -5), ("excitation", 3), ("lyapunov", 5),
    ("tolerance", 0.0), ("lyapunov_d0", 0.0), ("T1", math.nan), ("TL", math.inf),
]
TUNABLE_INVALID = [(n, v) for n, v in INVALID_VALUES
                   if n in ("mk", "omega", "b", "En", "xi", "xi_b")]


@pytest.mark.parametrize("name,value", INVALID_VALUES, ids=[f"{n}={v}" for n, v in INVALID_VALUES])
def test_invalid_value_before_initialization_is_rejected_and_changes_nothing(make_gear, name, value):
    gear = make_gear()
    gear.slave.setupExperiment(startTime=0.0)
    assert_rejected(gear.set, **{name: value})
    gear.slave.enterInitializationMode()
    assert gear.get(name) == start_value(gear, name)
    gear.slave.exitInitializationMode()
    assert np.all(np.isfinite(gear.run_periods(5)))


@pytest.mark.parametrize("name,value", TUNABLE_INVALID, ids=[f"{n}={v}" for n, v in TUNABLE_INVALID])
def test_invalid_tunable_value_mid_run_is_rejected_and_changes_nothing(make_gear, name, value):
    gear, ref = make_gear("gear").initialize(), make_gear("ref").initialize()
    gear.run_periods(10)
    ref.run_periods(10)
    before = gear.get(name)
    assert_rejected(gear.set, **{name: value})
    assert gear.get(name) == before
    assert bits(gear.run_periods(20, COMPARED)) == bits(ref.run_periods(20, COMPARED))


@pytest.mark.parametrize("name,value", [("m1", 3.0), ("z1", 24), ("km1", 1.0e9), ("bc", 2e-4),
                                        ("steps_per_period", 64), ("excitation", 2),
                                        ("adaptive", True), ("locate_contacts", False),
                                        ("lyapunov_d0", 1e-3)])
def test_fixed_parameter_after_initialization_is_rejected(make_gear, name, value):
    gear, ref = make_gear("gear").initialize(), make_gear("ref").initialize()
    gear.run_periods(3)
    ref.run_periods(3)
    before = gear.get(name)
    assert_rejected(gear.set, **{name: value})
    assert gear.get(name) == before
    assert bits(gear.run_periods(5, COMPARED)) == bits(ref.run_periods(5, COMPARED))


@pytest.mark.parametrize("name", ["mesh_period", "omega_n", "a3", "r1"])
def test_calculated_parameters_cannot_be_set(make_gear, name):
    gear = make_gear()
    assert_rejected(gear.set, **{name: 1.0})  # Instantiated
    gear.initialize()
    before = gear.get(name)
    assert_rejected(gear.set, **{name: 1.0})  # StepComplete
    assert gear.get(name) == before


def test_outputs_can_be_set_only_before_initialization(make_gear):
    gear = make_gear().initialize(delta13=0.1, delta23=0.1)
    assert gear.get_reals(["delta13", "delta23"]) == [0.1, 0.1]
    gear.run_periods(2)
    before = gear.get("delta13")
    assert_rejected(gear.set, delta13=0.5)
    assert gear.get("delta13") == before
    assert_rejected(gear.set, F13=1.0)  # initial="calculated": never settable


def test_unknown_value_reference_and_wrong_type(gear):
    vrs = {v.valueReference for v in gear.fmu.model_description.modelVariables}
    unknown = max(vrs) + 1000
    assert_rejected(gear.slave.getReal, [unknown])
    assert_rejected(gear.slave.setReal, [unknown], [1.0])
    assert_rejected(gear.slave.getInteger, [unknown])
    # m1 is a Real: asking for it as an Integer or Boolean is an error
    m1 = gear.vr("m1")
    if m1 not in {v.valueReference for v in gear.fmu.variables.values() if v.type == "Integer"}:
        assert_rejected(gear.slave.getInteger, [m1])
    if m1 not in {v.valueReference for v in gear.fmu.variables.values() if v.type == "Boolean"}:
        assert_rejected(gear.slave.getBoolean, [m1])
    assert np.all(np.isfinite(gear.run_periods(3)))


def test_bad_do_step_is_rejected_and_the_instance_continues_identically(make_gear):
    gear, ref = make_gear("gear").initialize(), make_gear("ref").initialize()
    T = gear.mesh_period
    gear.run_periods(10)
    ref.run_periods(10)
    t = gear.time
    bad_calls = [
        (t + 0.5 * T, T),      # communication point not where the last step ended
        (t - T, T),            # ... in the past
        (0.0, T),              # ... at the start
        (t, 0.0),              # step size zero
        (t, -T),               # negative step size
        (t, math.nan),         # non-finite step size
        (t, math.inf),
        (math.nan, T),         # non-finite communication point
    ]
    for cp, h in bad_calls:
        assert_rejected(gear.slave.doStep, cp, h)
        assert gear.last_successful_time() == t, (cp, h)
    assert bits(gear.get_reals(COMPARED)) == bits(ref.get_reals(COMPARED))
    assert bits(gear.run_periods(10, COMPARED)) == bits(ref.run_periods(10, COMPARED))


def test_step_past_the_stop_time_is_rejected(make_gear):
    probe = make_gear("probe").initialize()
    T = probe.mesh_period
    gear = make_gear().initialize(stop_time=10 * T)
    gear.run_periods(10)  # lands on the stop time: allowed
    assert gear.last_successful_time() == pytest.approx(10 * T, rel=1e-12)
    assert_rejected(gear.slave.doStep, gear.time, T)
    assert gear.last_successful_time() == pytest.approx(10 * T, rel=1e-12)


def test_error_message_reaches_the_importers_logger(make_gear, log):
    """Errors are logged through the logger passed to fmi2Instantiate (category
    logStatusError, on by default), naming the variable and its allowed range."""
    gear = make_gear("logged")
    gear.slave.setupExperiment(startTime=0.0)
    assert_rejected(gear.set, m1=-1.0)
    errors = [r for r in log.of("logged") if r.status == fmi2Error]
    assert len(errors) == 1, log.records
    rec = errors[0]
    assert rec.category == "logStatusError"
    assert re.search(r"\bm1\b", rec.message), rec.message
    assert re.search(r"[\[(]\s*0(\.0*)?\s*,", rec.message), f"no allowed range in: {rec.message}"

    gear.initialize()
    log.clear()
    assert_rejected(gear.set, omega=0.0)
    assert any(re.search(r"\bomega\b", r.message) for r in log.of("logged")), log.records
    log.clear()
    assert_rejected(gear.slave.doStep, gear.time, -1.0)
    assert [r for r in log.of("logged") if r.status == fmi2Error], "bad doStep logged nothing"


def test_messages_of_one_instance_carry_its_name(make_gear, log):
    a, b = make_gear("first"), make_gear("second")
    for g in (a, b):
        g.slave.setupExperiment(startTime=0.0)
    assert_rejected(b.set, J1=-1.0)
    assert log.of("first") == []
    assert any("J1" in r.message for r in log.of("second"))
