"""The coupled drivetrain: the native partner FMUs (Motor, Shaft, Load), the SSP file, the
harness's co-simulation master, and the checks that the coupled result is physics.

The FMUs are those ``./scripts/package`` writes to ``target/fmu`` (CombiningGear, Motor, Shaft,
Load);
the SSP files are written here from them (:func:`gearsim.coupling.couple.build_ssp`). The run-up of the
tests crosses the two highest linear modes of model.md §8 (1.5537 and 1.5605 ωₙ) with the mesh
frequency in 0.25 s of simulated time.
"""

from __future__ import annotations

import csv
import json
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from gearsim.coupling import couple
from gearsim.coupling.couple import column
from gearsim.coupling.drivetrain import CONNECTIONS, RunUp, read_ssp
from gearsim.coupling.master import CouplingError, Master, StepRejected
from gearsim.coupling.runup import MODES, order_amplitudes
from gearsim.fmu import GearFMU
from gearsim.paths import REPO_ROOT as REPO

FMUS = {m: REPO / "target" / "fmu" / f"{m}.fmu"
        for m in ("CombiningGear", "Motor", "Shaft", "Load")}

#: The test run-up: ω from 1.45 to 1.65 between 0.02 and 0.27 s.
RUNUP = RunUp(omega_start=1.45, omega_end=1.65, t_ramp_start=0.02, t_ramp_end=0.27, stop=0.3)


@pytest.fixture(scope="module")
def fmus():
    for m, p in FMUS.items():
        if not p.is_file():
            pytest.fail(f"{p} not found: run ./scripts/package first", pytrace=False)
    return FMUS


@pytest.fixture(scope="module")
def runup_ssp(fmus, tmp_path_factory):
    return couple.build_ssp(tmp_path_factory.mktemp("ssp") / "runup.ssp", RUNUP, fmus)


@pytest.fixture(scope="module")
def runup(runup_ssp):
    """The test run-up through the harness master (Gauss–Seidel, 16 steps per mesh period)."""
    return couple.run(runup_ssp, None, progress=False)


