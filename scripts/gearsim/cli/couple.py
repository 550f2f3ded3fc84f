"""``gear couple`` (a drivetrain run-up co-simulated by the harness's master) and ``gear ssp``
(write that drivetrain as an SSP file): :mod:`gearsim.coupling`."""

from __future__ import annotations

import json
import pathlib
import re
from typing import Any

from ..coupling.drivetrain import RunUp


def _runup_from_args(a) -> RunUp:
    r = RunUp()
    changes = {k: getattr(a, k) for k in ("omega_start", "omega_end", "t_ramp_start",
                                           "t_ramp_end", "stop") if getattr(a, k) is not None}
    gear: dict[str, Any] = {}
    for item in a.gear or []:
        name, sep, value = item.partition("=")
        value = value.strip()
        if not sep:
            raise SystemExit(f"gear ssp: --gear {item!r}: expected NAME=VALUE")
        # Written as ssv:Boolean, ssv:Integer or ssv:Real by the value's Python type.
        if value in ("true", "false"):
            gear[name.strip()] = value == "true"
        elif re.fullmatch(r"[+-]?\d+", value):
            gear[name.strip()] = int(value)
        else:
            try:
                gear[name.strip()] = float(value)
            except ValueError:
                raise SystemExit(f"gear ssp: --gear {item!r}: not a number") from None
    try:
        return r.replace(**changes, gear=gear)
    except ValueError as e:
        raise SystemExit(f"gear ssp: {e}") from None


def _cmd_ssp(a) -> int:
    from ..coupling.couple import build_ssp
    from ..fmu import FMUError

    try:
        path = build_ssp(a.out, _runup_from_args(a))
    except (KeyError, ValueError, FileNotFoundError, FMUError) as e:
        raise SystemExit(f"gear ssp: {e.args[0] if e.args else e}") from None
    print(path)
    return 0


def _cmd_couple(a) -> int:
    from .. import atomic
    from ..coupling.couple import compare_with_fmpy, default_ssp, run
    from ..coupling.master import CouplingError
    from ..plot import runup as plots

    ssp = pathlib.Path(a.ssp) if a.ssp else default_ssp()
    out = pathlib.Path(a.out)
    overrides = {}
    for item in a.set or []:
        name, sep, value = item.partition("=")
        if not sep or "." not in name:
            raise SystemExit(f"gear couple: --set {item!r}: expected COMPONENT.NAME=VALUE")
        overrides[name.strip()] = value.strip()
    try:
        res = run(ssp, out, stop=a.stop, method=a.method, steps_per_period=a.steps_per_period,
                  step=a.step, start_inputs=a.start_inputs, check_repeat=a.check_repeat,
                  rewind=not a.no_rewind, progress=not a.quiet, parameters=overrides)
    except (ValueError, FileNotFoundError, CouplingError) as e:
        raise SystemExit(f"gear couple: {e}") from None
    summary = res["summary"]
    figures = plots.plot_all(res["history"], summary, out)
    if a.compare_fmpy:
        step = a.step if a.step is not None else None
        if step is None:
            raise SystemExit("gear couple: --compare-fmpy needs a fixed --step (fmpy.ssp steps "
                             "at a fixed size)")
        cmp = compare_with_fmpy(ssp, res["history"], step, summary["stop"])
        cmp.pop("result")
        summary["fmpy_ssp"] = cmp
        atomic.write_text(out / "summary.json", json.dumps(summary, indent=2) + "\n")
    pb = summary["power_balance"]
    print(f"gear couple: {summary['steps']} steps ({summary['rejected_steps']} rejected) in "
          f"{summary['cpu_seconds']:.1f} s; power balance: W_in = {pb['input_work']:.6g} J, "
          f"W_load = {pb['load_work']:.6g} J, dE = {pb['delta_energy']:.6g} J, E_d = "
          f"{pb['dissipated']:.6g} J, W_exc = {pb['excitation_work']:.6g} J, residual "
          f"{pb['residual']:.3e} J ({pb['residual_per_input_work']:.2e} of W_in, "
          f"{pb['residual_per_dissipated_and_excitation']:.2e} of E_d + |W_exc|)")
    print(f"gear couple: drivetrain balance: W_motor = {pb['motor_work']:.6g} J, shafts dE = "
          f"{pb['shaft_delta_energy']:.6g} J, E_d = {pb['shaft_dissipated']:.6g} J, W_b = "
          f"{pb['shaft_output_work']:.6g} J (residual {pb['shaft_residual']:.3e} J); "
          f"shaft-pinion interface work {pb['interface_work']:.6g} J "
          f"({pb['interface_work_per_motor_work']:.2e} of W_motor); drivetrain residual "
          f"{pb['drivetrain_residual']:.3e} J ({pb['drivetrain_residual_per_motor_work']:.2e} "
          "of W_motor)")
    if "fmpy_ssp" in summary:
        worst = max(v["max_rel_to_range"] for v in summary["fmpy_ssp"]["columns"].values())
        print(f"gear couple: fmpy.ssp vs harness: largest difference {worst:.3e} of a column's "
              f"range over {summary['fmpy_ssp']['rows']} rows")
    for f in figures:
        print(f)
    print(out / "history.csv")
    return 0


