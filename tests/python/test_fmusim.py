"""Another importer: the Reference-FMUs' ``fmusim`` (its own FMI 2.0 and 3.0 loaders, CVode
and Euler solvers) on the packaged FMUs, when ``FMUSIM`` names its binary; skipped
otherwise (fmusim is not a dependency: build it from modelica/Reference-FMUs).

- every FMU it runs in every interface the FMU declares (and refuses one it does not);
- its Co-Simulation of CombiningGear gives fmpy's ``simulate_fmu`` Co-Simulation outputs
  (the same FMU, called the same way: equal to 1e-12 relative);
- its Model Exchange run with CVode at rtol 1e-8 agrees with Co-Simulation at the grid
  points it records (Δ13 to 1e-3 m of 0.385 m over 20 mesh periods: measured 2.7e-4).
"""

from __future__ import annotations

import csv
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from gearfmu import fmu_path

FMUSIM = os.environ.get("FMUSIM", "")
pytestmark = pytest.mark.skipif(not FMUSIM, reason="FMUSIM (the fmusim binary) not set")

FMI2 = fmu_path().parent
FMI3 = FMI2 / "fmi3"
PERIOD = 0.0003262090827812044  # s, one mesh period at the defaults (the DefaultExperiment step)
STOP = 20 * PERIOD


def fmusim(fmu: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [FMUSIM, *args, "--stop-time", repr(STOP), "--output-interval", repr(PERIOD),
         "--output-file", str(out), str(fmu)],
        capture_output=True, text=True, timeout=300)


def read(path: Path) -> dict[str, np.ndarray]:
    """The scalar columns of an fmusim CSV (array columns are space-separated: skipped)."""
    with open(path) as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    keep = [k for k, x in enumerate(body[0]) if " " not in x]
    return {head[k]: np.array([float(r[k]) for r in body]) for k in keep}


@pytest.mark.parametrize("fmu", sorted(FMI2.glob("*.fmu")) + sorted(FMI3.glob("*.fmu")),
                         ids=lambda p: f"{p.parent.name}-{p.stem}")
def test_fmusim_runs_every_declared_interface(fmu: Path, tmp_path: Path) -> None:
    md = read_model_description(str(fmu))
    runs = [("cs", "euler")] + [("me", s) for s in ("cvode", "euler")]
    for interface, solver in runs:
        r = fmusim(fmu, tmp_path / "out.csv", "--interface-type", interface, "--solver", solver)
        declared = md.coSimulation if interface == "cs" else md.modelExchange
        if declared is None:
            assert r.returncode != 0 and "not supported" in r.stdout + r.stderr, r
        else:
            assert r.returncode == 0, (interface, solver, r.stdout, r.stderr)
            assert len(read(tmp_path / "out.csv")["time"]) >= 21


@pytest.mark.parametrize("fmu", [FMI2 / "CombiningGear.fmu", FMI3 / "CombiningGear.fmu"],
                         ids=["fmi2", "fmi3"])
def test_fmusim_agrees_with_co_simulation(fmu: Path, tmp_path: Path) -> None:
    ref = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=STOP,
                       output_interval=PERIOD)
    r = fmusim(fmu, tmp_path / "cs.csv", "--interface-type", "cs")
    assert r.returncode == 0, r
    cs = read(tmp_path / "cs.csv")
    assert np.allclose(cs["time"], ref["time"], rtol=0, atol=1e-15)
    for name in ("delta13", "delta23", "w3", "F13"):
        scale = np.max(np.abs(ref[name]))
        assert np.max(np.abs(cs[name] - ref[name])) <= 1e-12 * scale, name
    r = fmusim(fmu, tmp_path / "me.csv", "--interface-type", "me", "--solver", "cvode",
               "--tolerance", "1e-8")
    assert r.returncode == 0, r
    me = read(tmp_path / "me.csv")
    matched = [(np.where(np.abs(me["time"] - t) < 1e-12)[0], k) for k, t in enumerate(ref["time"])]
    pairs = [(rows[-1], k) for rows, k in matched if len(rows)]
    assert len(pairs) >= 10, len(pairs)
    d = max(abs(me["delta13"][i] - ref["delta13"][k]) for i, k in pairs)
    assert d < 1e-3, d
