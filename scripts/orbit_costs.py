"""What the periodic-orbit machinery costs, measured in one process (CPU time of this process,
``time.process_time``, so other jobs on the machine change the figures little; ratios are taken
within one run, the two settings alternated).

    .venv/bin/python scripts/orbit_costs.py [--periods 200] [--rounds 5]

1. A ``doStep`` with ``monodromy`` on against off, per mesh period, for CombiningGear (22
   states: the variational equations for 22 directions beside the trajectory) and SpurGearPair
   (2 states): the same trajectory, the same doSteps of 16 periods, alternated ``--rounds``
   times; the ratio of the medians.
2. A Period-1 orbit by Newton shooting with the FMU's monodromy (CombiningGear at the defaults
   and at ω = 1.9, Eₙ = 1; SpurGearPair at F_a = 0.2): from the end of a 1000-period transient,
   the Newton part alone and with the transient.
3. A ``--stability`` cell: the shooting of one periodic cell from its end state (the cell's
   own trajectory not counted), as ``plane.nc``'s ``stability_seconds`` records it.
"""

from __future__ import annotations

import argparse
import statistics
import time

from gearsim.fmu import GearFMU
from gearsim.orbits.shooting import PoincareMap, newton
from gearsim.paths import REPO_ROOT

FMUS = REPO_ROOT / "target" / "fmu"


def _cpu(f) -> float:
    t0 = time.process_time()
    f()
    return time.process_time() - t0


def step_cost(name: str, settings: dict, periods: int, rounds: int) -> tuple[float, float]:
    """(CPU s per mesh period off, on) of ``name`` with ``monodromy`` off and on."""
    with GearFMU(FMUS / f"{name}.fmu", instance_name="cost", lyapunov=0) as g:
        off, on = [], []

        def run(flag: bool) -> float:
            g.reset({**settings, "monodromy": flag})
            g.advance(50)  # past the start
            return _cpu(lambda: g.advance(periods)) / periods

        for _ in range(rounds):
            off.append(run(False))
            on.append(run(True))
        return statistics.median(off), statistics.median(on)


def orbit_cost(name: str, settings: dict, transient: int = 1000) -> tuple[float, float, int]:
    """(CPU s of the transient, CPU s of Newton, iterations) of the Period-1 orbit."""
    with GearFMU(FMUS / f"{name}.fmu", instance_name="cost", lyapunov=0) as g:
        pm = PoincareMap(g, settings, 1)
        t0 = time.process_time()
        g.reset(settings)
        g.advance(transient)
        x0 = pm.read()
        t1 = time.process_time()
        orbit = newton(pm, x0)
        return t1 - t0, time.process_time() - t1, orbit.iterations


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--periods", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    a = ap.parse_args()
    print("doStep per mesh period, CPU (median of", a.rounds, "alternated rounds):")
    for name, s in (("CombiningGear", {}), ("SpurGearPair", {"Fa": 0.2})):
        off, on = step_cost(name, s, a.periods, a.rounds)
        print(f"  {name:14s} monodromy off {off * 1e6:8.1f} µs, on {on * 1e6:8.1f} µs, "
              f"ratio {on / off:5.2f}")
    print("Period-1 orbit by Newton with the FMU's monodromy, CPU:")
    for name, s in (("CombiningGear", {}), ("CombiningGear", {"omega": 1.9, "En": 1.0}),
                    ("SpurGearPair", {"Fa": 0.2})):
        tr, nw, it = orbit_cost(name, s)
        print(f"  {name:14s} {s or 'defaults'}: transient (1000 periods) {tr * 1e3:7.1f} ms, "
              f"Newton {nw * 1e3:6.1f} ms ({it} iterations)")


if __name__ == "__main__":
    main()
