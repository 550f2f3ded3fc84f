"""The native drivetrain partners Motor, Shaft and Load, each alone: step responses with known
answers through fmpy, Model Exchange (fmpy's CVode) against Co-Simulation, and the packaged
binaries loaded by a C program (tests/partners/driver.c, compiled here with gcc) outside any
Python process: life cycle, refusals, state round trip.

The FMUs are those ``./scripts/package`` writes to ``target/fmu``."""

from __future__ import annotations

import math
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from gearsim.paths import REPO_ROOT as REPO

MODELS = ("Motor", "Shaft", "Load")
FMUS = {m: REPO / "target" / "fmu" / f"{m}.fmu" for m in MODELS}


@pytest.fixture(scope="module")
def fmus():
    for p in FMUS.values():
        if not p.is_file():
            pytest.fail(f"{p} not found: run ./scripts/package first", pytrace=False)
    return FMUS


def started(path, settings):
    md = read_model_description(str(path))
    where = extract(str(path))
    s = FMU2Slave(guid=md.guid, unzipDirectory=where,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="alone")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s.enterInitializationMode()
    s.setReal([vr[n] for n in settings], list(settings.values()))
    s.exitInitializationMode()
    return s, vr, where


def finish(s, where):
    s.terminate()
    s.freeInstance()
    shutil.rmtree(where, ignore_errors=True)


def test_shaft_rings_at_its_natural_frequency_with_its_damping_ratio(fmus):
    # The clamped shaft (w_b = 0, no drive torque) released from a twist: the frequency from
    # the zero crossings and the damping ratio from the logarithmic decrement of the maxima,
    # against √(k/J_a) and d/(2√(k J_a)).
    J, k, d = 0.01, 2e4, 1.5
    s, vr, where = started(fmus["Shaft"], {"J_a": J, "k": k, "d": d, "T_a": 0.0, "w_b": 0.0,
                                           "w_a": 0.0, "phi": 0.01})
    try:
        wn0, zeta0 = math.sqrt(k / J), d / (2 * math.sqrt(k * J))
        assert s.getReal([vr["natural_frequency"], vr["damping_ratio"]]) == \
            pytest.approx([wn0, zeta0], rel=1e-15)
        h = 2 * math.pi / wn0 / 200
        phi = [s.getReal([vr["phi"]])[0]]
        for i in range(2000):
            s.doStep(i * h, h)
            phi.append(s.getReal([vr["phi"]])[0])
    finally:
        finish(s, where)
    phi = np.asarray(phi)
    t = h * np.arange(len(phi))
    up = np.nonzero((phi[:-1] < 0) & (phi[1:] >= 0))[0]
    crossings = t[up] - h * phi[up + 1] / (phi[up + 1] - phi[up]) + h
    wd = 2 * math.pi * (len(crossings) - 1) / (crossings[-1] - crossings[0])
    inner = np.nonzero((phi[1:-1] > phi[:-2]) & (phi[1:-1] >= phi[2:]))[0] + 1
    c = 0.5 * (phi[inner - 1] - 2 * phi[inner] + phi[inner + 1])
    peaks = phi[inner] - (phi[inner + 1] - phi[inner - 1]) ** 2 / (16 * c)
    delta = math.log(peaks[0] / peaks[-1]) / (len(peaks) - 1)
    zeta = delta / math.sqrt(4 * math.pi ** 2 + delta ** 2)
    wn = wd / math.sqrt(1 - zeta ** 2)
    print(f"Shaft: ωn {wn:.9g} rad/s (analytic {wn0:.9g}), ζ {zeta:.7g} (analytic {zeta0:.7g})")
    assert wn == pytest.approx(wn0, rel=1e-6)
    assert zeta == pytest.approx(zeta0, rel=1e-4)


