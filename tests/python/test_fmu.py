"""The packaged CombiningGear FMU through fmpy: model description, simulation, physics, time.

Reference numbers are computed here from the parameters the FMU reports, with the formulas of
model.md (sections 2, 6-8), and compared with the rounded values model.md section 8 quotes.
Units: SI unless said; Δ = δ/b_c and Δ′ = dΔ/dτ (τ = ωₙ t) are dimensionless.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import fmi2Terminated
from fmpy.validation import validate_fmu

from gearfmu import POINCARE, GearSlave, wrap_angle

TAU = 2.0 * math.pi

# --------------------------------------------------------------------------------------------
# Expected interface (the contract users script against)
# --------------------------------------------------------------------------------------------

FIXED_REAL_PARAMETERS = {
    "mn": "m", "alpha_n": "rad", "beta": "rad", "m1": "kg", "m2": "kg", "m3": "kg",
    "J1": "kg.m2", "J2": "kg.m2", "J3": "kg.m2", "kb1": "N/m", "kb2": "N/m", "kb3": "N/m",
    "km1": "N/m", "km2": "N/m", "bc": "m", "tolerance": None, "lyapunov_d0": None,
}
TUNABLE_REAL_PARAMETERS = {
    "omega": None, "En": None, "b": None, "xi": None, "mk": None, "xi_b": None,
    "psi1": "rad", "psi2": "rad",
}
INTEGER_PARAMETERS = ("z1", "z3", "excitation", "steps_per_period")
#: Tunable: switched during a run, the exponent restarts from the current state.
TUNABLE_INTEGER_PARAMETERS = ("lyapunov",)
BOOLEAN_PARAMETERS = ("adaptive", "locate_contacts")
INPUTS = {"T1": "N.m", "T2": "N.m", "TL": "N.m"}
REAL_OUTPUTS = {
    "delta13": None, "delta13_rate": None, "delta23": None, "delta23_rate": None,
    "F13": "N", "F23": "N", "w1": "rad/s", "w2": "rad/s", "w3": "rad/s",
    "theta3": "rad", "phase": "rad", "lyapunov_sum": None, "lyapunov_time": None,
}
INTEGER_OUTPUTS = ("contact13", "contact23")
CALCULATED_PARAMETERS = {
    "omega_n": "rad/s", "mesh_period": "s", "r1": "m", "r3": "m",
    "a1": None, "a2": None, "a3": None, "a4": None, "a5": None,
}
#: Calculated parameters that depend on a tunable parameter, hence tunable themselves.
TUNABLE_CALCULATED = {"mesh_period"}

#: model.md section 8 (rounded as printed there).
MODEL_NUMBERS = {
    "r1": 0.0345, "r3": 0.1005, "omega_n": 19261.2, "mesh_period": 326.21e-6,
    "a1": 0.6289, "a2": 0.2309, "a3": 0.7424, "a4": -0.2309, "a5": 0.6289,
}
STATIC_DELTA = 0.222067  # Δ13 = Δ23 at static equilibrium (mk = En = 0), model.md section 8
STATIC_ELASTIC = 0.129067  # Δ − b there: F13 = 0.129067·km1·bc


def unit_of(var) -> str | None:
    """The unit of a model variable, directly or through its declared type."""
    if var.unit is not None:
        return var.unit
    return var.declaredType.unit if var.declaredType is not None else None


def display_unit_of(var) -> str | None:
    if var.displayUnit is not None:
        return var.displayUnit
    return var.declaredType.displayUnit if var.declaredType is not None else None


def translation_names(fmu) -> list[str]:
    """The nine bearing-translation outputs [m] (x, y, z of bodies 1, 2, 3), in table order."""
    names = [v.name for v in fmu.model_description.modelVariables
             if v.causality == "output" and unit_of(v) == "m"]
    assert len(names) == 9, f"expected 9 translation outputs in m, found {names}"
    for name, (axis, body) in zip(names, [(a, b) for b in "123" for a in "xyz"]):
        assert name.startswith(axis) and body in name, f"unexpected translation order: {names}"
    return names


# --------------------------------------------------------------------------------------------
# Independent reference computations (model.md sections 2, 4, 6, 7)
# --------------------------------------------------------------------------------------------


def geometry(p: dict) -> dict:
    """Radii [m], direction coefficients a1..a5 [-], ωₙ [rad/s] and the mesh period [s] from
    the parameters ``p`` (z1, z3, mn, alpha_n, beta, J1, J3, km1, omega)."""
    r1 = p["mn"] * p["z1"] / 2.0
    r3 = p["mn"] * p["z3"] / 2.0
    g1 = math.atan(p["z1"] / p["z3"])
    g3 = math.pi / 2.0 - g1
    sa, ca = math.sin(p["alpha_n"]), math.cos(p["alpha_n"])
    sb, cb = math.sin(p["beta"]), math.cos(p["beta"])
    M1 = p["J1"] / r1**2
    M3 = p["J3"] / r3**2
    omega_n = math.sqrt(p["km1"] * (1.0 / M1 + 1.0 / M3))
    return {
        "r1": r1, "r3": r3,
        "a1": math.sin(g1) * sa + math.cos(g1) * sb * ca,
        "a2": math.cos(g1) * sa - math.sin(g1) * sb * ca,
        "a3": cb * ca,
        "a4": math.cos(g3) * sb * ca - math.sin(g3) * sa,
        "a5": math.cos(g3) * sa + math.sin(g3) * sb * ca,
        "omega_n": omega_n,
        "mesh_period": TAU / (p["omega"] * omega_n),
    }


def read_parameters(gear: GearSlave, names) -> dict:
    return {n: gear.get(n) for n in names}


GEOMETRY_INPUTS = ("z1", "z3", "mn", "alpha_n", "beta", "J1", "J3", "km1", "omega")


def static_elastic(gear: GearSlave) -> float:
    """Static mesh force P = F/(km1·bc) [-] of each mesh for identical pinions:
    P = ŝ/(a₃²(ν₁ + 2ν₃)) (model.md sections 6-7 with Δ″ = X″ = 0, mk = En = 0)."""
    p = read_parameters(gear, ("J1", "J3", "r1", "r3", "a3", "omega_n", "bc", "T1", "TL"))
    inv_m1 = p["r1"] ** 2 / p["J1"]
    inv_m3 = p["r3"] ** 2 / p["J3"]
    nu1 = inv_m1 / (inv_m1 + inv_m3)
    nu3 = inv_m3 / (inv_m1 + inv_m3)
    s13 = p["a3"] * p["r1"] * p["T1"] / p["J1"] + p["a3"] * p["r3"] * p["TL"] / p["J3"]
    s_hat = s13 / (p["omega_n"] ** 2 * p["bc"])
    return s_hat / (p["a3"] ** 2 * (nu1 + 2.0 * nu3))


# --------------------------------------------------------------------------------------------
# Model description
# --------------------------------------------------------------------------------------------


def test_fmpy_validate_finds_no_problem(fmu):
    assert validate_fmu(str(fmu.path)) == []


def test_co_simulation_capabilities(fmu):
    md = fmu.model_description
    cs = md.coSimulation
    assert md.fmiVersion == "2.0"
    # Model Exchange is declared too, from the same binary (tests/python/test_model_exchange.py).
    assert md.modelExchange.modelIdentifier == cs.modelIdentifier
    assert cs.modelIdentifier == "CombiningGear"
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate
    assert cs.canNotUseMemoryManagementFunctions
    assert not cs.canBeInstantiatedOnlyOncePerProcess
    assert not cs.needsExecutionTool
    categories = {c.name for c in md.logCategories}
    assert {"logStatusError", "logStatusWarning", "logEvents", "logAll"} <= categories


def expected_variables(fmu):
    """(name, type, causality, variability, unit) of every variable of the contract."""
    rows = []
    rows += [(n, "Real", "parameter", "fixed", u) for n, u in FIXED_REAL_PARAMETERS.items()]
    rows += [(n, "Real", "parameter", "tunable", u) for n, u in TUNABLE_REAL_PARAMETERS.items()]
    rows += [(n, "Integer", "parameter", "fixed", None) for n in INTEGER_PARAMETERS]
    rows += [(n, "Integer", "parameter", "tunable", None) for n in TUNABLE_INTEGER_PARAMETERS]
    rows += [(n, "Boolean", "parameter", "fixed", None) for n in BOOLEAN_PARAMETERS]
    rows += [(n, "Real", "input", "continuous", u) for n, u in INPUTS.items()]
    rows += [(n, "Real", "output", None, u) for n, u in REAL_OUTPUTS.items()]
    rows += [(n, "Real", "output", "continuous", "m") for n in translation_names(fmu)]
    rows += [(n, "Integer", "output", "discrete", None) for n in INTEGER_OUTPUTS]
    rows += [(n, "Real", "calculatedParameter",
              "tunable" if n in TUNABLE_CALCULATED else "fixed", u)
             for n, u in CALCULATED_PARAMETERS.items()]
    return rows


def test_variables_have_the_contract_types_causalities_variabilities_and_units(fmu):
    problems = []
    for name, typ, causality, variability, unit in expected_variables(fmu):
        v = fmu.variables.get(name)
        if v is None:
            problems.append(f"{name}: missing")
            continue
        got = (v.type, v.causality, v.variability, unit_of(v))
        if variability is None:  # Real outputs: continuous, or discrete for piecewise ones
            ok_var = v.variability in ("continuous", "discrete")
            if name.startswith(("delta", "F", "w")):
                ok_var = v.variability == "continuous"
            want = (typ, causality, v.variability if ok_var else "continuous|discrete", unit)
        else:
            want = (typ, causality, variability, unit)
        if got != want:
            problems.append(f"{name}: got {got}, want {want}")
    assert problems == []


def test_every_variable_has_a_description_and_a_unique_value_reference(fmu):
    variables = fmu.model_description.modelVariables
    assert [v.name for v in variables if not (v.description or "").strip()] == []
    by_type: dict = {}
    for v in variables:
        by_type.setdefault(v.type, []).append(v.valueReference)
    for typ, vrs in by_type.items():
        assert len(vrs) == len(set(vrs)), f"duplicate {typ} value references"


def test_units_and_display_units(fmu):
    md = fmu.model_description
    units = {u.name: u for u in md.unitDefinitions}
    beta, w1 = fmu.variables["beta"], fmu.variables["w1"]
    assert (unit_of(beta), display_unit_of(beta)) == ("rad", "deg")
    assert (unit_of(w1), display_unit_of(w1)) == ("rad/s", "rpm")
    deg = {d.name: d for d in units["rad"].displayUnits}["deg"]
    rpm = {d.name: d for d in units["rad/s"].displayUnits}["rpm"]
    assert deg.factor == pytest.approx(180.0 / math.pi, rel=1e-12)
    assert rpm.factor == pytest.approx(60.0 / TAU, rel=1e-12)
    assert (deg.offset, rpm.offset) == (0.0, 0.0)
    assert units["rad"].baseUnit.rad == 1
    assert (units["rad/s"].baseUnit.rad, units["rad/s"].baseUnit.s) == (1, -1)
    # every unit a variable uses is defined
    used = {unit_of(v) for v in md.modelVariables} - {None}
    assert used <= set(units)


def test_outputs_start_exact_and_model_structure(fmu):
    md = fmu.model_description
    for name in POINCARE:
        v = fmu.variables[name]
        assert v.initial == "exact", name
        assert float(v.start) == 0.0, name
    outputs = {u.variable.name for u in md.outputs}
    declared = {v.name for v in md.modelVariables if v.causality == "output"}
    assert outputs == declared


def test_default_experiment_is_a_few_hundred_mesh_periods(fmu, gear):
    exp = fmu.model_description.defaultExperiment
    assert exp is not None and exp.stopTime is not None and exp.stepSize is not None
    step, stop = float(exp.stepSize), float(exp.stopTime)
    start = float(exp.startTime or 0.0)
    # exactly one mesh period (to the digits of a double), so fixed steps of it sample one phase
    assert step == pytest.approx(gear.mesh_period, rel=1e-12)
    periods = (stop - start) / step
    assert 100 <= periods <= 5000
    assert periods == pytest.approx(round(periods), abs=1e-6)


# --------------------------------------------------------------------------------------------
# Calculated parameters against the formulas
# --------------------------------------------------------------------------------------------


def test_calculated_parameters_at_the_defaults(gear):
    want = geometry(read_parameters(gear, GEOMETRY_INPUTS))
    got = read_parameters(gear, want)
    for name in want:
        assert got[name] == pytest.approx(want[name], rel=1e-12, abs=1e-15), name
        assert got[name] == pytest.approx(MODEL_NUMBERS[name], rel=2e-4, abs=1e-4), name


def test_calculated_parameters_follow_the_geometry(make_gear):
    params = {"z1": 19, "z3": 57, "mn": 4e-3, "alpha_n": math.radians(20.0),
              "beta": math.radians(30.0), "J1": 0.02, "J3": 0.05, "km1": 1.0e9, "omega": 0.8}
    gear = make_gear().initialize(**params)
    assert read_parameters(gear, GEOMETRY_INPUTS) == pytest.approx(params, rel=1e-15)
    want = geometry(params)
    got = read_parameters(gear, want)
    for name in want:
        assert got[name] == pytest.approx(want[name], rel=1e-12, abs=1e-15), name


# --------------------------------------------------------------------------------------------
# Simulation through fmpy
# --------------------------------------------------------------------------------------------


def test_simulate_fmu_with_the_defaults(fmu):
    exp = fmu.model_description.defaultExperiment
    start, stop, step = float(exp.startTime or 0.0), float(exp.stopTime), float(exp.stepSize)
    res = simulate_fmu(str(fmu.path), output=list(POINCARE) + ["phase", "contact13", "mesh_period"])
    n = round((stop - start) / step)
    assert len(res) == n + 1
    assert res["time"][0] == start
    assert res["time"][-1] == pytest.approx(stop, rel=1e-12)
    for name in POINCARE:
        assert np.all(np.isfinite(res[name])), name
    assert np.any(res["delta13"] != 0.0)
    assert set(np.unique(res["contact13"])) <= {-1, 0, 1}
    # the mesh phase advances by 2π per mesh period of FMU time
    T = res["mesh_period"][-1]
    drift = [wrap_angle(p - TAU * (t - start) / T) for t, p in zip(res["time"], res["phase"])]
    assert np.max(np.abs(drift)) < 1e-8


def run_sampled(gear: GearSlave, n_periods: int, per_period: int) -> dict:
    """Step ``n_periods`` mesh periods in ``per_period`` steps each; after every step read the
    Real outputs and contact13 (Integer). Returns arrays by name."""
    reals = list(POINCARE) + ["F13", "F23", "w1", "w2", "w3", "phase", "theta3"]
    vrs = [gear.vr(n) for n in reals]
    vr_c = [gear.vr("contact13"), gear.vr("contact23")]
    h = gear.mesh_period / per_period
    rows, contacts = [], []
    for _ in range(n_periods * per_period):
        gear.step(h)
        rows.append(gear.slave.getReal(vrs))
        contacts.append(gear.slave.getInteger(vr_c))
    data = {n: np.array(col) for n, col in zip(reals, np.array(rows).T)}
    data["contact13"], data["contact23"] = np.array(contacts).T
    return data


@pytest.fixture(scope="module")
def settled_run(fmu):
    """The default FMU after 1000 transient mesh periods (one doStep each), then 200 periods
    sampled 32 times per period; with the parameters the checks need."""
    gear = GearSlave(fmu, name="settled")
    try:
        gear.initialize()
        w0 = dict(zip(("w1", "w2", "w3"), gear.get_reals(["w1", "w2", "w3"])))
        transient = gear.run_periods(1000, POINCARE)
        data = run_sampled(gear, 200, 32)
        params = read_parameters(gear, ("b", "bc", "km1", "km2", "mk", "xi", "psi1", "psi2",
                                        "J1", "J2", "J3", "r1", "r3", "omega_n", "z1", "z3"))
        params["P_static"] = static_elastic(gear)
        params["L0"] = (params["J1"] * w0["w1"] + params["J2"] * w0["w2"]
                        + params["r1"] / params["r3"] * params["J3"] * w0["w3"])
    finally:
        gear.close()
    return transient, data, params


def test_per_period_stepping_stays_finite_and_bounded(settled_run):
    transient, data, p = settled_run
    assert np.all(np.isfinite(transient))
    for name, values in data.items():
        assert np.all(np.isfinite(values)), name
    # bounded: the deflection stays within a few backlash widths plus the error amplitude
    assert np.max(np.abs(data["delta13"])) < 5.0


def test_contact_state_matches_the_deflection(settled_run):
    _, data, p = settled_run
    for k in ("13", "23"):
        delta, contact = data["delta" + k], data["contact" + k]
        assert set(np.unique(contact)) <= {-1, 0, 1}
        want = np.where(delta > p["b"], 1, np.where(delta < -p["b"], -1, 0))
        assert np.array_equal(contact, want), k
    assert np.any(data["contact13"] == 1)


def test_mesh_force_output_is_the_force_law(settled_run):
    """F = k_m(1 + m_k sin φₖ) f(δ) + c δ̇ with δ = b_c Δ, δ̇ = b_c ωₙ Δ′ and
    c = 2ξ√(k_m/(1/Mₖ + 1/M₃)) (model.md section 4), from the other outputs [N]."""
    _, data, p = settled_run
    bc, b = p["bc"], p["b"]
    inv_m3 = p["r3"] ** 2 / p["J3"]
    for k, km, J, psi in (("13", p["km1"], p["J1"], p["psi1"]), ("23", p["km2"], p["J2"], p["psi2"])):
        delta, rate = data["delta" + k], data["delta" + k + "_rate"]
        g = np.where(delta > b, delta - b, np.where(delta < -b, delta + b, 0.0))
        c = 2.0 * p["xi"] * math.sqrt(km / (p["r1"] ** 2 / J + inv_m3))
        stiffness = km * (1.0 + p["mk"] * np.sin(data["phase"] + psi)) * bc * g
        damping = c * bc * p["omega_n"] * rate
        scale = np.abs(stiffness) + np.abs(damping) + km * bc * 1e-6
        assert np.max(np.abs(data["F" + k] - stiffness - damping) / scale) < 1e-9, k


def test_mean_mesh_force_balances_the_torques(settled_run):
    """Averaging the reduced equations over a window of W = 200 mesh periods (τ-length
    2π·200/ω ≈ 1257) leaves ⟨P13⟩ = ⟨P23⟩ = ŝ/(a₃²(ν₁ + 2ν₃)) (identical pinions, T₁ = T₂) up to
    boundary terms [Δ′ − u·X′]/W of order 2/1257 ≈ 0.0016, about 1.3 % of P ≈ 0.129: 5 % allowed,
    which also covers the 32-point sampling of each period."""
    _, data, p = settled_run
    assert p["P_static"] == pytest.approx(STATIC_ELASTIC, abs=1e-6)
    for k, km in (("13", p["km1"]), ("23", p["km2"])):
        mean_p = np.mean(data["F" + k]) / (km * p["bc"])
        assert mean_p == pytest.approx(p["P_static"], rel=0.05), k


def test_mean_deflection_near_the_static_deflection(make_gear):
    """While a mesh keeps contact, (1 + m_k sin φ)(Δ − b) + 2ξΔ′ averages to the static
    P ≈ 0.129067 (the force balance above), so ⟨Δ⟩ − Δ_static = −m_k⟨sin φ (Δ − b)⟩ + O(1/W),
    bounded by m_k·max|Δ − b| + 0.005. At the defaults the mesh loses contact about half of the
    time (Δ spans about −0.15 … 0.54) and the mean deflection is far from the static one, so this
    uses a milder excitation (En = 0.1, mk = 0.05) that keeps contact throughout; the
    per-mesh-period loop (1000 periods) comes first, then 200 periods sampled 32 times each."""
    gear = make_gear().initialize(En=0.1, mk=0.05)
    assert np.all(np.isfinite(gear.run_periods(1000)))
    data = run_sampled(gear, 200, 32)
    b, mk = gear.get("b"), gear.get("mk")
    static = b + static_elastic(gear)
    assert static == pytest.approx(STATIC_DELTA, abs=1e-6)
    for k in ("13", "23"):
        delta = data["delta" + k]
        assert np.all(data["contact" + k] == 1), k
        bound = mk * np.max(np.abs(delta - b)) + 0.005
        assert abs(np.mean(delta) - static) <= bound, k
        assert np.mean(delta) == pytest.approx(STATIC_DELTA, abs=0.05), k


def test_pinion_speeds_follow_the_gear_ratio_on_average(settled_run):
    """θ̇₁ − (r₃/r₁)θ̇₃ = (δ̇13 − u13·ζ̇ + ė₁)/(a₃r₁) has a mean of a bounded difference over the
    window: ⟨w1⟩/⟨w3⟩ = z3/z1 to within the boundary term [δ13 − u13·ζ + e₁]/(a₃r₁·W), about
    4e-5 relative for |δ| ≲ 0.5 b_c over W = 200 periods; 2e-4 allowed."""
    _, data, p = settled_run
    ratio = p["z3"] / p["z1"]
    assert np.mean(data["w1"]) / np.mean(data["w3"]) == pytest.approx(ratio, rel=2e-4)
    assert np.mean(data["w2"]) / np.mean(data["w3"]) == pytest.approx(ratio, rel=2e-4)


def test_angular_momentum_of_the_balanced_drive_is_conserved(settled_run):
    """With r₁ = r₂ and balanced torques (T₁ + T₂ = (r₁/r₃)T_L, the default T_L), the rotation
    equations of model.md section 5 give d/dt [J₁θ̇₁ + J₂θ̇₂ + (r₁/r₃)J₃θ̇₃] = 0: the mesh forces
    cancel. The integrated states give L linearly, up to the transmission-error rate ė₁(t) in
    the recovery of θ̇₁, which Gill's method integrates only to its quadrature accuracy: L drifts
    by about 3e-9 relative over the 1200 periods; 1e-7 allowed (a wrong force vector or lever
    arm would change L by order one) [kg·m²/s]."""
    _, data, p = settled_run
    L = p["J1"] * data["w1"] + p["J2"] * data["w2"] + p["r1"] / p["r3"] * p["J3"] * data["w3"]
    L0 = p["L0"]
    assert np.max(np.abs(L - L0)) / abs(L0) < 1e-7


# --------------------------------------------------------------------------------------------
# Static equilibrium
# --------------------------------------------------------------------------------------------


def settle(gear: GearSlave, chunk_periods: int = 1000, max_chunks: int = 80) -> int:
    """Step in doSteps of ``chunk_periods`` mesh periods until Δ13, Δ23 change by < 1e-12
    between chunks; returns the number of chunks (fails if it never settles)."""
    T = gear.mesh_period
    last = gear.get_reals(["delta13", "delta23"])
    for k in range(1, max_chunks + 1):
        gear.step(chunk_periods * T)
        now = gear.get_reals(["delta13", "delta23"])
        if max(abs(a - b) for a, b in zip(now, last)) < 1e-12:
            return k
        last = now
    pytest.fail(f"not settled after {max_chunks * chunk_periods} mesh periods: Δ = {last}")


@pytest.mark.parametrize("torque", [400.0, 250.0], ids=["T0=400", "T0=250"])
def test_static_equilibrium(make_gear, fmu, torque):
    """mk = En = 0 (no excitation): from rest the damped motion settles on the static
    equilibrium Δ13 = Δ23 = b + ŝ/(a₃²(ν₁ + 2ν₃)); the bearings carry the mesh forces,
    kᵢζᵢ = −u13|ᵢF13 − u23|ᵢF23, and the gear is in torque balance."""
    gear = make_gear("static")
    z1, z3 = 23, 67
    gear.initialize(mk=0.0, En=0.0, T1=torque, T2=torque, TL=2.0 * torque * z3 / z1)
    settle(gear)
    names = ["delta13", "delta23", "delta13_rate", "delta23_rate", "F13", "F23", "w1", "w3"]
    v = dict(zip(names, gear.get_reals(names)))
    p = read_parameters(gear, ("b", "bc", "km1", "kb1", "kb2", "kb3", "a1", "a2", "a3", "a4",
                               "a5", "r1", "r3", "TL"))
    elastic = static_elastic(gear)
    assert v["delta13"] == pytest.approx(p["b"] + elastic, rel=1e-8)
    assert v["delta23"] == pytest.approx(p["b"] + elastic, rel=1e-8)
    assert abs(v["delta13_rate"]) < 1e-9 and abs(v["delta23_rate"]) < 1e-9
    if torque == 400.0:  # the numbers model.md section 8 quotes for the defaults
        assert v["delta13"] == pytest.approx(STATIC_DELTA, abs=1e-6)
        assert v["F13"] == pytest.approx(STATIC_ELASTIC * p["km1"] * p["bc"], rel=1e-5)
    F13, F23 = v["F13"], v["F23"]
    assert F13 == pytest.approx(elastic * p["km1"] * p["bc"], rel=1e-8)
    assert F23 == pytest.approx(F13, rel=1e-9)
    assert gear.get("contact13") == 1 and gear.get("contact23") == 1
    # gear torque balance J3 θ̈3 = −TL + a3 r3 (F13 + F23) = 0 and rigid mesh kinematics
    assert p["a3"] * p["r3"] * (F13 + F23) == pytest.approx(p["TL"], rel=1e-8)
    assert v["w1"] == pytest.approx(v["w3"] * p["r3"] / p["r1"], rel=1e-9)
    # bearings: k ζ = −u13 F13 − u23 F23 with the projection vectors of model.md section 3
    a1, a2, a3, a4, a5 = (p[f"a{i}"] for i in range(1, 6))
    kb1, kb2, kb3 = p["kb1"], p["kb2"], p["kb3"]
    want = [a2 * F13 / kb1, a3 * F13 / kb1, a1 * F13 / kb1,
            -a3 * F23 / kb2, -a2 * F23 / kb2, a1 * F23 / kb2,
            a3 * (F23 - F13) / kb3, a5 * (F13 - F23) / kb3, -a4 * (F13 + F23) / kb3]
    got = gear.get_reals(translation_names(fmu))
    scale = abs(F13) / kb1
    assert np.allclose(got, want, rtol=1e-7, atol=1e-9 * scale), list(zip(got, want))


# --------------------------------------------------------------------------------------------
# Time bookkeeping and the mesh phase
# --------------------------------------------------------------------------------------------


def test_last_successful_time_after_n_mesh_periods(gear):
    T = gear.mesh_period
    assert gear.last_successful_time() == 0.0
    n = 1000
    for _ in range(n):
        gear.step(T)
    assert gear.last_successful_time() == pytest.approx(n * T, rel=1e-12)
    assert gear.slave.getBooleanStatus(fmi2Terminated) is False
    # a doStep of exactly one mesh period samples the same mesh phase: φ ≡ 0 (mod 2π)
    assert abs(wrap_angle(gear.get("phase"))) < 1e-8


def test_time_and_phase_with_mixed_step_sizes(make_gear):
    """Steps of assorted sizes (some below one Gill substep of T/128) from a non-zero start
    time: the FMU's time is start + Σh and the phase is 2π(t − t₀)/T (time excitation)."""
    t0 = 1.25
    gear = make_gear().initialize(start_time=t0)
    T = gear.mesh_period
    sizes = [T / 3, T / 7, 2.5 * T, T / 1000, T / 128, 3 * T, T / 2000, T]
    total = []
    for h in sizes * 5:
        gear.step(h)
        total.append(h)
        assert gear.last_successful_time() == pytest.approx(t0 + math.fsum(total), rel=1e-12)
        assert abs(wrap_angle(gear.get("phase") - TAU * math.fsum(total) / T)) < 1e-9
    assert np.all(np.isfinite(gear.get_reals(POINCARE)))


