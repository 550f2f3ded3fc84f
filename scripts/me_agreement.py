"""Agreement of fmpy's CVode on the Model Exchange FMU with the Co-Simulation FMU's located
Gill stepping (steps_per_period = 1024), at t = k mesh_period, for several CVode tolerances.

    .venv/bin/python scripts/me_agreement.py [PERIODS] [OMEGA EN]

Prints, per relative tolerance, the largest difference of delta13, delta13_rate, delta23,
delta23_rate over the samples and the number of state events fmpy recorded (the README's
table of the "Model Exchange" section). Measures only.
"""

from __future__ import annotations

import sys
import time

import numpy as np
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

FMU = "target/fmu/CombiningGear.fmu"
NAMES = ["delta13", "delta13_rate", "delta23", "delta23_rate"]


def gill(md, vr, settings, periods):
    s = FMU2Slave(guid=md.guid, unzipDirectory=extract(FMU), modelIdentifier="CombiningGear",
                  instanceName="cs")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    for k, v in settings.items():
        s.setReal([vr[k]], [v])
    s.setInteger([vr["steps_per_period"]], [1024])
    s.enterInitializationMode()
    s.exitInitializationMode()
    period = s.getReal([vr["mesh_period"]])[0]
    samples, t = [], 0.0
    for _ in range(periods):
        s.doStep(t, period)
        t += period
        samples.append(s.getReal([vr[n] for n in NAMES]))
    s.terminate()
    s.freeInstance()
    return period, np.array(samples)


def cvode(settings, periods, period, rtol):
    r = simulate_fmu(FMU, fmi_type="ModelExchange", start_values=settings,
                     stop_time=periods * period, output_interval=period,
                     relative_tolerance=rtol, output=NAMES)
    t = r["time"]
    rows = [np.flatnonzero(np.abs(t - k * period) <= 1e-9 * period)[-1]
            for k in range(1, periods + 1)]
    return np.array([[r[n][i] for n in NAMES] for i in rows]), int(np.sum(np.diff(t) == 0))


def main():
    periods = int(sys.argv[1]) if len(sys.argv) > 1 else 60
    omega, en = (float(sys.argv[2]), float(sys.argv[3])) if len(sys.argv) > 3 else (1.9, 1.0)
    settings = {"omega": omega, "En": en}
    md = read_model_description(FMU)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    period, reference = gill(md, vr, settings, periods)
    for rtol in (1e-6, 1e-8, 1e-10):
        t0 = time.time()
        samples, events = cvode(settings, periods, period, rtol)
        print(f"{settings}, {periods} periods, rtol {rtol:g}: largest difference "
              f"{np.abs(samples - reference).max():.3g}, {events} events, "
              f"{time.time() - t0:.1f} s")


if __name__ == "__main__":
    main()