def slave(path: pathlib.Path, name: str):
    md = read_model_description(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    return s, {v.name: v.valueReference for v in md.modelVariables}


# ------------------------------------------------------------------------------------------------
# Partner FMUs
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", ["Motor", "Shaft", "Load"])
def test_partner_fmus_are_valid_native_fmus(fmus, model):
    assert validate_fmu(str(fmus[model])) == []
    md = read_model_description(str(fmus[model]))
    assert md.generationTool == "CombiningGear packager"
    assert md.coSimulation.modelIdentifier == model
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    units = {v.name: v.unit for v in md.modelVariables}
    ports = {"Motor": {"w": "rad/s", "T": "N.m"},
             "Shaft": {"T_a": "N.m", "w_b": "rad/s", "w_a": "rad/s", "T_b": "N.m"},
             "Load": {"w": "rad/s", "TL": "N.m"}}[model]
    assert {n: units[n] for n in ports} == ports
    # The binary is this project's library, not a Python one: it needs no libpython.
    import zipfile
    with zipfile.ZipFile(fmus[model]) as z:
        names = z.namelist()
        assert f"binaries/linux64/{model}.so" in names
        assert b"libpython" not in z.read(f"binaries/linux64/{model}.so")


def test_motor_tracks_its_ramp_and_saturates_without_windup(fmus):
    m, vr = slave(fmus["Motor"], "motor")
    try:
        m.setReal([vr[n] for n in ("w_start", "w_end", "t_ramp_start", "t_ramp_end", "T_max",
                                   "T")], [100.0, 200.0, 0.1, 0.2, 500.0, 50.0])
        m.enterInitializationMode()
        m.exitInitializationMode()
        assert m.getReal([vr["T"], vr["w_ref"]]) == [50.0, 100.0]
        t, h = 0.0, 1e-3
        # At the set-point the torque holds (no error, integral at the start torque).
        m.setReal([vr["w"]], [100.0])
        for _ in range(50):
            m.doStep(t, h)
            t += h
        assert m.getReal([vr["T"]])[0] == pytest.approx(50.0, abs=1e-12)
        # A shaft held far below the set-point: the torque rises to the limit and stays there.
        m.setReal([vr["w"]], [0.0])
        for _ in range(250):
            m.doStep(t, h)
            t += h
        T, w_ref = m.getReal([vr["T"], vr["w_ref"]])
        assert w_ref == 200.0                      # past the ramp's end
        assert T == pytest.approx(500.0, rel=1e-9)  # the limit, reached through the lag
        # Back at the set-point: without wind-up the command leaves the limit at once.
        m.setReal([vr["w"]], [210.0])
        m.doStep(t, 20e-3)
        assert m.getReal([vr["T"]])[0] < 490.0
    finally:
        m.terminate()
        m.freeInstance()


def test_motor_refuses_a_bad_parameter_with_its_name(runup_ssp):
    # Through the master, which asks every FMU to log its errors: the message names it.
    with pytest.raises(CouplingError, match=r"T_lag = 0(\.0)? is out of range: allowed \(0, inf\)"):
        Master(read_ssp(runup_ssp), parameters={"motor1.T_lag": 0.0}).close()
    with pytest.raises(CouplingError, match="t_ramp_end = 0.1 is before t_ramp_start = 0.2"):
        Master(read_ssp(runup_ssp), parameters={"motor2.t_ramp_start": 0.2,
                                                "motor2.t_ramp_end": 0.1}).close()
    with pytest.raises(CouplingError, match="omega = -1 is out of range"):
        Master(read_ssp(runup_ssp), parameters={"gear.omega": -1.0}).close()


def test_load_torque_is_constant_plus_drag(fmus):
    s, vr = slave(fmus["Load"], "load")
    try:
        s.setReal([vr["T0"], vr["c1"], vr["c2"], vr["w"]], [100.0, 0.5, 0.01, 20.0])
        s.enterInitializationMode()
        s.exitInitializationMode()
        assert s.getReal([vr["TL"]])[0] == pytest.approx(100 + 0.5 * 20 + 0.01 * 400)
        for k, w in enumerate((50.0, -30.0)):
            s.setReal([vr["w"]], [w])
            s.doStep(k * 1e-3, 1e-3)  # from where the last step ended
            assert s.getReal([vr["TL"]])[0] == pytest.approx(100 + 0.5 * w + 0.01 * w * abs(w))
    finally:
        s.terminate()
        s.freeInstance()


# ------------------------------------------------------------------------------------------------
# The SSP
# ------------------------------------------------------------------------------------------------


def test_ssp_is_standard_and_connects_the_ports(runup_ssp):
    system = read_ssp(runup_ssp)  # validates SystemStructure.ssd against the SSP 1.0 schema
    assert set(system.components) == {"motor1", "motor2", "shaft1", "shaft2", "load", "gear"}
    assert sorted(system.connections) == sorted(CONNECTIONS)
    ends = {(f"{e}.{ec}", f"{s}.{sc}") for s, sc, e, ec in CONNECTIONS}
    assert ("gear.T1", "shaft1.T_b") in ends and ("shaft1.T_a", "motor1.T") in ends
    assert ("motor1.w", "shaft1.w_a") in ends and ("shaft1.w_b", "gear.w1") in ends
    assert system.parameters["gear.excitation"] == ("Integer", "2")
    assert system.parameters["gear.energy_balance"] == ("Boolean", "true")
    assert system.stop == RUNUP.stop


def test_ssp_runs_under_fmpy(runup_ssp):
    from fmpy.ssp.simulation import simulate_ssp

    from gearsim.coupling.drivetrain import fmpy_parameter_set

    h = 2 * math.pi / (RUNUP.omega_start * 19261.2) / 16
    result = simulate_ssp(str(runup_ssp), stop_time=0.005, step_size=h,
                          parameter_set=fmpy_parameter_set(runup_ssp))
    assert len(result) >= 0.005 / h - 1
    for name in ("gear.w1", "gear.w3", "gear.F13", "motor1.T", "load.TL", "shaft1.T_b",
                 "shaft2.w_a"):
        assert np.all(np.isfinite(result[name])), name
    # Angle excitation and the set parameters are in effect: the gear turns at ω ωn / z3.
    assert result["gear.w3"][-1] == pytest.approx(1.45 * 19261.2 / 67, rel=0.05)


# ------------------------------------------------------------------------------------------------
# The run-up: physics checks
# ------------------------------------------------------------------------------------------------


def test_runup_power_balance_closes(runup):
    pb = runup["summary"]["power_balance"]
    # The torques do real work, the load takes most of it, damping and excitation are large.
    assert pb["input_work"] > 1e5 and pb["load_work"] > 0.9 * pb["input_work"]
    assert pb["dissipated"] > 1e3 and abs(pb["excitation_work"]) > 1e3
    # Exact at the ports (held torques times angle increments) and integrated with the state
    # in the gear (E_d, W_exc): what remains is the gear's integration error. Measured
    # -2.7e-3 J: 8e-9 of W_in, 1.9e-8 of E_d + |W_exc|.
    assert abs(pb["residual_per_input_work"]) < 1e-7, pb
    assert abs(pb["residual_per_dissipated_and_excitation"]) < 1e-6, pb


def test_runup_drivetrain_balance_closes_with_the_shafts(runup):
    pb = runup["summary"]["power_balance"]
    print(f"power balance: {pb}")
    # The shafts store and dissipate energy: the rotors speed up with the ramp, the dampers
    # take the torsional vibration.
    assert pb["motor_work"] > 1e5 and pb["shaft_delta_energy"] > 1e3
    assert pb["shaft_dissipated"] > 1.0
    # Each shaft's own balance (held motor torque times rotor angle in, ∫T_b w_b out) is its
    # integration error only.
    assert abs(pb["shaft_residual"]) < 1e-9 * pb["motor_work"], pb
    # From the motors to the load: what remains besides the integration errors of shafts and
    # gear is the work the explicit shaft-pinion coupling creates, which the balance names;
    # it is small against the work transmitted.
    assert abs(pb["drivetrain_residual_per_motor_work"]) < 1e-7, pb
    assert abs(pb["interface_work_per_motor_work"]) < 1e-2, pb


def test_runup_crosses_the_mesh_modes_and_the_force_peaks_between(runup):
    h = runup["history"]
    wn = runup["summary"]["omega_n"]
    oa = order_amplitudes(h, "F13", window=0.02)
    om, a1 = oa["mesh_frequency"], oa["orders"][1]
    # The window-mean mesh frequency starts below 1.5537 ωn and ends above 1.5605 ωn.
    assert om[0] < MODES[-2] * wn and om[-1] > MODES[-1] * wn
    # The first-order mesh force peaks inside the run, far above both ends: a resonance.
    k = int(np.argmax(a1))
    assert 0 < k < len(a1) - 1
    assert a1[k] > 2.0 * a1[0] and a1[k] > 2.0 * a1[-1]
    # and at the modes: within 2 % of 1.5605 ωn in the window-mean mesh frequency.
    print(f"order-1 F13 peak {a1[k]:.4g} N at Ω = {om[k] / wn:.4f} ωn")
    assert abs(om[k] / wn / MODES[-1] - 1) < 0.02, om[k] / wn


def test_mesh_frequency_is_z3_times_the_gear_speed(runup):
    h = runup["history"]
    z3 = runup["summary"]["z3"]
    w3, om = column(h, "w3"), column(h, "mesh_frequency")
    np.testing.assert_allclose(om, z3 * w3, rtol=1e-12)
    # The mesh phase really follows the gear's rotation: φ − φ₀ = z3 (θ3 − θ3₀) along the
    # whole run (both integrated states), to rounding.
    phi = np.unwrap(column(h, "phase"))
    turn = z3 * (column(h, "theta3") - column(h, "theta3")[0])
    assert np.max(np.abs((phi - phi[0]) - turn)) < 1e-9 * turn[-1]
    # and its rate is the mesh frequency: Δφ over each step against the trapezoid of Ω
    # (1/16 mesh period; the trapezoid's error is largest at the resonance, where Ω swings by
    # ±25 % within a mesh period: measured 0.8 % of a step's Δφ; the steps sit at the same
    # phases every period, so the error does not average out: 2.8e-4 of the total).
    dphi = np.diff(phi)
    trap = 0.5 * (om[1:] + om[:-1]) * np.diff(column(h, "time"))
    print(f"phase vs ∫Ω: worst step {np.max(np.abs(dphi - trap)) / np.max(dphi):.2e}, "
          f"total {abs(np.sum(trap) - (phi[-1] - phi[0])) / (phi[-1] - phi[0]):.2e}")
    assert np.max(np.abs(dphi - trap)) < 2e-2 * np.max(dphi)
    assert abs(np.sum(trap) - (phi[-1] - phi[0])) < 1e-3 * (phi[-1] - phi[0])
    # Through the teeth: over eighths of the run z1 Δθ1 = z3 Δθ3 (the transmission ratio;
    # what separates them is the change of deflection, ≤ 1 mm / (a3 r1) ≈ 0.04 rad).
    z1 = 23
    th1, th3 = column(h, "theta1"), column(h, "theta3")
    edges = np.linspace(0, len(th1) - 1, 9).astype(int)
    for i, j in zip(edges[:-1], edges[1:]):
        assert z1 * (th1[j] - th1[i]) == pytest.approx(z3 * (th3[j] - th3[i]), rel=2e-3)


# ------------------------------------------------------------------------------------------------
# Coupled at constant speed against the standalone FMU in time excitation
# ------------------------------------------------------------------------------------------------


def _standalone(omega: float, gear: dict, constants: dict, h: float, steps: int) -> np.ndarray:
    """The standalone gear in time excitation at ω from the same start: (Δ13, φ) per step."""
    with GearFMU(FMUS["CombiningGear"], instance_name="standalone") as g:
        static = constants["b"] + 400.0 / (constants["a3"] * constants["r1"] * constants["km1"]
                                           * constants["bc"])
        g.reset({"omega": omega, "delta13": static, "delta23": static,
                 "delta13_rate": -0.3 * omega, "delta23_rate": -0.3 * omega, **gear})
        s, vrs = g.slave, [g.vr("delta13"), g.vr("phase")]
        out, t = [s.getReal(vrs)], 0.0
        for _ in range(steps):
            s.doStep(t, h)
            t += h
            out.append(s.getReal(vrs))
    return np.asarray(out)


def _coupled_minus_standalone(fmus, tmp_path, omega: float, gear: dict, periods: int = 1000):
    """Largest |Δ13 coupled − Δ13 standalone| over the last 100 mesh periods, the coupled run
    taken at the standalone's mesh phases (cubic Hermite in φ with dΔ/dφ = Δ′/φ′: the
    motors hold the speed, not the angle, so the phases drift apart by a few 0.01 rad); and
    the coupled run's mean gear speed over those periods with the nominal ω ωn/z3."""
    from gearsim.coupling.drivetrain import gear_constants

    ru = RunUp(omega_start=omega, omega_end=omega, quadratic_share=0.0, stop=1.0, gear=gear)
    ssp = couple.build_ssp(tmp_path / f"const_{omega}.ssp", ru, fmus)
    c = gear_constants(fmus["CombiningGear"], gear)
    period = 2 * math.pi / (omega * c["omega_n"])
    res = couple.run(ssp, None, stop=periods * period, progress=False)
    h = res["history"]
    ref = _standalone(omega, gear, c, period / 16, periods * 16)
    phs = np.unwrap(ref[:, 1])
    phc = np.unwrap(column(h, "phase"))
    d, slope = column(h, "delta13"), column(h, "delta13_rate") / (
        column(h, "mesh_frequency") / c["omega_n"])
    late = (phs >= phs[0] + 2 * math.pi * (periods - 100)) & (phs <= phc[-1])
    x = phs[late]
    i = np.clip(np.searchsorted(phc, x) - 1, 0, len(phc) - 2)
    dx = phc[i + 1] - phc[i]
    u = (x - phc[i]) / dx
    at = ((2 * u**3 - 3 * u**2 + 1) * d[i] + (u**3 - 2 * u**2 + u) * dx * slope[i]
          + (-2 * u**3 + 3 * u**2) * d[i + 1] + (u**3 - u**2) * dx * slope[i + 1])
    diff = float(np.max(np.abs(at - ref[late, 0])))
    t = column(h, "time")
    w3 = column(h, "w3")[t >= t[-1] - 100 * period]
    nominal = omega * c["omega_n"] / c["z3"]
    return diff, float(np.ptp(ref[late, 0])), float(np.mean(w3)) / nominal - 1, \
        float(np.ptp(w3) / np.mean(w3))


def test_coupled_at_constant_speed_agrees_with_standalone_time_excitation(fmus, tmp_path):
    diff, span, speed_error, ripple = _coupled_minus_standalone(fmus, tmp_path, 0.7, {})
    diff10, span10, _, ripple10 = _coupled_minus_standalone(fmus, tmp_path, 0.7, {"J3": 0.42})
    print(f"coupled vs standalone at ω = 0.7: {diff:.3e} (Δ range {span:.3f}, gear speed "
          f"ripple {ripple:.2e}); with J3 × 10: {diff10:.3e} (range {span10:.3f}, ripple "
          f"{ripple10:.2e})")
    # The motors hold the mean speed: the mesh frequency is the standalone's ω ωn.
    assert abs(speed_error) < 1e-4, speed_error
    # Measured 4.5e-3 (0.45 µm; 5.6 % of the dynamic range 0.081): what differs is the
    # gear's own torsional vibration at the mesh frequency (ripple 1.6 % of w3), which in
    # angle excitation modulates the excitation (ë ∝ (z3 θ3')²) and in time excitation does
    # not.
    assert diff < 1e-2, diff
    # That is the whole difference: with ten times the gear inertia the ripple falls 8.5x
    # (to 1.9e-3) and the difference 46x (measured 9.9e-5).
    assert diff10 < diff / 10, (diff, diff10)


# ------------------------------------------------------------------------------------------------
# Harness master against fmpy.ssp; rewind and repeat
# ------------------------------------------------------------------------------------------------


def test_harness_jacobi_reproduces_fmpy_ssp_bit_for_bit(runup_ssp):
    h = 2 * math.pi / (RUNUP.omega_start * 19261.2) / 16
    stop = 0.01
    res = couple.run(runup_ssp, None, stop=stop, step=h, method="jacobi", start_inputs="zero",
                     progress=False)
    cmp = couple.compare_with_fmpy(runup_ssp, res["history"], h, stop)
    assert cmp["rows"] == len(res["history"]) - 1 and cmp["time_offset_max"] == 0.0
    for col, d in cmp["columns"].items():
        assert d["max_abs"] == 0.0, (col, d)
    # With the inputs started from the connected outputs instead (the master's default), the
    # first step differs from fmpy's (which applies 0 N·m and 0 rad/s during it): measured
    # ~3 % of a column's range after 0.02 s; here it must at least show.
    res2 = couple.run(runup_ssp, None, stop=stop, step=h, method="jacobi", progress=False)
    cmp2 = couple.compare_with_fmpy(runup_ssp, res2["history"], h, stop)
    assert cmp2["columns"]["F13"]["max_abs"] > 0.0


def test_repeated_steps_are_bit_identical_and_rewinding_changes_nothing(runup_ssp):
    stop = 0.004
    plain = couple.run(runup_ssp, None, stop=stop, rewind=False, progress=False)
    checked = couple.run(runup_ssp, None, stop=stop, check_repeat=1, progress=False)
    assert checked["summary"]["repeated_steps"] == checked["summary"]["steps"] > 100
    assert np.array_equal(plain["history"], checked["history"])


def test_a_rejected_step_is_rewound_and_retaken_with_half_the_step(runup_ssp):
    system = read_ssp(runup_ssp)
    record = {"gear": ["delta13", "theta3"]}
    h = 1e-5
    with Master(system, record=record) as a, Master(system, record=record) as b:
        tries = []

        def reject_first(m, step):
            tries.append(step)
            if len(tries) == 1:
                raise StepRejected("first try")

        taken = a.step(h, accept=reject_first)
        assert taken == h / 2 and tries == [h, h / 2] and a.rejected == 1
        b.step(h / 2)
        assert a.values == b.values and a.time == b.time == h / 2
        # A rejection without saved states cannot be rewound: an error, not a silent step.
        with pytest.raises(CouplingError, match="failed"):
            a.step(h, accept=lambda m, s: (_ for _ in ()).throw(StepRejected("no")),
                   rewind=False)


# ------------------------------------------------------------------------------------------------
# The command line
# ------------------------------------------------------------------------------------------------


def _gear(*args, cwd=REPO):
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([sys.executable, "-m", "gearsim", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


def test_couple_command_writes_history_summary_and_three_figures(runup_ssp, tmp_path):
    out = tmp_path / "out"
    r = _gear("couple", "--ssp", str(runup_ssp), "--stop", "0.02", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    with open(out / "history.csv", newline="") as f:
        header = next(csv.reader(f))
    for col in ("time", "w1", "w2", "w3", "mesh_frequency", "delta13", "F13", "T1", "T2", "TL"):
        assert col in header
    hist = couple.load_history(out / "history.csv")
    assert hist[-1, 0] == pytest.approx(0.02, abs=1e-15) and hist.shape[1] == len(couple.COLUMNS)
    summary = json.loads((out / "summary.json").read_text())
    assert abs(summary["power_balance"]["residual_per_input_work"]) < 1e-7
    for name in ("speeds.png", "mesh.png", "runup.png"):
        assert (out / name).stat().st_size > 10_000, name
    assert "power balance" in r.stdout


@pytest.mark.parametrize("args, message", [
    (["--ssp", "nowhere.ssp"], "no such SSP file"),
    (["--steps-per-period", "0"], "steps_per_period"),
    (["--set", "En=0.5"], "COMPONENT.NAME=VALUE"),
    (["--set", "gear.nonsense=1"], "no variable 'nonsense'"),
    (["--method", "jacobi", "--start-inputs", "zero", "--step", "-1"], "must be positive"),
])
def test_couple_command_refuses_bad_input_clearly(runup_ssp, tmp_path, args, message):
    if "--ssp" not in args:
        args = ["--ssp", str(runup_ssp), *args]
    r = _gear("couple", *args, "--stop", "0.001", "--out", str(tmp_path / "x"), "--quiet")
    assert r.returncode != 0
    assert message in r.stderr, r.stderr


def test_couple_too_short_for_the_runup_diagram_writes_the_rest_and_says_so(runup_ssp, tmp_path):
    # 0.001 s is 64 coupling steps: too few for one 16-sample spectrum window of the run-up
    # diagram. The run is still a run: history, summary and the two other figures are written.
    out = tmp_path / "short"
    r = _gear("couple", "--ssp", str(runup_ssp), "--stop", "0.001", "--out", str(out), "--quiet")
    assert r.returncode == 0, r.stderr
    assert "runup.png not drawn" in r.stderr and "16 samples" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    for name in ("history.csv", "summary.json", "speeds.png", "mesh.png"):
        assert (out / name).is_file(), name
    assert not (out / "runup.png").exists()