def test_one_step_of_ten_periods_matches_ten_steps_of_one(make_gear):
    """Fixed substeps of T/128 either way: the same trajectory up to rounding of the substep
    times (bit-identity is not claimed)."""
    a = make_gear("a").initialize()
    b = make_gear("b").initialize()
    T = a.mesh_period
    for _ in range(5):
        a.step(10 * T)
        for _ in range(10):
            b.step(T)
        np.testing.assert_allclose(a.get_reals(POINCARE), b.get_reals(POINCARE), rtol=0, atol=1e-8)


# --------------------------------------------------------------------------------------------
# Tunable parameters mid-run
# --------------------------------------------------------------------------------------------


def test_tunable_omega_changes_the_period_without_a_phase_jump(gear):
    T0 = gear.mesh_period
    omega_n = gear.get("omega_n")
    gear.run_periods(100)
    # a step of T0/8 advances the phase by 2π/8
    p0 = gear.get("phase")
    gear.step(T0 / 8)
    p1 = gear.get("phase")
    assert wrap_angle(p1 - p0) == pytest.approx(TAU / 8, abs=1e-9)

    gear.set(omega=1.2)
    assert gear.get("omega") == 1.2
    T1 = gear.mesh_period
    assert T1 == pytest.approx(TAU / (1.2 * omega_n), rel=1e-12)
    assert T1 == pytest.approx(T0 / 1.2, rel=1e-12)
    assert gear.get("omega_n") == omega_n
    assert gear.get("phase") == p1  # setting ω does not touch the phase

    # the phase continues from where it was, now at the new rate: 2π/8 per T1/8
    gear.step(T1 / 8)
    p2 = gear.get("phase")
    assert wrap_angle(p2 - p1) == pytest.approx(TAU / 8, abs=1e-9)
    data = gear.run_periods(500)
    assert np.all(np.isfinite(data))
    assert abs(wrap_angle(gear.get("phase") - p2)) < 1e-8  # whole periods later: same phase