def register(sub):
    """Add the ``couple`` and ``ssp`` subcommands; returns the ``couple`` parser."""
    p = sub.add_parser(
        "couple", help="co-simulate the drivetrain run-up (motors + CombiningGear + load)",
        description="Co-simulate the drivetrain of an SSP file (default: target/ssp/Drivetrain"
                    ".ssp, a run-up through the mesh resonance) with the harness's master; "
                    "write DIR/history.csv, DIR/summary.json and the figures speeds.png, "
                    "mesh.png and runup.png.")
    p.add_argument("--ssp", metavar="FILE", help="the SSP (default: target/ssp/Drivetrain.ssp, "
                   "written by ./scripts/package)")
    p.add_argument("--stop", type=float, metavar="T", help="stop time [s] (default: the SSP's)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--method", choices=("gauss-seidel", "jacobi"), default="gauss-seidel")
    p.add_argument("--steps-per-period", type=int, default=16, metavar="N",
                   help="communication steps per current mesh period (default 16)")
    p.add_argument("--step", type=float, metavar="H", help="fixed communication step [s] "
                   "instead of a fraction of the mesh period")
    p.add_argument("--start-inputs", choices=("outputs", "zero"), default="outputs",
                   help="Jacobi: the first step's inputs (zero: as fmpy.ssp)")
    p.add_argument("--check-repeat", type=int, default=0, metavar="K",
                   help="repeat every K-th step from the saved FMU states and require "
                        "bit-identical outputs")
    p.add_argument("--no-rewind", action="store_true",
                   help="do not save the FMU states before each step (a failed step then ends "
                        "the run)")
    p.add_argument("--set", nargs="+", metavar="COMPONENT.NAME=VALUE",
                   help="override SSP parameters, e.g. gear.En=0.5 motor1.Kp=3")
    p.add_argument("--compare-fmpy", action="store_true",
                   help="also run fmpy.ssp.simulate_ssp with the same fixed --step and report "
                        "the difference")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_couple)

    q = sub.add_parser(
        "ssp", help="write the drivetrain SSP file (motors + CombiningGear + load)",
        description="Write the drivetrain run-up as an SSP 1.0 file with the FMUs of "
                    "target/fmu (./scripts/package builds them).")
    q.add_argument("--out", required=True, metavar="FILE")
    d = RunUp()
    q.add_argument("--omega-start", type=float, help=f"ω at the start (default {d.omega_start})")
    q.add_argument("--omega-end", type=float, help=f"ω after the ramp (default {d.omega_end})")
    q.add_argument("--t-ramp-start", type=float, help=f"ramp start [s] (default {d.t_ramp_start})")
    q.add_argument("--t-ramp-end", type=float, help=f"ramp end [s] (default {d.t_ramp_end})")
    q.add_argument("--stop", type=float, help=f"default stop time [s] (default {d.stop})")
    q.add_argument("--gear", nargs="+", metavar="NAME=VALUE",
                   help="further CombiningGear parameters, e.g. En=0.5")
    q.set_defaults(func=_cmd_ssp)
    return p