def test_motor_on_an_inertia_settles_as_the_pi_closed_loop(fmus):
    # The motor drives a rigid inertia J (integrated here exactly for the held torque). With a
    # fast torque lag the loop is J w'' + Kp w' + Ki w = Kp r' + Ki r: for a set-point step of
    # Δ, w − w0 = Δ (1 + A e^(p1 t) + B e^(p2 t)), p1,2 the roots of J p² + Kp p + Ki.
    J, kp, ki, lag, step = 0.02, 2.0, 40.0, 1e-5, 10.0
    s, vr, where = started(fmus["Motor"], {
        "w_start": 100.0, "w_end": 100.0 + step, "t_ramp_start": 0.0, "t_ramp_end": 0.0,
        "Kp": kp, "Ki": ki, "T_lag": lag, "T": 0.0, "w": 100.0})
    h, n = 1e-5, 30000
    w, T = 100.0, 0.0
    ws = [w]
    try:
        for i in range(n):
            s.setReal([vr["w"]], [w])
            s.doStep(i * h, h)
            T_new = s.getReal([vr["T"]])[0]
            w += 0.5 * (T + T_new) * h / J  # the torque's trapezoid over the step
            T = T_new
            ws.append(w)
    finally:
        finish(s, where)
    t = h * np.arange(n + 1)
    disc = math.sqrt(kp * kp - 4 * J * ki)
    p1, p2 = (-kp + disc) / (2 * J), (-kp - disc) / (2 * J)
    a = (kp * p1 + ki) / (J * p1 * (p1 - p2))
    b = (kp * p2 + ki) / (J * p2 * (p2 - p1))
    want = 100.0 + step * (1 + a * np.exp(p1 * t) + b * np.exp(p2 * t))
    got = np.asarray(ws)
    worst = float(np.max(np.abs(got - want)))

    def settling(y):  # the last time |y − final| exceeds 2 % of the step
        out = np.nonzero(np.abs(y - (100.0 + step)) > 0.02 * step)[0]
        return t[out[-1] + 1] if len(out) else 0.0

    ts, ts0 = settling(got), settling(want)
    print(f"Motor on J = {J}: largest |w − analytic| = {worst:.3e} rad/s of a {step} rad/s step; "
          f"2 % settling {ts * 1e3:.3f} ms (analytic {ts0 * 1e3:.3f} ms); poles {p1:.2f}, "
          f"{p2:.2f} 1/s")
    assert worst < 2e-3 * step
    assert ts == pytest.approx(ts0, rel=5e-3)


def test_load_torque_curve_over_speed(fmus):
    s, vr, where = started(fmus["Load"], {"T0": 50.0, "c1": 0.2, "c2": 3e-3, "w": 0.0})
    try:
        for i, w in enumerate(np.linspace(-400.0, 400.0, 17)):
            s.setReal([vr["w"]], [w])
            s.doStep(i * 1e-3, 1e-3)
            assert s.getReal([vr["TL"]])[0] == pytest.approx(50 + 0.2 * w + 3e-3 * w * abs(w),
                                                             rel=1e-15, abs=1e-12)
    finally:
        finish(s, where)


@pytest.fixture(scope="module")
def driver(tmp_path_factory):
    if shutil.which("gcc") is None:
        pytest.fail("gcc is needed to build the C driver", pytrace=False)
    exe = tmp_path_factory.mktemp("driver") / "driver"
    subprocess.run(["gcc", "-O1", "-Wall", "-Wextra", "-Werror", "-o", str(exe),
                    str(REPO / "tests" / "partners" / "driver.c"), "-ldl", "-lm"], check=True)
    return exe


@pytest.mark.parametrize("model", MODELS)
def test_c_driver_runs_the_packaged_binary_outside_python(fmus, driver, model, tmp_path):
    md = read_model_description(str(fmus[model]))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    # The driver's value references are the table's.
    known = {"Motor": {"w_start": 1, "T_lag": 7, "T_max": 8, "w": 20, "T": 30},
             "Load": {"T0": 1, "c2": 3, "w": 10, "TL": 20},
             "Shaft": {"k": 2, "T_a": 10, "w_b": 11, "w_a": 20, "phi": 21, "energy": 24,
                       "dissipated_energy": 26, "work_a": 27, "work_b": 28,
                       "natural_frequency": 40, "damping_ratio": 41}}[model]
    assert {n: vrs[n] for n in known} == known
    with zipfile.ZipFile(fmus[model]) as z:
        z.extractall(tmp_path)
    lib = tmp_path / "binaries" / "linux64" / f"{model}.so"
    # The number of continuous states: Motor's and Shaft's Model Exchange cycles run too.
    nx = len(md.derivatives)
    r = subprocess.run([str(driver), str(lib), md.guid, model, "3", str(nx)],
                       capture_output=True, text=True, timeout=120, env={"PATH": "/usr/bin:/bin"})
    print(r.stdout)
    assert r.returncode == 0, r.stderr
    assert f"partner driver: {model}, 3 cycles" in r.stdout
    assert f"{model} (Model Exchange" in r.stdout  # its known answer, in the last cycle


# Model Exchange: fmpy's CVode (rtol 1e-10) against the FMU's own RK4 of Co-Simulation, with
# constant inputs, on the output grid. (Motor: W, T0 off equilibrium on the ramp; Shaft: driven
# at end a with end b turning.)
ME_CASES = {
    "Motor": ({"w": 1000.0, "T": 300.0, "t_ramp_start": 0.0}, 0.1, 1e-3, ("I", "T", "w_ref")),
    "Shaft": ({"T_a": 500.0, "w_b": 1000.0}, 0.01, 1e-4,
              ("w_a", "phi", "theta_a", "dissipated_energy", "work_a", "work_b", "T_b")),
}