def test_other_tunables_change_mid_run(gear):
    gear.run_periods(50)
    changes = {"En": 0.5, "b": 0.05, "xi": 0.02, "mk": 0.1, "xi_b": 0.02, "psi1": 0.3, "psi2": -0.3}
    gear.set(**changes)
    for name, value in changes.items():
        assert gear.get(name) == value, name
    assert np.all(np.isfinite(gear.run_periods(200)))


# --------------------------------------------------------------------------------------------
# Other modes
# --------------------------------------------------------------------------------------------


def test_angle_excitation_phase_follows_the_gear(make_gear):
    """excitation = 2: φ = z3 θ3, integrated as a state, so phase ≡ z3·theta3 (mod 2π)."""
    gear = make_gear().initialize(excitation=2)
    z3 = gear.get("z3")
    for _ in range(20):
        data = gear.run_periods(10, POINCARE + ("phase", "theta3"))
        assert np.all(np.isfinite(data))
        phase, theta3 = data[-1, 4], data[-1, 5]
        assert abs(wrap_angle(phase - z3 * theta3)) < 1e-6


def first_period_error(make_gear, reference: np.ndarray, **settings) -> float:
    """Max |ΔΔ13|, |ΔΔ13′| after one mesh period against ``reference`` (same start)."""
    gear = make_gear(f"settings{len(settings)}").initialize(**settings)
    got = gear.run_periods(1)[0]
    assert np.all(np.isfinite(got))
    return float(np.max(np.abs(got[:2] - reference[:2])))


