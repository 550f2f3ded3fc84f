"""Bad inputs refused by ``gearsim.validate`` before anything runs (packaged CombiningGear FMU).

Table-driven: every case gives the call, and the one line it must raise,
``"subject: value: allowed"``: the option or variable, the value as the user gave it, and what is
allowed. Covered: settings (type, NaN, ±inf, negative, zero, huge, 32-bit overflow, Boolean
spelling, the kind of variable, unknown names), the FMU's own checks through a throwaway
instance (exclusive bounds, the energy_balance/lyapunov combination), plane axes and sweep
values (16.5 for an Integer, 0.5 for a Boolean, ranges, formats), options (tolerances, kmax,
record, counts, workers, blocks, coupling times), sizes, destinations, FMU files, the command
checks of ``gear plane`` and ``gear sweep``, and ``gear plane`` end to end (exit code 2, one line
on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import zipfile

import pytest

from gearfmu import fmu_path

from gearsim import validate as V
from gearsim.paths import REPO_ROOT

SCRIPTS = REPO_ROOT / "scripts"
from gearsim.settings import UsageError

GiB = 1024**3


@pytest.fixture(scope="module")
def md():
    path = fmu_path()
    if not path.is_file():
        pytest.fail(f"{path} not found: run ./scripts/package first", pytrace=False)
    return V.read_description(path)


def refused(call, line: str) -> UsageError:
    """``call()`` raises a UsageError whose text is exactly ``line`` (one line)."""
    with pytest.raises(UsageError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    assert text == line
    return info.value


def refused_like(call, start: str, *parts: str) -> UsageError:
    """``call()`` raises a UsageError whose one line starts with ``start`` and contains
    ``parts``."""
    with pytest.raises(UsageError) as info:
        call()
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(start), text
    for p in parts:
        assert p in text, text
    return info.value


# ------------------------------------------------------------------------------------------------
# The refusal itself
# ------------------------------------------------------------------------------------------------


def test_a_refusal_is_one_line_subject_value_allowed():
    e = UsageError("--eps1", "nan", "a finite number\nin (0, 1)")
    assert str(e) == "--eps1: nan: a finite number in (0, 1)"
    assert (e.subject, e.value) == ("--eps1", "nan")
    assert str(UsageError("--out", "", "a folder")) == '--out: "": a folder'
    assert str(UsageError("--x", float("inf"), "finite")) == "--x: inf: finite"
    assert str(UsageError("--set adaptive", True, "x")) == "--set adaptive: true: x"


def test_fail_prints_one_line_and_exits_with_2(capsys):
    with pytest.raises(SystemExit) as info:
        with V.usage_errors("gear plane"):
            raise UsageError("--kmax", "0", "a whole number ≥ 1")
    assert info.value.code == V.EXIT_USAGE == 2
    err = capsys.readouterr().err
    assert err == "gear plane: --kmax: 0: a whole number ≥ 1\n"


def test_importing_validate_loads_nothing_heavy():
    code = ("import sys, gearsim.validate; "
            "print(sorted(m for m in ('numpy', 'fmpy', 'dask', 'xarray', 'matplotlib', "
            "'distributed') if m in sys.modules))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


# ------------------------------------------------------------------------------------------------
# Settings against the model description
# ------------------------------------------------------------------------------------------------

REAL = "a finite Real"
SETTINGS = [
    # (settings, the one line)
    ({"m1": "abc"}, f"--set m1: abc: {REAL}"),
    ({"m1": ""}, f'--set m1: "": {REAL}'),
    ({"En": "nan"}, f"--set En: nan: {REAL} ≥ 0"),
    ({"En": "inf"}, f"--set En: inf: {REAL} ≥ 0"),
    ({"En": "-inf"}, f"--set En: -inf: {REAL} ≥ 0"),
    ({"En": "-1"}, f"--set En: -1: {REAL} ≥ 0"),
    ({"En": float("nan")}, f"--set En: nan: {REAL} ≥ 0"),
    ({"En": True}, f"--set En: true: {REAL} ≥ 0"),
    ({"xi": "-0.01"}, f"--set xi: -0.01: {REAL} ≥ 0"),
    ({"omega": "1e300"}, f"--set omega: 1e300: {REAL} ≤ 1000"),
    ({"tolerance": "0"}, f"--set tolerance: 0: {REAL} in [1e-14, 0.01]"),
    ({"tolerance": "1"}, f"--set tolerance: 1: {REAL} in [1e-14, 0.01]"),
    ({"psi1": "1e7"}, f"--set psi1: 1e7: {REAL} in [-1000000, 1000000]"),
    ({"z1": str(2**31)},
     "--set z1: 2147483648: an Integer in [1, 100000] (an FMI Integer has 32 bits)"),
    ({"z1": str(-(2**31) - 1)},
     "--set z1: -2147483649: an Integer in [1, 100000] (an FMI Integer has 32 bits)"),
    ({"z1": 2**40}, "--set z1: 1099511627776: an Integer in [1, 100000] (an FMI Integer has "
                    "32 bits)"),
    ({"z1": "16.5"}, "--set z1: 16.5: an Integer in [1, 100000] (a whole number)"),
    ({"z1": 16.5}, "--set z1: 16.5: an Integer in [1, 100000] (a whole number)"),
    ({"z1": "nan"}, "--set z1: nan: an Integer in [1, 100000] (a whole number)"),
    ({"z1": "inf"}, "--set z1: inf: an Integer in [1, 100000] (a whole number)"),
    ({"z1": "abc"}, "--set z1: abc: an Integer in [1, 100000] (a whole number)"),
    ({"z1": "true"}, "--set z1: true: an Integer in [1, 100000] (a whole number)"),
    ({"z1": "0"}, "--set z1: 0: an Integer in [1, 100000]"),
    ({"z1": "-5"}, "--set z1: -5: an Integer in [1, 100000]"),
    ({"z1": "100001"}, "--set z1: 100001: an Integer in [1, 100000]"),
    ({"lyapunov": "4"}, "--set lyapunov: 4: an Integer in [0, 3]"),
    ({"steps_per_period": "2"}, "--set steps_per_period: 2: an Integer in [4, 1000000]"),
    ({"adaptive": "maybe"}, "--set adaptive: maybe: a Boolean (true/false, 1/0, yes/no, on/off)"),
    ({"adaptive": "2"}, "--set adaptive: 2: a Boolean (true/false, 1/0, yes/no, on/off)"),
    ({"adaptive": 0.5}, "--set adaptive: 0.5: a Boolean (true/false, 1/0, yes/no, on/off)"),
    ({"adaptive": ""}, '--set adaptive: "": a Boolean (true/false, 1/0, yes/no, on/off)'),
    ({"mesh_period": "1e-3"},
     "--set mesh_period: 1e-3: mesh_period cannot be set: it is a calculated parameter "
     "(computed by the FMU); settable are parameters, inputs and start values"),
    ({"omega_n": "1"},
     "--set omega_n: 1: omega_n cannot be set: it is a calculated parameter (computed by the "
     "FMU); settable are parameters, inputs and start values"),
    ({"F13": "0"},
     "--set F13: 0: F13 cannot be set: it is an output computed by the FMU (no start value); "
     "settable are parameters, inputs and start values"),
    ({"contact13": "1"},
     "--set contact13: 1: contact13 cannot be set: it is an output computed by the FMU (no "
     "start value); settable are parameters, inputs and start values"),
    ({"Enn": "1"}, "--set: Enn: a variable of CombiningGear (did you mean En?)"),
    ({"nonsense": "1"}, "--set: nonsense: a variable of CombiningGear"),
]


@pytest.mark.parametrize("settings, line", SETTINGS, ids=[str(s) for s, _ in SETTINGS])
def test_bad_settings_are_refused(md, settings, line):
    refused(lambda: V.check_settings(md, settings), line)


def test_the_notebook_api_names_the_variable_alone(md):
    refused(lambda: V.check_settings(md, {"En": "nan"}, option=""), f"En: nan: {REAL} ≥ 0")


def test_good_settings_are_typed(md):
    got = V.check_settings(md, {"En": "0.28", "z1": "23", "z3": "67.0", "lyapunov": 2,
                                "adaptive": "TRUE", "locate_contacts": "off",
                                "energy_balance": 0, "record_poincare": "yes",
                                "delta13": "0.1", "TL": "-100"})
    assert got == {"En": 0.28, "z1": 23, "z3": 67, "lyapunov": 2, "adaptive": True,
                   "locate_contacts": False, "energy_balance": False, "record_poincare": True,
                   "delta13": 0.1, "TL": -100.0}
    assert type(got["z1"]) is int and type(got["adaptive"]) is bool


def test_every_boolean_spelling_of_the_harness_is_accepted(md):
    from gearsim.settings import parse_value

    var = V.variables(md)["adaptive"]
    for word in (*V.TRUE_WORDS, *V.FALSE_WORDS):
        for text in (word, word.upper(), f" {word} "):
            assert V.check_value(md, var, text, "--set adaptive") is parse_value(text, "Boolean")


# ------------------------------------------------------------------------------------------------
# The FMU's own checks
# ------------------------------------------------------------------------------------------------

INSTANCE = [
    # (settings as typed, the one line), the harness's lyapunov = 2 and recorder on first
    ({"m1": "-1"}, "--set m1: -1: allowed (0, inf) (the FMU's own check)"),
    ({"m1": "0"}, "--set m1: 0: allowed (0, inf) (the FMU's own check)"),
    ({"bc": "0"}, "--set bc: 0: allowed (0, inf) (the FMU's own check)"),
    ({"omega": "0"}, "--set omega: 0: allowed (0, 1000] (the FMU's own check)"),
    ({"omega": "-1"}, "--set omega: -1: allowed (0, 1000] (the FMU's own check)"),
]


@pytest.mark.parametrize("settings, line", INSTANCE, ids=[str(s) for s, _ in INSTANCE])
def test_the_fmu_refuses_what_the_description_cannot_say(md, settings, line):
    typed = V.check_settings(md, settings)  # the description accepts it
    refused(lambda: V.check_instance(fmu_path(), [typed], md=md, given=settings), line)


def test_the_fmu_refuses_a_combination_with_its_own_message(md):
    raw = {"energy_balance": "true"}
    point = {"lyapunov": 2, **V.check_settings(md, raw)}
    refused_like(lambda: V.check_instance(fmu_path(), [point], md=md, given=raw,
                                          subjects={"lyapunov": "--lyapunov"}),
                 "--set energy_balance: true: refused by the FMU: ",
                 "energy_balance = true and lyapunov = 2 cannot be combined")
    V.check_instance(fmu_path(), [{"lyapunov": 0, "energy_balance": True}], md=md)


def test_good_settings_pass_the_instance_check_repeatedly(md):
    points = [V.check_settings(md, {"En": "0.6", "omega": "0.96", "delta13": "0.1"})] * 20
    V.check_instance(fmu_path(), points, md=md)


# ------------------------------------------------------------------------------------------------
# Axes and swept values
# ------------------------------------------------------------------------------------------------

FMT = "NAME:START:STOP:N"
AXES = [
    ("z1:20:30:10", "--x z1: z1:20:30:10: an Integer axis needs whole cell centres START + "
                    "(i+½)(STOP−START)/N (these start at 20.5, step 1); e.g. z1:19.5:29.5:10 "
                    "gives 20, 21, …, 29"),
    ("steps_per_period:16:17:1",
     "--x steps_per_period: steps_per_period:16:17:1: an Integer axis needs whole cell centres "
     "START + (i+½)(STOP−START)/N (these start at 16.5, step 1); e.g. "
     "steps_per_period:15.5:16.5:1 gives 16"),
    ("z1:10:40:20", "--x z1: z1:10:40:20: an Integer axis needs whole cell centres START + "
                    "(i+½)(STOP−START)/N (these start at 10.75, step 1.5); e.g. "
                    "z1:10:50:20 gives 11, 13, …, 49"),
    ("z1:20:30:100000",
     "--x z1: z1:20:30:100000: an Integer axis needs whole cell centres START + "
     "(i+½)(STOP−START)/N (these start at 20.0001, step 0.0001); e.g. z1:19.5:30.5:11 gives "
     "20, 21, …, 30"),
    ("z1:30:20:4", "--x z1: z1:30:20:4: an Integer axis needs whole cell centres START + "
                   "(i+½)(STOP−START)/N (these start at 28.75, step -2.5); e.g. z1:30:22:4 "
                   "gives 29, 27, …, 23"),
    ("adaptive:0:1:1", "--x adaptive: adaptive:0:1:1: a Boolean axis needs cell centres 0 and 1 "
                       "(false, true): adaptive:-0.5:1.5:2, or one cell adaptive:-0.5:0.5:1 / "
                       "adaptive:0.5:1.5:1"),
    ("adaptive:0:1:3", "--x adaptive: adaptive:0:1:3: a Boolean axis needs cell centres 0 and 1 "
                       "(false, true): adaptive:-0.5:1.5:2, or one cell adaptive:-0.5:0.5:1 / "
                       "adaptive:0.5:1.5:1"),
    ("z1:2147483647.5:2147483649.5:2",
     "--x z1: z1:2147483647.5:2147483649.5:2: cell centres from 2147483648 to 2147483649; z1 "
     "must be an Integer in [1, 100000] (an FMI Integer has 32 bits)"),
    ("beta:-1:1:10", "--x beta: beta:-1:1:10: cell centres from -0.9 to 0.9; beta must be a "
                     "finite Real ≥ 0"),
    ("omega:900:1100:4", "--x omega: omega:900:1100:4: cell centres from 925 to 1075; omega must "
                         "be a finite Real ≤ 1000"),
    ("En:0:1", f"--x: En:0:1: {FMT}, e.g. En:0.2:1.6:50"),
    (":0:1:3", f"--x: :0:1:3: {FMT}, e.g. En:0.2:1.6:50"),
    ("", f'--x: "": {FMT}, e.g. En:0.2:1.6:50'),
    ("En:a:1:3", f"--x: En:a:1:3: {FMT} with START and STOP numbers"),
    ("En:nan:1:3", f"--x: En:nan:1:3: {FMT} with START and STOP finite"),
    ("En:0:inf:3", f"--x: En:0:inf:3: {FMT} with START and STOP finite"),
    ("En:0:-inf:3", f"--x: En:0:-inf:3: {FMT} with START and STOP finite"),
    ("En:1:1:3", f"--x: En:1:1:3: {FMT} with START ≠ STOP"),
    ("En:0:1:0", f"--x: En:0:1:0: {FMT} with N a whole number ≥ 1"),
    ("En:0:1:-3", f"--x: En:0:1:-3: {FMT} with N a whole number ≥ 1"),
    ("En:0:1:2.5", f"--x: En:0:1:2.5: {FMT} with N a whole number ≥ 1"),
    ("En:0:1:nan", f"--x: En:0:1:nan: {FMT} with N a whole number ≥ 1"),
    ("mesh_period:0:1:3", "--x mesh_period: mesh_period:0:1:3: mesh_period cannot vary over an "
                          "axis: it is a calculated parameter (computed by the FMU); settable "
                          "are parameters, inputs and start values"),
    ("F13:0:1:3", "--x F13: F13:0:1:3: F13 cannot vary over an axis: it is an output computed "
                  "by the FMU (no start value); settable are parameters, inputs and start "
                  "values"),
    ("Enn:0:1:3", "--x: Enn: a variable of CombiningGear (did you mean En?)"),
]


@pytest.mark.parametrize("text, line", AXES, ids=[t or "empty" for t, _ in AXES])
def test_bad_axes_are_refused(md, text, line):
    refused(lambda: V.check_axis(md, text, "--x"), line)


def test_the_suggested_integer_axes_work(md):
    for text in ("z1:19.5:29.5:10", "steps_per_period:15.5:16.5:1", "z1:10:50:20",
                 "z1:19.5:30.5:11", "z1:30:22:4"):
        a = V.check_axis(md, text)
        assert all(float(a.centre(i)).is_integer() for i in range(a.n)), text
    a = V.check_axis(md, "adaptive:-0.5:1.5:2")
    assert (a.type, a.centre(0), a.centre(1)) == ("Boolean", 0.0, 1.0)
    a = V.check_axis(md, ("En", 0.3, 1.6, 6), "--x")
    assert (a.name, a.start, a.stop, a.n, a.type) == ("En", 0.3, 1.6, 6, "Real")
    assert tuple(a) == ("En", 0.3, 1.6, 6)


SWEEPS = [
    # (param, start, stop, num, the one line)
    ("z1", "20", "30", "4", "--param z1: 20..30 in 4 values: an Integer sweep needs whole values "
                            "((STOP−START)/(NUM−1) whole); e.g. --num 11 (every whole value)"),
    ("z1", "16.5", "20", "2", "--param z1: 16.5..20 in 2 values: an Integer sweep needs whole "
                              "values ((STOP−START)/(NUM−1) whole); e.g. whole --start and --stop"),
    ("adaptive", "0", "1", "3", "--param adaptive: 0..1 in 3 values: a Boolean sweep needs "
                                "values 0 and 1: --start 0 --stop 1 --num 2"),
    ("adaptive", "0.5", "0.5", "1", "--param adaptive: 0.5..0.5 in 1 values: a Boolean sweep "
                                    "needs values 0 and 1: --start 0 --stop 1 --num 2"),
    ("En", "nan", "1", "3", "--start: nan: a finite number"),
    ("En", "0", "inf", "3", "--stop: inf: a finite number"),
    ("En", "0", "-inf", "3", "--stop: -inf: a finite number"),
    ("En", "abc", "1", "3", "--start: abc: a finite number"),
    ("En", "0", "1", "0", "--num: 0: a whole number ≥ 1"),
    ("En", "0", "1", "-1", "--num: -1: a whole number ≥ 1"),
    ("En", "0", "1", "2.5", "--num: 2.5: a whole number ≥ 1"),
    ("En", "-1", "1", "3", "--start: -1: En must be a finite Real ≥ 0"),
    ("omega", "0.5", "2000", "3", "--stop: 2000: omega must be a finite Real ≤ 1000"),
    ("z1", str(2**31), str(2**31 + 2), "3",
     "--start: 2147483648: z1 must be an Integer in [1, 100000] (an FMI Integer has 32 bits)"),
    ("mesh_period", "0", "1", "3", "--param: mesh_period: mesh_period cannot be swept: it is a "
                                   "calculated parameter (computed by the FMU); settable are "
                                   "parameters, inputs and start values"),
    ("omgea", "1", "2", "2", "--param: omgea: a variable of CombiningGear (did you mean omega?)"),
]


@pytest.mark.parametrize("param, start, stop, num, line", SWEEPS,
                         ids=[f"{p}:{a}:{b}:{n}" for p, a, b, n, _ in SWEEPS])
def test_bad_sweep_values_are_refused(md, param, start, stop, num, line):
    refused(lambda: V.check_sweep_values(md, param, start, stop, num), line)


def test_good_sweep_values_are_typed(md):
    assert V.check_sweep_values(md, "z1", 20, 30, 11) == list(range(20, 31))
    assert V.check_sweep_values(md, "adaptive", 0, 1, 2) == [False, True]
    assert V.check_sweep_values(md, "En", "0.2", "1.0", "5") == pytest.approx(
        [0.2, 0.4, 0.6, 0.8, 1.0])


# ------------------------------------------------------------------------------------------------
# Options
# ------------------------------------------------------------------------------------------------

EPS1 = "a finite number in (0, 1)"
OPTIONS = [
    # (call, the one line)
    (lambda: V.check_tolerances("nan", 1e-4), f"--eps1: nan: {EPS1}"),
    (lambda: V.check_tolerances(float("inf"), 1e-4), f"--eps1: inf: {EPS1}"),
    (lambda: V.check_tolerances(-1e-2, 1e-4), f"--eps1: -0.01: {EPS1}"),
    (lambda: V.check_tolerances(0, 1e-4), f"--eps1: 0: {EPS1}"),
    (lambda: V.check_tolerances(1, 1e-4), f"--eps1: 1: {EPS1}"),
    (lambda: V.check_tolerances("abc", 1e-4), f"--eps1: abc: {EPS1}"),
    (lambda: V.check_tolerances(1e-2, float("nan")), "--eps2: nan: a finite number in (0, "
                                                     "--eps1 = 0.01]"),
    (lambda: V.check_tolerances(1e-2, -1e-4), "--eps2: -0.0001: a finite number in (0, "
                                              "--eps1 = 0.01]"),
    (lambda: V.check_tolerances(1e-2, 0.0), "--eps2: 0: a finite number in (0, --eps1 = "
                                            "0.01]"),
    (lambda: V.check_tolerances(1e-2, 0.1), "--eps2: 0.1: a finite number in (0, --eps1 = "
                                            "0.01]"),
    (lambda: V.check_kmax(0), "--kmax: 0: a whole number in [1, 2147483647]"),
    (lambda: V.check_kmax(-1), "--kmax: -1: a whole number in [1, 2147483647]"),
    (lambda: V.check_kmax(2.5), "--kmax: 2.5: a whole number in [1, 2147483647]"),
    (lambda: V.check_kmax(float("nan")), "--kmax: nan: a whole number in [1, 2147483647]"),
    (lambda: V.check_kmax(2**31), "--kmax: 2147483648: a whole number in [1, 2147483647]"),
    (lambda: V.check_record(1), "--record: 1: a whole number in [8, 2147483647] (the "
                                "classification needs at least 8 samples)"),
    (lambda: V.check_record(7), "--record: 7: a whole number in [8, 2147483647] (the "
                                "classification needs at least 8 samples)"),
    (lambda: V.check_record(0), "--record: 0: a whole number in [8, 2147483647] (the "
                                "classification needs at least 8 samples)"),
    (lambda: V.check_record(-5), "--record: -5: a whole number in [8, 2147483647] (the "
                                 "classification needs at least 8 samples)"),
    (lambda: V.check_count("--transient", -1, low=0), "--transient: -1: a whole number ≥ 0"),
    (lambda: V.check_count("--num", "1e400"), "--num: 1e400: a whole number ≥ 1"),
    (lambda: V.check_workers(-1, cores=2), "--workers: -1: a whole number in [0, 8] (0 runs "
                                           "serially; at most 4 per core of this machine)"),
    (lambda: V.check_workers(2.5, cores=2), "--workers: 2.5: a whole number in [0, 8] (0 runs "
                                            "serially; at most 4 per core of this machine)"),
    (lambda: V.check_workers(1000, cores=2), "--workers: 1000: a whole number in [0, 8] (0 "
                                             "runs serially; at most 4 per core of this "
                                             "machine)"),
    (lambda: V.check_workers("abc", cores=2), "--workers: abc: a whole number in [0, 8] (0 runs "
                                              "serially; at most 4 per core of this machine)"),
    (lambda: V.check_workers(2, scheduler="tcp://h:8786", cores=2),
     "--workers: 2: not with --scheduler tcp://h:8786 (its workers are its own; leave "
     "--workers out)"),
    (lambda: V.check_block("0x4"), "--block: 0x4: ROWSxCOLS with whole numbers ≥ 1, e.g. 1x32 "
                                   "or 4x4"),
    (lambda: V.check_block("-1x2"), "--block: -1x2: ROWSxCOLS with whole numbers ≥ 1, e.g. "
                                    "1x32 or 4x4"),
    (lambda: V.check_block("4"), "--block: 4: ROWSxCOLS with whole numbers ≥ 1, e.g. 1x32 or "
                                 "4x4"),
    (lambda: V.check_block("1x2x3"), "--block: 1x2x3: ROWSxCOLS with whole numbers ≥ 1, e.g. "
                                     "1x32 or 4x4"),
    (lambda: V.check_block("axb"), "--block: axb: ROWSxCOLS with whole numbers ≥ 1, e.g. 1x32 "
                                   "or 4x4"),
    (lambda: V.check_couple_times(0), "--stop: 0: a finite number > 0"),
    (lambda: V.check_couple_times(-1), "--stop: -1: a finite number > 0"),
    (lambda: V.check_couple_times(float("nan")), "--stop: nan: a finite number > 0"),
    (lambda: V.check_couple_times(float("inf")), "--stop: inf: a finite number > 0"),
    (lambda: V.check_couple_times(1.0, 0), "--step: 0: a finite number > 0"),
    (lambda: V.check_couple_times(1.0, -1e-5), "--step: -1e-05: a finite number > 0"),
    (lambda: V.check_couple_times(1.0, float("nan")), "--step: nan: a finite number > 0"),
    (lambda: V.check_couple_times(0.01, 2.0), "--step: 2: a step > 0 and ≤ --stop = 0.01 s"),
    (lambda: V.check_couple_times(1.0, None, 0), "--steps-per-period: 0: a whole number in [1, "
                                                 "2147483647]"),
    (lambda: V.check_couple_times(1.0, None, -3), "--steps-per-period: -3: a whole number in "
                                                  "[1, 2147483647]"),
    (lambda: V.check_couple_times(1.0, None, 2.5), "--steps-per-period: 2.5: a whole number in "
                                                   "[1, 2147483647]"),
    (lambda: V.check_couple_times(1.0, check_repeat=-1), "--check-repeat: -1: a whole number in "
                                                         "[0, 2147483647] (0: never)"),
]


@pytest.mark.parametrize("call, line", OPTIONS, ids=[line.split(":")[0] + f"-{i}"
                                                     for i, (_, line) in enumerate(OPTIONS)])
def test_bad_options_are_refused(call, line):
    refused(call, line)


def test_good_options_pass():
    assert V.check_tolerances("1e-2", "1e-4") == (1e-2, 1e-4)
    assert V.check_tolerances(1e-2, 1e-2) == (1e-2, 1e-2)
    assert V.check_kmax("64") == 64 and V.check_record(8) == 8
    assert V.check_workers(None) is None and V.check_workers(0, scheduler="tcp://h:1") == 0
    assert V.check_workers(8, cores=2) == 8
    assert V.check_block("4x4") == (4, 4) and V.check_block(None) is None
    assert V.check_couple_times(0.02, 1e-5, 16) == (0.02, 1e-5, 16)


def test_the_record_minimum_is_the_classification_minimum():
    import numpy as np

    from gearsim.compute.classify import classify

    cycle = np.tile([[0.1], [0.3]], (8, 1))
    assert classify(cycle[: V.MIN_RECORD - 1], 0.0).cls == "unconverged"
    assert "need" in classify(cycle[: V.MIN_RECORD - 1], 0.0).detail
    assert classify(cycle[: V.MIN_RECORD], -0.1).cls == "P"


# ------------------------------------------------------------------------------------------------
# Sizes
# ------------------------------------------------------------------------------------------------

SMALL = V.Limits(memory=4 * GiB, disk=4 * GiB, ram=16 * GiB, free=100 * GiB)
BIG = V.Limits(memory=4 * GiB, disk=4 * GiB, ram=1024 * GiB, free=100_000 * GiB)


def test_a_huge_plane_is_refused_even_with_allow_large():
    est = V.estimate_plane(100_000, 100_000, record=1000, keep_samples=16)
    refused(lambda: V.check_size(est, SMALL, allow_large=True),
            "--x, --y, --record, --keep-samples: 100000 × 100000 cells, 1000 recorded periods, "
            "16 kept: needs about 27.9 TiB of memory; this machine has 16 GiB (make the run "
            "smaller)")


def test_a_large_plane_needs_allow_large():
    est = V.estimate_plane(2000, 2000, record=1000, keep_samples=16)
    refused(lambda: V.check_size(est, BIG),
            "--x, --y, --record, --keep-samples: 2000 × 2000 cells, 1000 recorded periods, 16 "
            "kept: needs about 11.4 GiB of memory, more than the 4 GiB allowed without "
            "--allow-large (give --allow-large to run it anyway, or make the run smaller)")
    assert V.check_size(est, BIG, allow_large=True) is est


def test_a_huge_record_is_refused_per_worker():
    est = V.estimate_plane(4, 4, record=10**9, keep_samples=16, workers=2)
    refused_like(lambda: V.check_size(est, SMALL, allow_large=True),
                 "--x, --y, --record, --keep-samples: 4 × 4 cells, 1000000000 recorded periods",
                 "of memory; this machine has 16 GiB")


def test_a_sweep_of_ten_million_values_is_refused():
    est = V.estimate_sweep(10**7, record=200)
    refused(lambda: V.check_size(est, SMALL),
            "--num, --record: 10000000 values × 200 recorded periods: needs about 59.6 GiB of "
            "memory; this machine has 16 GiB (make the run smaller)")


def test_a_sweep_that_fills_the_disk_is_refused():
    est = V.estimate_sweep(200_000, record=1000, legs=2)
    limits = V.Limits(memory=64 * GiB, disk=4 * GiB, ram=1024 * GiB, free=20 * GiB)
    refused(lambda: V.check_size(est, limits, allow_large=True),
            "--num, --record: 400000 values × 1000 recorded periods: needs about 30 GiB of "
            "disk; free space where the results go: 20 GiB (make the run smaller)")


def test_couple_runs_far_below_the_mesh_period_or_very_long_are_refused():
    refused(lambda: V.check_size(V.estimate_couple(1e6, step=1e-7), SMALL),
            "--step, --stop: 10000000000000 steps of 1e-07 s to 1e+06 s: needs about 9.09 PiB "
            "of memory; this machine has 16 GiB (make the run smaller)")
    refused_like(lambda: V.check_size(V.estimate_couple(1000, mesh_frequency=2e4), BIG),
                 "--steps-per-period, --stop: about 50929582 steps (16 per mesh period) to "
                 "1000 s: needs about 48.6 GiB of memory, more than the 4 GiB allowed without "
                 "--allow-large")
    small = V.estimate_couple(0.02, mesh_frequency=2e4)
    assert V.check_size(small, SMALL) is small


def test_the_default_limits_know_this_machine(tmp_path):
    here = V.Limits.here(tmp_path / "not" / "yet")
    assert here.ram and here.ram > 0 and here.free and here.free > 0
    V.check_size(V.estimate_plane(24, 24, record=1000, keep_samples=16), here)


# ------------------------------------------------------------------------------------------------
# Destinations
# ------------------------------------------------------------------------------------------------


@pytest.fixture
def place(tmp_path):
    """A fake repository, home folder and working directory under tmp_path."""
    repo, home, cwd = tmp_path / "repo", tmp_path / "home", tmp_path / "work"
    for p in (repo, home, cwd):
        p.mkdir()
    (repo / "README.md").write_text("x")
    return {"repo_root": repo, "home": home, "cwd": cwd}


def test_bad_destinations_are_refused(place, tmp_path):
    cwd = place["cwd"]
    d = lambda out, command="sweep": V.check_destination(out, command, **place)  # noqa: E731
    sweep_eg = "(e.g. out/sweep)"
    refused(lambda: d(""), '--out: "": a folder path for the results (not empty), e.g. '
                           'out/sweep')
    refused(lambda: d("  "), '--out: "  ": a folder path for the results (not empty), e.g. '
                             'out/sweep')
    refused(lambda: d(None), '--out: "": a folder path for the results (not empty), e.g. '
                             'out/sweep')
    refused(lambda: d("."), f"--out: .: a folder of its own, not the current directory "
                            f"{sweep_eg}")
    refused(lambda: d(str(cwd)), f"--out: {cwd}: a folder of its own, not the current "
                                 f"directory {sweep_eg}")
    refused(lambda: d("/"), f"--out: /: a folder of its own, not the file-system root "
                            f"{sweep_eg}")
    refused(lambda: d(str(place["repo_root"])),
            f"--out: {place['repo_root']}: a folder of its own, not the repository root "
            f"{sweep_eg}")
    refused(lambda: d(str(tmp_path)),
            f"--out: {tmp_path}: a folder of its own, not a folder that holds the repository "
            f"{sweep_eg}")
    refused(lambda: d(str(place["home"])),
            f"--out: {place['home']}: a folder of its own, not the home folder {sweep_eg}")
    refused(lambda: d(".."), f"--out: ..: a folder of its own, not a folder that holds the "
                             f"repository {sweep_eg}")
    (cwd / "result.txt").write_text("mine")
    refused(lambda: d("result.txt"), f"--out: result.txt: a folder; this is an existing file "
                                     f"{sweep_eg}")
    mine = cwd / "mine"
    mine.mkdir()
    for name in ("notes.txt", "data.csv", "sweep.csv", "z.bin", "zz.bin"):
        (mine / name).write_text("mine")
    refused(lambda: d("mine"), "--out: mine: a new or empty folder or a previous sweep result; "
                               "this one holds other files (data.csv, notes.txt, z.bin, …)")
    # a finished sweep is not a plane's folder
    sweep = cwd / "sweep"
    sweep.mkdir()
    for name in ("sweep.csv", "summary.csv", "detail.csv", "sweep.png"):
        (sweep / name).write_text("x")
    (sweep / "meta.json").write_text(json.dumps({"command": "sweep"}))
    before = {p.name: p.read_bytes() for p in sweep.iterdir()}
    refused(lambda: d("sweep", "plane"),
            "--out: sweep: a new or empty folder or a previous plane result; this one holds "
            "other files (detail.csv, meta.json, summary.csv, …)")
    assert {p.name: p.read_bytes() for p in sweep.iterdir()} == before  # nothing touched
    # the real repository and its parents
    real = lambda out: V.check_destination(out, "sweep", cwd=cwd, home=place["home"])  # noqa: E731
    refused(lambda: real(str(REPO_ROOT)), f"--out: {REPO_ROOT}: a folder of its own, not the "
                                          f"repository root {sweep_eg}")
    refused_like(lambda: real(str(REPO_ROOT / "scripts")), "--out: ",
                 "a new or empty folder or a previous sweep result; this one holds other files")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root writes into read-only folders")
def test_a_read_only_destination_is_refused(place):
    ro = place["cwd"] / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        refused(lambda: V.check_destination(str(ro / "out"), "sweep", **place),
                f"--out: {ro / 'out'}: a writable location ({ro} is not writable)")
    finally:
        ro.chmod(0o700)


def test_good_destinations_pass(place):
    cwd = place["cwd"]
    d = lambda out, command="sweep": V.check_destination(out, command, **place)  # noqa: E731
    assert d("new/deeper") == cwd / "new" / "deeper"
    (cwd / "empty").mkdir()
    assert d("empty") == cwd / "empty"
    done = cwd / "done"  # a previous sweep, with a note of the user beside it
    done.mkdir()
    (done / "meta.json").write_text(json.dumps({"command": "sweep", "status": "complete"}))
    (done / "notes.txt").write_text("mine")
    assert d("done") == done
    killed = cwd / "killed"  # an interrupted sweep: meta.json, .part rows and a temporary
    killed.mkdir()
    for name in ("meta.json", "sweep.csv.part", ".summary.csv.part.12345.tmp"):
        (killed / name).write_text("{}")
    assert d("killed") == killed
    plane = cwd / "plane"
    (plane / "blocks").mkdir(parents=True)
    (plane / "blocks" / "plane.json").write_text("{}")
    assert d("plane", "plane") == plane
    couple = cwd / "couple"
    couple.mkdir()
    (couple / "history.csv.part").write_text("")
    assert d("couple", "couple") == couple


def test_bad_file_destinations_are_refused(place):
    cwd = place["cwd"]
    f = lambda out: V.check_file_destination(out, cwd=cwd)  # noqa: E731
    refused(lambda: f(""), '--out: "": a file path (not empty), e.g. out/Drivetrain.ssp')
    (cwd / "dir").mkdir()
    refused(lambda: f("dir"), "--out: dir: a file path; this is an existing folder (e.g. "
                              "dir/Drivetrain.ssp)")
    refused(lambda: f("x.txt"), "--out: x.txt: a file name ending in .ssp")
    (cwd / "file").write_text("x")
    refused(lambda: f("file/x.ssp"), f"--out: file/x.ssp: a path whose folders are folders "
                                     f"({cwd / 'file'} is a file)")
    assert f("new/x.ssp") == cwd / "new" / "x.ssp"


# ------------------------------------------------------------------------------------------------
# FMU files
# ------------------------------------------------------------------------------------------------


def _copy_fmu(src: pathlib.Path, dst: pathlib.Path, *, drop=(), replace=None) -> pathlib.Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if any(item.filename.startswith(d) for d in drop):
                continue
            data = zin.read(item.filename)
            if replace and item.filename in replace:
                data = replace[item.filename](data)
            zout.writestr(item, data)
    return dst


def test_bad_fmu_files_are_refused(tmp_path):
    src = fmu_path()
    r = lambda p: V.read_description(p)  # noqa: E731
    missing = tmp_path / "missing.fmu"
    refused(lambda: r(missing), f"FMU: {missing}: an existing .fmu file (no such file)")
    refused(lambda: r(tmp_path), f"FMU: {tmp_path}: an .fmu file, not a folder")
    text = tmp_path / "text.fmu"
    text.write_text("not an FMU")
    refused(lambda: r(text), f"FMU: {text}: an FMI 2.0 FMU (this file is not a zip archive)")
    empty = tmp_path / "empty.fmu"
    with zipfile.ZipFile(empty, "w") as z:
        z.writestr("readme.txt", "x")
    refused(lambda: r(empty), f"FMU: {empty}: an FMI 2.0 FMU (this archive has no "
                              "modelDescription.xml)")
    broken = _copy_fmu(src, tmp_path / "broken.fmu",
                       replace={"modelDescription.xml": lambda b: b[: len(b) // 2]})
    refused_like(lambda: r(broken), f"FMU: {broken}: an FMU with a valid modelDescription.xml (")
    nobin = _copy_fmu(src, tmp_path / "nobin.fmu", drop=("binaries/",))
    refused_like(lambda: r(nobin), f"FMU: {nobin}: an FMU with a binary for ", "(no binaries/")


# ------------------------------------------------------------------------------------------------
# The command checks (plane, sweep) and gear plane end to end
# ------------------------------------------------------------------------------------------------


def _plane_args(out, *extra) -> argparse.Namespace:
    from gearsim.cli import build_parser

    argv = ["plane", str(fmu_path()), "--x", "En:0.3:1.6:6", "--y", "b:0:0.12:4",
            "--record", "64", "--set", "steps_per_period=64", "--out", str(out), *extra]
    return build_parser().parse_args(argv)


PLANE = [
    (["--x", "z1:20:30:10"], "--x z1: z1:20:30:10: an Integer axis needs whole cell centres"),
    (["--y", "adaptive:0:1:1"], "--y adaptive: adaptive:0:1:1: a Boolean axis needs cell centres "
                                "0 and 1"),
    (["--y", "En:0:1:3"], "--y: En:0:1:3: an axis over another variable than --x (En)"),
    (["--x", "omega:-0.5:1:6"], "--x omega: omega:-0.5:1:6: cell centre omega = -0.375: "
                                "allowed (0, 1000] (the FMU's own check)"),
    (["--set", "m1=-1"], "--set m1: -1: allowed (0, inf) (the FMU's own check)"),
    (["--set", "En=nan"], "--set En: nan: a finite Real ≥ 0"),
    (["--set", "z1=4294967319"], "--set z1: 4294967319: an Integer in [1, 100000] (an FMI "
                                 "Integer has 32 bits)"),
    (["--set", "energy_balance=true"], "--set energy_balance: true: refused by the FMU: "),
    (["--init", "continuation", "--x", "z1:19.5:29.5:10"],
     "--x z1: z1:19.5:29.5:10: with --init continuation, a tunable parameter or an input"),
    (["--record", "1"], "--record: 1: a whole number in [8, 2147483647]"),
    (["--transient", "-1"], "--transient: -1: a whole number in [0, 2147483647]"),
    (["--keep-samples", "0"], "--keep-samples: 0: a whole number in [1, 64] (at most --record)"),
    (["--keep-samples", "100"], "--keep-samples: 100: a whole number in [1, 64]"),
    (["--kmax", "0"], "--kmax: 0: a whole number in [1, 2147483647]"),
    (["--eps1", "nan"], "--eps1: nan: a finite number in (0, 1)"),
    (["--eps2", "-1"], "--eps2: -1: a finite number in (0, --eps1 = 0.01]"),
    (["--workers", "-1"], "--workers: -1: a whole number in [0, "),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--workers: 2: not with "
                                                             "--scheduler tcp://127.0.0.1:1"),
    (["--block", "0x3"], "--block: 0x3: ROWSxCOLS with whole numbers ≥ 1"),
    (["--x", "En:0.3:1.6:3000", "--y", "b:0:0.12:3000"],
     "--x, --y, --record, --keep-samples: 3000 × 3000 cells, 64 recorded periods, 16 kept: "
     "needs about"),
]


@pytest.mark.parametrize("extra, start", PLANE, ids=[" ".join(e) for e, _ in PLANE])
def test_the_plane_command_checks(tmp_path, extra, start):
    out = tmp_path / "plane"
    args = _plane_args(out, *extra)
    limits = V.Limits(memory=4 * GiB, disk=4 * GiB, ram=16 * GiB, free=100 * GiB)
    refused_like(lambda: V.check_plane_args(args, fmu_path=fmu_path(), limits=limits), start)
    assert not out.exists()


def test_the_plane_command_checks_pass_a_good_plane_and_write_nothing(tmp_path):
    out = tmp_path / "plane"
    got = V.check_plane_args(_plane_args(out, "--set", "z1=23"), fmu_path=fmu_path())
    assert got["settings"] == {"steps_per_period": 64, "z1": 23}
    assert (got["x"].n, got["y"].n, got["out"]) == (6, 4, out)
    assert not out.exists()


def test_the_sweep_command_checks(tmp_path):
    from gearsim.cli import build_parser

    def args(*extra):
        return build_parser().parse_args(
            ["sweep", str(fmu_path()), "--param", "omega", "--start", "0.8", "--stop", "1.0",
             "--num", "5", "--out", str(tmp_path / "sweep"), *extra])

    check = lambda *extra: V.check_sweep_args(args(*extra), fmu_path=fmu_path())  # noqa: E731
    refused(lambda: check("--set", "m1=-1"), "--set m1: -1: allowed (0, inf) (the FMU's own "
                                             "check)")
    refused(lambda: check("--start", "-1"), "--start: -1: allowed (0, 1000] (the FMU's own "
                                            "check)")
    refused(lambda: check("--stop", "nan"), "--stop: nan: a finite number")
    refused(lambda: check("--record", "1"), "--record: 1: a whole number in [8, 2147483647] "
                                            "(the classification needs at least 8 samples)")
    refused(lambda: check("--kmax", "-1"), "--kmax: -1: a whole number in [1, 2147483647]")
    refused(lambda: check("--eps1", "inf"), "--eps1: inf: a finite number in (0, 1)")
    # --out is kept as typed (a pathlib.Path would turn "" into ".")
    refused(lambda: check("--out", ""), '--out: "": a folder path for the results (not '
                                        'empty), e.g. out/sweep')
    refused(lambda: check("--out", "."), "--out: .: a folder of its own, not the current "
                                         "directory (e.g. out/sweep)")
    refused_like(lambda: check("--set", "energy_balance=1"),
                 "--set energy_balance: 1: refused by the FMU: ", "cannot be combined")
    assert check("--lyapunov", "0", "--set", "energy_balance=1")["values"][0] == 0.8
    assert not (tmp_path / "sweep").exists()


def _gear(*argv, timeout=120):
    return subprocess.run([str(SCRIPTS / "gear"), *argv], capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("extra, line", [
    (["--x", "z1:20:30:2"], "gear plane: --x z1: z1:20:30:2: an Integer axis needs whole cell "
                            "centres START + (i+½)(STOP−START)/N (these start at 22.5, step 5); "
                            "e.g. z1:19.5:29.5:2 gives 22, 27"),
    (["--set", "m1=-1"], "gear plane: --set m1: -1: allowed (0, inf) (the FMU's own check)"),
    (["--workers", "-1"], None),
])
def test_gear_plane_refuses_before_anything_runs(tmp_path, extra, line):
    out = tmp_path / "plane"
    r = _gear("plane", str(fmu_path()), "--x", "En:0.3:1.6:2", "--y", "b:0:0.12:2",
              "--record", "16", "--no-progress", "--out", str(out), *extra)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    if line is not None:
        assert lines[0] == line
    else:
        assert lines[0].startswith("gear plane: --workers: -1: a whole number in [0, ")
    assert not out.exists()


def test_gear_plane_leaves_a_finished_sweep_alone(tmp_path):
    out = tmp_path / "sweep"
    out.mkdir()
    (out / "meta.json").write_text(json.dumps({"command": "sweep", "status": "complete"}))
    (out / "summary.csv").write_text("direction,value,class,period,lle\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    r = _gear("plane", str(fmu_path()), "--x", "En:0.3:1.6:2", "--y", "b:0:0.12:2",
              "--record", "16", "--no-progress", "--out", str(out))
    assert r.returncode == 2, r.stdout + r.stderr
    assert r.stderr.strip() == (f"gear plane: --out: {out}: a new or empty folder or a previous "
                                "plane result; this one holds other files (meta.json, "
                                "summary.csv)")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_the_notebook_api_checks_a_plane_with_run_planes_keywords(tmp_path):
    from gearsim.compute.grid import Axis

    out = tmp_path / "plane"
    got = V.check_plane(fmu_path(), Axis("En", 0.3, 1.6, 6), "b:0:0.12:4", out=out,
                        record=64, block=(1, 1), settings={"steps_per_period": 64})
    assert (got["x"].name, got["block"], got["out"]) == ("En", (1, 1), out)
    refused(lambda: V.check_plane(fmu_path(), "En:0.3:1.6:6", "b:0:0.12:4", out=out,
                                  settings={"m1": -1}),
            "--set m1: -1: allowed (0, inf) (the FMU's own check)")
    refused(lambda: V.check_plane(fmu_path(), "En:0.3:1.6:6", "b:0:0.12:4", out=out,
                                  block=(0, 2)),
            "--block: 0x2: ROWSxCOLS with whole numbers ≥ 1, e.g. 1x32 or 4x4")
    assert not out.exists()


@pytest.mark.parametrize("extra, line", [
    (["--set", "m1=-1"], "gear sweep: --set m1: -1: allowed (0, inf) (the FMU's own check)"),
    (["--record", "1"], "gear sweep: --record: 1: a whole number in [8, 2147483647] (the "
                        "classification needs at least 8 samples)"),
    (["--kmax", "nan"], None),  # argparse: --kmax takes an int
    (["--eps1", "nan"], "gear sweep: --eps1: nan: a finite number in (0, 1)"),
    (["--eps2", "0"], "gear sweep: --eps2: 0: a finite number in (0, --eps1 = 0.01]"),
    (["--num", "0"], "gear sweep: --num: 0: a whole number ≥ 1"),
    (["--num", "10000000", "--record", "200"],
     "gear sweep: --num, --record: 10000000 values × 200 recorded periods: needs about"),
    (["--param", "z1", "--start", "16.5", "--stop", "20", "--num", "2"],
     "gear sweep: --param z1: 16.5..20 in 2 values: an Integer sweep needs whole values"),
    (["--param", "adaptive", "--start", "0", "--stop", "1", "--num", "3"],
     "gear sweep: --param adaptive: 0..1 in 3 values: a Boolean sweep needs values 0 and 1"),
])
def test_gear_sweep_refuses_before_anything_runs(tmp_path, extra, line):
    out = tmp_path / "sweep"
    base = ["--param", "omega", "--start", "0.8", "--stop", "1.0", "--num", "3"]
    r = _gear("sweep", str(fmu_path()), *base, "--transient", "10", "--record", "16",
              "--out", str(out), *extra)
    assert r.returncode == 2, r.stdout + r.stderr
    lines = r.stderr.strip().splitlines()
    if line is not None:
        assert len(lines) == 1 and lines[0].startswith(line), r.stderr
    assert not out.exists()