@pytest.mark.parametrize("model", sorted(ME_CASES))
def test_model_exchange_with_cvode_agrees_with_the_cosimulation_rk4(fmus, model):
    from fmpy import simulate_fmu
    settings, stop, interval, names = ME_CASES[model]
    runs = {kind: simulate_fmu(str(fmus[model]), fmi_type=kind, start_values=settings,
                               stop_time=stop, output_interval=interval, relative_tolerance=1e-10,
                               output=list(names))
            for kind in ("ModelExchange", "CoSimulation")}
    me, cs = runs["ModelExchange"], runs["CoSimulation"]
    grid = cs["time"]
    worst = 0.0
    for n in names:
        at = np.interp(grid, me["time"], me[n])
        scale = max(np.max(np.abs(cs[n])), 1.0)
        worst = max(worst, float(np.max(np.abs(at - cs[n])) / scale))
    print(f"{model}: largest |ME (CVode) - CS (RK4)| / max|CS| = {worst:.1e}")
    # Measured: Motor 1.6e-7 (T), Shaft 1.0e-6 (T_b), the same with rtol 1e-12: the
    # truncation error of the Co-Simulation RK4 (substeps of T_lag/8; of 1/89 of a shaft period), not CVode's.
    assert worst < 5e-6, f"{model}: {worst:e}"
    md = read_model_description(str(fmus[model]))
    assert md.modelExchange is not None and md.modelExchange.providesDirectionalDerivative


# Load in Model Exchange: no continuous states (fmpy's CVode runs on a dummy state); its
# torque at each output point is the curve at the input fmpy set there, as in Co-Simulation,
# where it is the curve at the input held over the step that ended there.
LOAD = {"T0": 50.0, "c1": 0.2, "c2": 3e-3}


def load_curve(w):
    return LOAD["T0"] + LOAD["c1"] * w + LOAD["c2"] * w * np.abs(w)


@pytest.mark.parametrize("version", ["2", "3"])
def test_load_in_model_exchange_gives_its_co_simulation_torque(fmus, version):
    from fmpy import simulate_fmu
    path = fmus["Load"] if version == "2" else REPO / "target" / "fmu" / "fmi3" / "Load.fmu"
    md = read_model_description(str(path))
    assert md.modelExchange is not None and md.numberOfContinuousStates == 0
    assert md.numberOfEventIndicators == 0
    # No state derivatives, so no directional derivatives (fmpy reads only FMI 2.0's flag).
    with zipfile.ZipFile(path) as z:
        me_element = z.read("modelDescription.xml").decode().split("<ModelExchange ")[1]
    flag = "providesDirectionalDerivative" + ("s" if version == "3" else "") + '="false"'
    assert flag in me_element.split("/>")[0]
    # The speed ramps through zero and back: both branches of w |w|.
    signal = np.array([(0.0, -300.0), (0.05, 400.0), (0.1, -100.0)],
                      dtype=[("time", np.float64), ("w", np.float64)])
    runs = {kind: simulate_fmu(str(path), fmi_type=kind, start_values=LOAD, input=signal,
                               stop_time=0.1, output_interval=1e-3, output=["w", "TL"])
            for kind in ("ModelExchange", "CoSimulation")}
    me, cs = runs["ModelExchange"], runs["CoSimulation"]
    for kind, r in runs.items():
        assert len(r) >= 100, kind
        worst = np.max(np.abs(r["TL"] - load_curve(r["w"])))
        assert worst <= 1e-12 * np.max(np.abs(r["TL"])), (kind, worst)
    # ME reads the input at the output time itself: the ramp of the signal.
    want_w = np.interp(me["time"], signal["time"], signal["w"])
    assert np.max(np.abs(me["w"] - want_w)) < 1e-9
    # CS holds each input over a step, so its row k + 1 is ME's row k, bit for bit.
    assert np.array_equal(me["time"], cs["time"])
    for name in ("w", "TL"):
        assert np.array_equal(cs[name][1:], me[name][:-1]), name
    # With a constant input the two are bit for bit the same.
    const = {kind: simulate_fmu(str(path), fmi_type=kind, start_values=dict(LOAD, w=373.73),
                                stop_time=0.01, output_interval=1e-3, output=["TL"])
             for kind in ("ModelExchange", "CoSimulation")}
    assert np.array_equal(const["ModelExchange"]["TL"], const["CoSimulation"]["TL"])
    assert np.unique(const["ModelExchange"]["TL"]).tolist() == [load_curve(373.73)]