@pytest.fixture
def fine_first_period(make_gear) -> np.ndarray:
    """Δ13, Δ13′, Δ23, Δ23′ after the first mesh period with 2048 fixed substeps (the
    reference for the solver checks; its own error is ~1e-12, 2⁻⁸ of that of 128 substeps)."""
    return make_gear("fine").initialize(steps_per_period=2048).run_periods(1)[0]


def test_fixed_substeps_converge_at_fourth_order(make_gear, fine_first_period):
    """Gill's method with contact location: the first mesh period (which starts in the
    backlash gap and makes contact) has errors falling 2⁴ = 16 times per halving of the
    substep; observed orders between 3.5 and 4.5 accepted."""
    errors = [first_period_error(make_gear, fine_first_period, steps_per_period=n)
              for n in (32, 64, 128)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:])]
    assert all(3.5 < q < 4.5 for q in orders), (errors, orders)


def test_contact_location_beats_plain_stepping_across_the_dead_zone(make_gear, fine_first_period):
    """Without locating the crossings of Δ = ±b the step that crosses loses the fourth order."""
    located = first_period_error(make_gear, fine_first_period, locate_contacts=True)
    plain = first_period_error(make_gear, fine_first_period, locate_contacts=False)
    assert plain > 10 * located, (plain, located)


def test_adaptive_stepping_meets_its_tolerance(make_gear, fine_first_period):
    """The varying-step (step-doubling) Gill method: a tighter tolerance gives a smaller error,
    and at 1e-10 the first period is within 1e-6 of the reference."""
    loose = first_period_error(make_gear, fine_first_period, adaptive=True, tolerance=1e-6)
    tight = first_period_error(make_gear, fine_first_period, adaptive=True, tolerance=1e-10)
    assert tight < loose
    assert tight < 1e-6


def test_lyapunov_methods_agree_and_time_is_dimensionless(make_gear):
    """λ₁ over a window = Δlyapunov_sum/Δlyapunov_time, with lyapunov_time counting τ = ωₙt.
    At the defaults λ₁ ≈ +0.027 (model.md section 11); the two methods must agree."""
    rates = {}
    for method in (1, 2):
        gear = make_gear(f"lyap{method}").initialize(lyapunov=method)
        T = gear.mesh_period
        omega_n = gear.get("omega_n")
        gear.step(500 * T)
        s0, t0 = gear.get_reals(["lyapunov_sum", "lyapunov_time"])
        gear.step(2000 * T)
        s1, t1 = gear.get_reals(["lyapunov_sum", "lyapunov_time"])
        assert math.isfinite(s1)
        assert t1 - t0 == pytest.approx(omega_n * 2000 * T, rel=1e-3)
        rates[method] = (s1 - s0) / (t1 - t0)
    assert rates[1] == pytest.approx(rates[2], rel=0.10), rates


def test_lyapunov_off_reports_nothing(gear):
    gear.step(100 * gear.mesh_period)
    assert gear.get_reals(["lyapunov_sum", "lyapunov_time"]) == [0.0, 0.0]
