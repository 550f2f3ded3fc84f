"""The one validation step before anything runs: every input of a command checked up front.

Every command of the harness (``sweep``, ``plane``, ``couple``, ``ssp``, ``paper``) and the
notebook API check their inputs here before they write or compute anything. A refusal is a
:class:`UsageError`, whose text is one line naming the option or variable, the value as given
and what is allowed::

    --set m1: -1: allowed (0, inf) (the FMU's own check)
    --x z1: z1:20:30:10: an Integer axis needs whole cell centres START + (i+½)(STOP−START)/N
        (these start at 20.5, step 1); e.g. z1:19.5:29.5:10 gives 20, 21, …, 29

(one line, shown wrapped here). :func:`fail` prints it as ``gear: …`` and exits with code 2
(:data:`EXIT_USAGE`); :func:`usage_errors` does the same for a block of code.

What is checked:

- the FMU file itself (:func:`read_description`): a readable FMI 2.0 co-simulation FMU with a
  binary for this platform;
- settings, axis values and swept values against the model description
  (:func:`check_settings`, :func:`check_value`, :func:`check_axis`, :func:`check_sweep_values`):
  the variable exists and can be set before initialization (a parameter, an input or a start
  value; not a calculated parameter, not a computed output), the value has the variable's type
  (Real: a finite number; Integer: whole, within 32 bits; Boolean: true/false, 1/0, yes/no,
  on/off), and lies in the description's inclusive ``[min, max]``; an Integer or Boolean axis
  or sweep refuses values that are not whole or not 0/1;
- the FMU's own checks (:func:`check_instance`): one throwaway instance is instantiated,
  given the settings and initialized, so that the bounds the XML cannot express (exclusive
  ones such as m₁ > 0) and combinations (``energy_balance`` with a Lyapunov method) are refused
  before the run, with the FMU's own message;
- options (:func:`check_tolerances`, :func:`check_kmax`, :func:`check_record`,
  :func:`check_count`, :func:`check_workers`, :func:`check_couple_times`, …);
- sizes (:func:`estimate_plane`, :func:`estimate_sweep`, :func:`estimate_couple`,
  :func:`check_size`): the memory and disk a run needs, refused beyond :class:`Limits`
  unless ``--allow-large`` (and never beyond what the machine has);
- destinations (:func:`check_destination`, :func:`check_file_destination`): not empty, not the
  current directory, the repository, the home folder or ``/``, not an existing file, and not a
  folder holding files other than a previous result of the same command.

Nothing here imports numpy, dask, xarray or matplotlib; fmpy is imported only by the functions
that read or instantiate an FMU.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import pathlib
import re
import shutil
import sys
import types
from typing import Any, Callable, Iterable, Iterator, Mapping, NoReturn, Sequence

from .fmilog import fmi_log
from .paths import REPO_ROOT
from .settings import (FALSE_WORDS, INT32_MAX, INT32_MIN, TRUE_WORDS, UsageError,
                       check_settings, check_value, describe, find_variable, kind, one_line,
                       settable, show, subject_of, tunable, variables, whole)

__all__ = [
    "EXIT_USAGE", "UsageError", "fail", "usage_errors", "show",
    "read_description", "variables", "find_variable", "settable", "tunable", "describe",
    "check_value", "check_settings", "check_instance",
    "AxisSpec", "check_axis", "check_sweep_values",
    "check_real", "check_count", "check_tolerances", "check_kmax", "check_record",
    "check_workers", "check_scheduler", "check_couple_times",
    "Estimate", "Limits", "estimate_plane", "estimate_sweep", "estimate_couple",
    "check_size", "format_bytes",
    "RESULTS", "check_destination", "check_file_destination",
    "add_size_option", "check_block", "check_plane_args", "check_sweep_args", "check_plane",
    "check_command", "COMMAND_CHECKS", "check_sweep", "check_values", "check_couple_args",
    "check_ssp_args", "check_paper_args", "check_report_args", "check_orbit_args",
    "check_continue_args", "check_param_range", "check_curves_args",
    "check_basins_args", "check_basins", "default_basin_axes",
    "INT32_MIN", "INT32_MAX", "MIN_RECORD",
]

#: Exit status of a refused command line (argparse's too).
EXIT_USAGE = 2

#: Fewest Poincaré samples :func:`gearsim.compute.classify.classify` classifies (fewer are always
#: ``unconverged``: "only n samples (need ≥ 8)").
MIN_RECORD = 8

#: LocalCluster workers allowed per core of this machine (more only queue for the cores and
#: multiply the memory).
MAX_WORKERS_PER_CORE = 4


# ------------------------------------------------------------------------------------------------
# The refusal (the refused value itself is a gearsim.settings.UsageError)
# ------------------------------------------------------------------------------------------------


def fail(err: UsageError, prog: str = "gear", file=None) -> NoReturn:
    """Print ``prog: <the one line>`` to stderr and exit with :data:`EXIT_USAGE`."""
    print(f"{prog}: {err}", file=file if file is not None else sys.stderr, flush=True)
    raise SystemExit(EXIT_USAGE)


@contextlib.contextmanager
def usage_errors(prog: str = "gear") -> Iterator[None]:
    """``with usage_errors("gear sweep"): <checks>``: a :class:`UsageError` inside is printed
    as one line and ends the process with :data:`EXIT_USAGE`."""
    try:
        yield
    except UsageError as err:
        fail(err, prog)


# ------------------------------------------------------------------------------------------------
# The FMU and its variables
# ------------------------------------------------------------------------------------------------


def read_description(fmu: str | os.PathLike, option: str = "FMU"):
    """The model description of ``fmu`` (fmpy's ``read_model_description``), refused as one
    line when the file is missing, not an FMU, not FMI 2.0 co-simulation, or has no binary for
    this platform."""
    import zipfile

    from fmpy import platform, sharedLibraryExtension

    from .fmu import model_description

    path = pathlib.Path(fmu)
    if not path.exists():
        raise UsageError(option, fmu, "an existing .fmu file (no such file)")
    if path.is_dir():
        raise UsageError(option, fmu, "an .fmu file, not a folder")
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (zipfile.BadZipFile, OSError) as e:
        why = "not a zip archive" if isinstance(e, zipfile.BadZipFile) else e.strerror or str(e)
        raise UsageError(option, fmu, f"an FMI 2.0 FMU (this file is {why})") from None
    if "modelDescription.xml" not in names:
        raise UsageError(option, fmu, "an FMI 2.0 FMU (this archive has no modelDescription.xml)")
    try:
        md = model_description(path)
    except Exception as e:  # noqa: BLE001 - fmpy raises many kinds for a bad description
        first = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
        raise UsageError(option, fmu, f"an FMU with a valid modelDescription.xml ({first})") \
            from None
    if md.fmiVersion != "2.0":
        raise UsageError(option, fmu, f"an FMI 2.0 FMU (this one is FMI {md.fmiVersion})")
    if md.coSimulation is None:
        raise UsageError(option, fmu, "a co-simulation FMU (this one has Model Exchange only)")
    binary = f"binaries/{platform}/{md.coSimulation.modelIdentifier}{sharedLibraryExtension}"
    if binary not in names:
        raise UsageError(option, fmu, f"an FMU with a binary for {platform} (no {binary})")
    return md




# ------------------------------------------------------------------------------------------------
# The FMU's own checks: one throwaway instance
# ------------------------------------------------------------------------------------------------

_OUT_OF_RANGE = re.compile(r"(?P<name>[A-Za-z_][\w.\[\]]*) = (?P<value>\S+) is out of range: "
                           r"allowed (?P<range>.+)$")
_NAME = re.compile(r"[A-Za-z_][\w.\[\]]*")


def _fmu_message(text: str) -> str:
    """The FMU's log message (several joined by " | "), on one line."""
    return one_line(text).strip()


def _refusal(message: str, values: Mapping[str, Any], subjects: Mapping[str, str],
             fallback: str, given: Any) -> UsageError:
    """A :class:`UsageError` for the FMU's ``message``: named after the first variable the
    message mentions among ``values`` (with the value given for it), else after ``fallback``."""
    m = _OUT_OF_RANGE.search(message)
    if m and m.group("name") in values:
        name = m.group("name")
        return UsageError(subjects.get(name, name), values[name],
                          f"allowed {m.group('range')} (the FMU's own check)")
    for word in _NAME.findall(message):
        if word in values:
            return UsageError(subjects.get(word, word), values[word],
                              f"refused by the FMU: {message}")
    return UsageError(fallback, given, f"refused by the FMU: {message}")


#: The points :func:`check_instance` passed in this process: ((FMU path, size, mtime),
#: ((name, repr(value)), ...)).
_PASSED: set[tuple[tuple[str, int, int], tuple[tuple[str, str], ...]]] = set()


def check_instance(fmu: str | os.PathLike, points: Iterable[Mapping[str, Any]], *,
                   subjects: Mapping[str, str] | None = None, option: str = "--set",
                   given: Mapping[str, Any] | None = None, md=None,
                   instance_name: str = "validate") -> None:
    """Instantiate ``fmu`` once per mapping in ``points`` (typed values, e.g. from
    :func:`check_settings`; the corners of a plane; the ends of a sweep), set the values,
    and run setupExperiment / enterInitializationMode / exitInitializationMode, so that the
    FMU's own checks run before anything else does. A refusal becomes one
    :class:`UsageError` named after the variable the FMU's message names (``subjects`` maps
    a variable to the option that gave it, e.g. ``{"lyapunov": "--lyapunov"}``; default
    ``"<option> <name>"``), with the FMU's range or message as what is allowed, and the value
    as the user gave it (``given``: ``{name: text}``, e.g. the settings before conversion;
    default the value set). Every instance is freed afterwards. A point this process has
    seen pass on the same file (path, size, modification time) is not checked again (the
    command line checks its inputs, then the plane or sweep it calls checks them as an API
    call)."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    path = pathlib.Path(fmu)
    md = md if md is not None else read_description(path)
    vs = variables(md)
    from .fmu import extracted

    log = fmi_log()  # the process's one logger: checking never takes it from an instance in use
    unzipdir = extracted(path)
    label = dict(subjects or {})
    typed_as = dict(given or {})
    st = path.stat()
    file_key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    for point in points:
        point = dict(point)
        key = (file_key, tuple(sorted((n, repr(v)) for n, v in point.items())))
        if key in _PASSED:
            continue
        names = {n: label.get(n, subject_of(option, n)) for n in point}
        shown = {n: typed_as.get(n, v) for n, v in point.items()}
        everything = " ".join(f"{k}={show(v)}" for k, v in shown.items()) or "(defaults)"
        log.clear(instance_name)
        log.register()
        try:
            slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                              modelIdentifier=md.coSimulation.modelIdentifier,
                              instanceName=instance_name)
        except Exception as e:  # noqa: BLE001 - a binary that does not load here
            raise UsageError("FMU", str(fmu), f"an FMU whose binary loads here "
                                              f"({one_line(str(e))})") from None
        try:
            slave.instantiate(callbacks=log.callbacks, loggingOn=False)
        except Exception as e:  # noqa: BLE001 - a foreign or broken binary
            msg = log.take(instance_name, 0) or str(e)
            raise UsageError("FMU", str(fmu), f"an FMU that instantiates here ({msg})") from None
        try:
            slave.setupExperiment(startTime=0.0)
            for name, value in point.items():
                var = vs[name]
                vr = [var.valueReference]
                try:
                    if var.type == "Real":
                        slave.setReal(vr, [float(value)])
                    elif var.type in ("Integer", "Enumeration"):
                        slave.setInteger(vr, [int(value)])
                    elif var.type == "Boolean":
                        slave.setBoolean(vr, [bool(value)])
                    else:
                        slave.setString(vr, [str(value)])
                except FMICallException as e:
                    msg = _fmu_message(log.take(instance_name) or str(e))
                    raise _refusal(msg, shown, names, names[name], shown[name]) from None
            try:
                slave.enterInitializationMode()
                slave.exitInitializationMode()
            except FMICallException as e:
                msg = _fmu_message(log.take(instance_name) or str(e))
                raise _refusal(msg, shown, names, option or "settings", everything) from None
            with contextlib.suppress(Exception):
                slave.terminate()
            _PASSED.add(key)
        finally:
            with contextlib.suppress(Exception):
                slave.freeInstance()
            log.clear(instance_name)


# ------------------------------------------------------------------------------------------------
# Axes and swept values
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class AxisSpec:
    """A checked plane axis ``NAME:START:STOP:N``: ``n`` cells over [start, stop], centres
    START + (i + ½)(STOP − START)/N; ``type`` is the variable's FMI type."""

    name: str
    start: float
    stop: float
    n: int
    type: str = "Real"

    def centre(self, i: int) -> float:
        return self.start + (i + 0.5) * (self.stop - self.start) / self.n

    def text(self) -> str:
        return f"{self.name}:{self.start!r}:{self.stop!r}:{self.n}"

    def __iter__(self):  # (name, start, stop, n), as gearsim.compute.grid.Axis.of takes it
        return iter((self.name, self.start, self.stop, self.n))


def _fmt(x: float) -> str:
    return str(int(x)) if float(x).is_integer() else f"{x:g}"


def _axis_centres_whole(start: float, stop: float, n: int) -> bool:
    d = (stop - start) / n
    return all(float(start + (i + 0.5) * d).is_integer() for i in (0, n - 1)) and \
        float(d).is_integer()


def _integer_axis_hint(name: str, start: float, stop: float, n: int) -> str:
    """A whole-centred axis near START:STOP:N: N cells of the nearest whole step, or, when
    the range holds fewer than N whole values, one cell per whole value in it."""
    d = (stop - start) / n
    if abs(d) < 1:
        step = 1 if stop > start else -1
        n = int(abs(stop - start)) + 1
        c0 = round(start)
    else:
        step = round(d)
        c0 = round(start + 0.5 * d)
    s0 = c0 - step / 2
    s1 = s0 + n * step
    cs = [c0 + i * step for i in range(n)]
    shown = ", ".join(str(c) for c in cs[:2]) + (f", …, {cs[-1]}" if n > 2 else "")
    return f"e.g. {name}:{_fmt(s0)}:{_fmt(s1)}:{n} gives {shown}"


def check_axis(md, text: Any, option: str = "--x") -> AxisSpec:
    """A plane axis ``"NAME:START:STOP:N"`` (or a (name, start, stop, n) tuple) checked:
    the format, START and STOP finite and different, N a whole number ≥ 1, the variable
    settable, every cell centre a value the variable accepts (:func:`check_value`: an Integer
    axis needs whole centres, a Boolean one centres 0 or 1, a Real one centres in [min, max]).
    """
    if not isinstance(text, str) and all(hasattr(text, k) for k in ("name", "start", "stop", "n")):
        text = (text.name, text.start, text.stop, text.n)  # e.g. a gearsim.compute.grid.Axis
    given = text if isinstance(text, str) else ":".join(show(v) for v in text)
    parts = given.split(":")
    if len(parts) != 4 or not parts[0].strip():
        raise UsageError(option, given, "NAME:START:STOP:N, e.g. En:0.2:1.6:50")
    name, a, b, c = (p.strip() for p in parts)
    try:
        start, stop = float(a), float(b)
    except ValueError:
        raise UsageError(option, given, "NAME:START:STOP:N with START and STOP numbers") from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise UsageError(option, given, "NAME:START:STOP:N with START and STOP finite")
    if start == stop:
        raise UsageError(option, given, "NAME:START:STOP:N with START ≠ STOP")
    n = whole(c)
    if n is None or n < 1:
        raise UsageError(option, given, "NAME:START:STOP:N with N a whole number ≥ 1")
    var = find_variable(md, name, option, to_set=True)
    subject = subject_of(option, name)
    if not settable(var):
        raise UsageError(subject, given, f"{name} cannot vary over an axis: it is {kind(var)}; "
                                         "settable are parameters, inputs and start values")
    axis = AxisSpec(name, start, stop, n, var.type)
    if var.type in ("Integer", "Enumeration"):
        if not _axis_centres_whole(start, stop, n):
            first = axis.centre(0)
            raise UsageError(subject, given,
                             f"an {var.type} axis needs whole cell centres START + "
                             f"(i+½)(STOP−START)/N (these start at {_fmt(first)}, step "
                             f"{(stop - start) / n:g}); "
                             f"{_integer_axis_hint(name, start, stop, n)}")
    elif var.type == "Boolean":
        if n > 2 or not all(axis.centre(i) in (0.0, 1.0) for i in range(n)):
            raise UsageError(subject, given,
                             "a Boolean axis needs cell centres 0 and 1 (false, true): "
                             f"{name}:-0.5:1.5:2, or one cell {name}:-0.5:0.5:1 / "
                             f"{name}:0.5:1.5:1")
    elif var.type != "Real":
        raise UsageError(subject, given, f"an axis over a Real, Integer or Boolean ({name} is "
                                         f"{var.type})")
    for i in {0, n - 1}:
        c = axis.centre(i)
        try:
            check_value(md, var, c, subject, role="an axis")
        except UsageError as e:
            raise UsageError(subject, given,
                             f"cell centres from {_fmt(axis.centre(0))} to "
                             f"{_fmt(axis.centre(n - 1))}; {name} must be {e.allowed}") from None
    return axis


def check_sweep_values(md, param: str, start: Any, stop: Any, num: Any, *,
                       options: tuple[str, str, str, str] = ("--param", "--start", "--stop",
                                                             "--num"),
                       check_range: bool = True) -> list[Any]:
    """The values of a sweep ``linspace(start, stop, num)`` of ``param``, checked and typed:
    START and STOP finite, NUM a whole number ≥ 1, every value a value ``param`` accepts (an
    Integer sweep needs whole values: (STOP − START)/(NUM − 1) whole; a Boolean one 0 and 1;
    with ``check_range``, the values within the description's [min, max] and 32 bits).
    Returns the values (int or bool for Integer or Boolean parameters)."""
    o_param, o_start, o_stop, o_num = options
    var = find_variable(md, param, o_param, to_set=True)
    if not settable(var):
        raise UsageError(o_param, param, f"{param} cannot be swept: it is {kind(var)}; "
                                         "settable are parameters, inputs and start values")
    ends = []
    for opt, v in ((o_start, start), (o_stop, stop)):
        try:
            x = float(v.strip()) if isinstance(v, str) else float(v)
        except (TypeError, ValueError):
            raise UsageError(opt, v, "a finite number") from None
        if not math.isfinite(x):
            raise UsageError(opt, v, "a finite number")
        ends.append(x)
    a, b = ends
    n = whole(num)
    if n is None or n < 1:
        raise UsageError(o_num, num, "a whole number ≥ 1")
    values = [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
    values[-1] = b if n > 1 else a
    if var.type in ("Integer", "Enumeration"):
        if not (a.is_integer() and b.is_integer() and (n == 1 or (b - a) % (n - 1) == 0)):
            span = abs(b - a)
            hint = (f"--num {int(span) + 1} (every whole value)" if a.is_integer()
                    and b.is_integer() else "whole --start and --stop")
            raise UsageError(f"{o_param} {param}", f"{_fmt(a)}..{_fmt(b)} in {n} values",
                             f"an {var.type} sweep needs whole values ((STOP−START)/(NUM−1) "
                             f"whole); e.g. {hint}")
        values = [int(round(v)) for v in values]
    elif var.type == "Boolean":
        if not all(v in (0.0, 1.0) for v in values):
            raise UsageError(f"{o_param} {param}", f"{_fmt(a)}..{_fmt(b)} in {n} values",
                             "a Boolean sweep needs values 0 and 1: --start 0 --stop 1 --num 2")
        values = [bool(v) for v in values]
    for opt, v, text in ((o_start, values[0], start), (o_stop, values[-1], stop)):
        if not check_range:
            break
        try:
            check_value(md, var, v, opt, role="swept")
        except UsageError as e:
            raise UsageError(opt, text, f"{param} must be {e.allowed}") from None
    return values


# ------------------------------------------------------------------------------------------------
# Options
# ------------------------------------------------------------------------------------------------


def _number(option: str, value: Any, allowed: str) -> float:
    if isinstance(value, bool):
        raise UsageError(option, value, allowed)
    try:
        x = float(value.strip()) if isinstance(value, str) else float(value)
    except (TypeError, ValueError):
        raise UsageError(option, value, allowed) from None
    if not math.isfinite(x):
        raise UsageError(option, value, allowed)
    return x


def check_real(option: str, value: Any, *, low: float | None = 0.0, high: float | None = None,
               low_open: bool = True, high_open: bool = False) -> float:
    """A finite number within (low, high] (by default: positive). ``None`` bounds are open."""
    lo = "" if low is None else ("(" if low_open else "[") + f"{low:g}"
    hi = "" if high is None else f"{high:g}" + (")" if high_open else "]")
    if low is not None and high is None:
        allowed = f"a finite number {'>' if low_open else '≥'} {low:g}"
    elif low is None and high is not None:
        allowed = f"a finite number {'<' if high_open else '≤'} {high:g}"
    elif low is None:
        allowed = "a finite number"
    else:
        allowed = f"a finite number in {lo}, {hi}"
    x = _number(option, value, allowed)
    if low is not None and (x < low or (low_open and x == low)):
        raise UsageError(option, value, allowed)
    if high is not None and (x > high or (high_open and x == high)):
        raise UsageError(option, value, allowed)
    return x


def check_count(option: str, value: Any, *, low: int = 1, high: int | None = None,
                why: str = "") -> int:
    """A whole number in [low, high] (``why`` is added to the message)."""
    allowed = (f"a whole number in [{low}, {high}]" if high is not None
               else f"a whole number ≥ {low}") + (f" ({why})" if why else "")
    i = whole(value)
    if i is None or i < low or (high is not None and i > high):
        raise UsageError(option, value, allowed)
    return i


def check_tolerances(eps1: Any, eps2: Any, *, options: tuple[str, str] = ("--eps1", "--eps2")
                     ) -> tuple[float, float]:
    """Classification tolerances: 0 < ε₂ ≤ ε₁ < 1. The return errors eₖ are relative to the
    attractor's scale, which is at least its extent, so eₖ ≤ 1 always: ε₁ ≥ 1 would call every
    sequence Period-1; ε₂ resolves periods within ε₁, so it cannot exceed it."""
    e1 = check_real(options[0], eps1, low=0.0, high=1.0, high_open=True)
    e2 = _number(options[1], eps2, f"a finite number in (0, {options[0]} = {e1:g}]")
    if not 0 < e2 <= e1:
        raise UsageError(options[1], eps2, f"a finite number in (0, {options[0]} = {e1:g}]")
    return e1, e2


def check_kmax(kmax: Any, option: str = "--kmax") -> int:
    """The largest period classified: a whole number ≥ 1."""
    return check_count(option, kmax, low=1, high=INT32_MAX)


def check_record(record: Any, option: str = "--record") -> int:
    """Recorded periods: at least :data:`MIN_RECORD`, the fewest samples the classification
    uses (fewer are always ``unconverged``)."""
    return check_count(option, record, low=MIN_RECORD, high=INT32_MAX,
                       why=f"the classification needs at least {MIN_RECORD} samples")


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def check_workers(workers: Any, *, scheduler: str | None = None, option: str = "--workers",
                  cores: int | None = None) -> int | None:
    """LocalCluster workers: None (this machine's cores), 0 (serial, no dask) or up to
    :data:`MAX_WORKERS_PER_CORE` per core; not together with an external ``--scheduler``
    (whose workers are its own)."""
    if workers is None:
        return None
    high = MAX_WORKERS_PER_CORE * (cores or _cores())
    n = check_count(option, workers, low=0, high=high,
                    why=f"0 runs serially; at most {MAX_WORKERS_PER_CORE} per core of this "
                        "machine")
    if scheduler is not None and n > 0:
        raise UsageError(option, workers, f"not with --scheduler {scheduler} (its workers are "
                                          "its own; leave --workers out)")
    return n


def check_scheduler(scheduler: Any, option: str = "--scheduler", timeout: float = 5.0
                    ) -> str | None:
    """An existing dask scheduler's address ``tcp://HOST:PORT`` (or ``HOST:PORT``) that
    accepts a connection within ``timeout`` seconds; None: a LocalCluster."""
    if scheduler is None:
        return None
    import socket
    from urllib.parse import urlsplit

    text = str(scheduler).strip()
    parts = urlsplit(text if "://" in text else "tcp://" + text)
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if parts.scheme not in ("tcp", "tls") or not host or not port:
        raise UsageError(option, scheduler, "a dask scheduler address tcp://HOST:PORT, e.g. "
                                            "tcp://127.0.0.1:8786")
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as e:
        why = e.strerror or type(e).__name__
        raise UsageError(option, scheduler, f"a reachable dask scheduler (connecting failed: "
                                            f"{why})") from None
    return text


def check_couple_times(stop: Any, step: Any = None, steps_per_period: Any = 16, *,
                       check_repeat: Any = 0) -> tuple[float, float | None, int]:
    """Coupling times: ``--stop`` > 0, ``--step`` (if given) > 0 and ≤ ``--stop``,
    ``--steps-per-period`` ≥ 1 and ``--check-repeat`` ≥ 0. How many steps that makes is
    bounded by :func:`estimate_couple` / :func:`check_size`."""
    t = check_real("--stop", stop) if stop is not None else None
    h = None
    if step is not None:
        h = check_real("--step", step)
        if t is not None and h > t:
            raise UsageError("--step", step, f"a step > 0 and ≤ --stop = {t:g} s")
    spp = check_count("--steps-per-period", steps_per_period, low=1, high=INT32_MAX)
    check_count("--check-repeat", check_repeat, low=0, high=INT32_MAX, why="0: never")
    return t if t is not None else float("nan"), h, spp


# ------------------------------------------------------------------------------------------------
# Sizes
# ------------------------------------------------------------------------------------------------

#: Bytes of one stored Real.
REAL = 8
#: Memory per plane cell beside its samples [B]: the block's arrays (class, period, λ₁,
#: window, seconds, indices) and its message and detail texts (fixed-width unicode in the
#: block, Python strings once assembled: a ~150-character detail costs ~600 B twice).
PLANE_CELL_MEMORY = 2048
#: Disk per plane cell beside its two copies of the kept samples (block file, plane.nc) [B]:
#: the block file's texts and arrays (uncompressed .npz), plane.nc's, plane.csv's row. An 8 × 8
#: plane with 16 kept samples of 4 columns took 2.44 kB per cell (blocks 1.30 kB, plane.nc
#: 1.09 kB, plane.csv 0.05 kB; ``gear plane … --record 64 --workers 0``), estimated 2.56 kB.
PLANE_CELL_DISK = 1536
#: Disk per sweep row of sweep.csv (direction,value,sample,y,y_rate as text) [B].
SWEEP_ROW_DISK = 80
#: Per swept value: its summary.csv and detail.csv rows [B].
SWEEP_VALUE_DISK = 400
#: Memory per coupling history row for the figures drawn from the whole history (the arrays
#: of its columns and their derived curves) [B].
COUPLE_ROW_MEMORY = 1024
#: Disk per coupling history row: 24 values as text [B].
COUPLE_ROW_DISK = 520
#: The step the coupling takes at most when the gear is at rest (gearsim.coupling.couple) [s].
COUPLE_MAX_STEP = 1e-3
#: Working copies of a cell's or value's recorded samples while it is classified.
SAMPLE_COPIES = 4


@dataclasses.dataclass(frozen=True)
class Estimate:
    """The memory and disk a run needs [B], for ``what`` (e.g. ``"300 × 200 cells"``) as set
    by ``subject`` (the options that set its size)."""

    memory: int
    disk: int
    what: str
    subject: str


def format_bytes(n: float) -> str:
    """``1536`` → ``1.5 KiB`` (binary units)."""
    n = float(n)
    for unit in ("B", "KiB", "MiB", "GiB", "TiB", "PiB"):
        if abs(n) < 1024 or unit == "PiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PiB"


def estimate_plane(nx: int, ny: int, *, record: int, keep_samples: int, columns: int = 4,
                   workers: int = 1) -> Estimate:
    """A plane of nx × ny cells: the client holds every cell's kept samples and texts (twice
    while assembling), each of ``workers`` processes a cell's recorded samples; the disk holds
    the block files, plane.nc and plane.csv."""
    cells = int(nx) * int(ny)
    kept = keep_samples * columns * REAL
    memory = cells * (2 * kept + PLANE_CELL_MEMORY) \
        + max(1, workers) * SAMPLE_COPIES * record * columns * REAL
    disk = cells * (2 * kept + PLANE_CELL_DISK)
    return Estimate(memory, disk, f"{nx} × {ny} cells, {record} recorded periods, "
                                  f"{keep_samples} kept", "--x, --y, --record, --keep-samples")


def estimate_sweep(num: int, *, record: int, legs: int = 1, columns: int = 4) -> Estimate:
    """A sweep of ``num`` values (``legs`` = 2 for ``--direction both``): every point keeps its
    samples in memory; sweep.csv has a row per sample."""
    points = int(num) * int(legs)
    memory = points * record * columns * REAL + SAMPLE_COPIES * record * columns * REAL
    disk = points * (record * SWEEP_ROW_DISK + SWEEP_VALUE_DISK)
    return Estimate(memory, disk, f"{points} values × {record} recorded periods",
                    "--num, --record")


def estimate_couple(stop: float, *, step: float | None = None, steps_per_period: int = 16,
                    mesh_frequency: float | None = None) -> Estimate:
    """A coupling run to ``stop`` [s]: ``stop/step`` steps with a fixed step, else
    ``stop · steps_per_period · Ω/2π`` at the largest mesh frequency Ω [rad/s] expected (at
    least one step per :data:`COUPLE_MAX_STEP`). Every step is a history row, written to
    history.csv and a float64 spool as it goes; the memory counted is what the figures need
    when they read the whole history back afterwards."""
    if step is not None:
        steps = math.ceil(stop / step)
        what, subject = f"{steps} steps of {step:g} s to {stop:g} s", "--step, --stop"
    else:
        h = COUPLE_MAX_STEP
        if mesh_frequency:
            h = min(h, 2 * math.pi / (steps_per_period * abs(mesh_frequency)))
        steps = math.ceil(stop / h)
        what = f"about {steps} steps ({steps_per_period} per mesh period) to {stop:g} s"
        subject = "--steps-per-period, --stop"
    rows = steps + 1
    return Estimate(rows * COUPLE_ROW_MEMORY, rows * COUPLE_ROW_DISK, what, subject)


def _ram() -> int | None:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def _existing(path: pathlib.Path) -> pathlib.Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


@dataclasses.dataclass(frozen=True)
class Limits:
    """How much memory and disk a run may need [B] without ``--allow-large`` (``memory``,
    ``disk``), and with it (``ram``: the machine's memory, ``free``: the free space where the
    results go; None when unknown)."""

    memory: int = 4 * 1024**3
    disk: int = 4 * 1024**3
    ram: int | None = None
    free: int | None = None

    @classmethod
    def here(cls, dest: str | os.PathLike | None = None) -> "Limits":
        """The default limits, with this machine's memory and the free space at ``dest``."""
        free = None
        if dest is not None:
            with contextlib.suppress(OSError):
                free = shutil.disk_usage(_existing(pathlib.Path(dest))).free
        return cls(ram=_ram(), free=free)


def check_size(est: Estimate, limits: Limits | None = None, *, allow_large: bool = False,
               option: str = "--allow-large") -> Estimate:
    """Refuse ``est`` when it needs more than ``limits`` (default :meth:`Limits.here`):
    beyond ``memory``/``disk`` unless ``allow_large``, and beyond the machine's memory or free
    space in any case. The message gives the estimate and the option that lifts the limit."""
    limits = limits if limits is not None else Limits.here()
    for kind, need, soft, hard, where in (
            ("memory", est.memory, limits.memory, limits.ram, "this machine has"),
            ("disk", est.disk, limits.disk, limits.free, "free space where the results go:")):
        if hard is not None and need > hard:
            raise UsageError(est.subject, est.what,
                             f"needs about {format_bytes(need)} of {kind}; {where} "
                             f"{format_bytes(hard)} (make the run smaller)")
        if need > soft and not allow_large:
            raise UsageError(est.subject, est.what,
                             f"needs about {format_bytes(need)} of {kind}, more than the "
                             f"{format_bytes(soft)} allowed without {option} (give {option} "
                             "to run it anyway, or make the run smaller)")
    return est


# ------------------------------------------------------------------------------------------------
# Destinations
# ------------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Results:
    """What a command leaves in its ``--out`` folder: the entries it writes (``names``; their
    ``.part`` and ``.NAME.PID.tmp`` temporaries count too) and how a previous result is
    recognised (``marker(folder) -> bool``)."""

    names: tuple[str, ...]
    marker: Callable[[pathlib.Path], bool]


def _meta_command(folder: pathlib.Path, file: str, command: str) -> bool:
    import json

    try:
        meta = json.loads((folder / file).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(meta, dict) and meta.get("command", command) == command


def _block_store_kind(folder: pathlib.Path) -> str | None:
    """"plane" or "basins": what the block store ``folder/blocks`` holds (None if none)."""
    import json

    try:
        key = json.loads((folder / "blocks" / "plane.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return str(key.get("kind", "plane")) if isinstance(key, dict) else None


#: The results of each command, by command name.
RESULTS: dict[str, Results] = {
    "sweep": Results(("sweep.csv", "summary.csv", "detail.csv", "sweep.png", "meta.json"),
                     lambda f: _meta_command(f, "meta.json", "sweep")),
    "plane": Results(("plane.nc", "plane.csv", "plane.png", "blocks", "blocks.old"),
                     lambda f: _block_store_kind(f) == "plane" or (f / "plane.nc").is_file()),
    "basins": Results(("basins.nc", "basins.csv", "attractors.csv", "basins.png", "blocks",
                       "blocks.old"),
                      lambda f: _block_store_kind(f) == "basins" or (f / "basins.nc").is_file()),
    "couple": Results(("history.csv", "summary.json", "speeds.png", "mesh.png", "runup.png",
                       "history.f64"),
                      lambda f: (f / "summary.json").is_file() or (f / "history.csv").is_file()),
    "orbit": Results(("orbit.json",), lambda f: _meta_command(f, "orbit.json", "orbit")
                     and (f / "orbit.json").is_file()),
    "continue": Results(("branch.csv", "bifurcations.csv", "branch.png", "meta.json"),
                        lambda f: _meta_command(f, "meta.json", "continue")
                        and (f / "meta.json").is_file()),
    "curves": Results(("curves.csv", "curves.png", "meta.json"),
                      lambda f: _meta_command(f, "meta.json", "curves")
                      and (f / "meta.json").is_file()),
    "paper": Results(("meta.json", "index.html", "index.md"),
                     lambda f: _meta_command(f, "meta.json", "paper")
                     or (f / "index.html").is_file()),
}

_TEMP = re.compile(r"^\.(?P<name>.+)\.\d+\.tmp$")


def _own(entry: str, names: Sequence[str], command: str) -> bool:
    m = _TEMP.match(entry)
    base = m.group("name") if m else entry
    base = base[: -len(".part")] if base.endswith(".part") else base
    if base in names:
        return True
    return command == "paper" and re.fullmatch(r"fig\w*(\.png)?", base) is not None


def _protected(cwd: pathlib.Path, repo_root: pathlib.Path, home: pathlib.Path | None
               ) -> dict[pathlib.Path, str]:
    out = {pathlib.Path(p.anchor): "the file-system root" for p in (cwd, repo_root)}
    for p in (repo_root, *repo_root.parents):
        out.setdefault(p, "the repository root" if p == repo_root
                       else "a folder that holds the repository")
    if home is not None:
        for p in (home, *home.parents):
            out.setdefault(p, "the home folder" if p == home else "a folder that holds the "
                                                                  "home folder")
    return out


def check_destination(out: Any, command: str, *, option: str = "--out",
                      repo_root: str | os.PathLike = REPO_ROOT,
                      home: str | os.PathLike | None = None,
                      cwd: str | os.PathLike | None = None) -> pathlib.Path:
    """The output folder ``out`` of ``command`` (a key of :data:`RESULTS`), checked before
    anything is written or removed: given (not empty); not the current directory, the
    repository root, the home folder, ``/`` or a folder above those; not an existing file;
    if it exists, empty, a previous result of the same command (complete or interrupted),
    or holding nothing but what the command writes; and writable. Returns the path."""
    if out is None or not str(os.fspath(out) if isinstance(out, os.PathLike) else out).strip():
        raise UsageError(option, "" if out is None else out,
                         "a folder path for the results (not empty), e.g. out/" + command)
    text = os.fspath(out) if isinstance(out, os.PathLike) else str(out)
    path = pathlib.Path(text).expanduser()
    here = pathlib.Path(cwd if cwd is not None else os.getcwd()).resolve()
    home_dir = pathlib.Path(home).resolve() if home is not None else (
        pathlib.Path.home().resolve() if "HOME" in os.environ else None)
    full = (here / path).resolve() if not path.is_absolute() else path.resolve()
    example = f"e.g. out/{command}"
    if full == here:
        raise UsageError(option, text, f"a folder of its own, not the current directory "
                                       f"({example})")
    guarded = _protected(here, pathlib.Path(repo_root).resolve(), home_dir)
    if full in guarded:
        raise UsageError(option, text, f"a folder of its own, not {guarded[full]} ({example})")
    if full.exists() and not full.is_dir():
        raise UsageError(option, text, f"a folder; this is an existing file ({example})")
    results = RESULTS[command]
    if full.is_dir():
        try:
            entries = sorted(os.listdir(full))
        except OSError as e:
            raise UsageError(option, text, f"a readable folder ({e.strerror})") from None
        if entries and not results.marker(full):
            foreign = [e for e in entries if not _own(e, results.names, command)]
            if foreign:
                listed = ", ".join(foreign[:3]) + (", …" if len(foreign) > 3 else "")
                raise UsageError(option, text,
                                 f"a new or empty folder or a previous {command} result; this "
                                 f"one holds other files ({listed})")
    base = _existing(full)
    if not os.access(base, os.W_OK | os.X_OK):
        raise UsageError(option, text, f"a writable location ({base} is not writable)")
    return full


def check_file_destination(out: Any, *, option: str = "--out", suffix: str = ".ssp",
                           cwd: str | os.PathLike | None = None) -> pathlib.Path:
    """An output *file* (e.g. ``ssp --out FILE``): given, not an existing folder, ending in
    ``suffix``, in a writable folder; an existing file of that kind is replaced."""
    if out is None or not str(os.fspath(out) if isinstance(out, os.PathLike) else out).strip():
        raise UsageError(option, "" if out is None else out,
                         f"a file path (not empty), e.g. out/Drivetrain{suffix}")
    text = os.fspath(out) if isinstance(out, os.PathLike) else str(out)
    path = pathlib.Path(text).expanduser()
    here = pathlib.Path(cwd if cwd is not None else os.getcwd())
    full = (here / path).resolve() if not path.is_absolute() else path.resolve()
    if full.is_dir():
        raise UsageError(option, text, f"a file path; this is an existing folder "
                                       f"(e.g. {text.rstrip('/')}/Drivetrain{suffix})")
    if suffix and full.suffix.lower() != suffix:
        raise UsageError(option, text, f"a file name ending in {suffix}")
    base = _existing(full.parent)
    if base.exists() and not base.is_dir():
        raise UsageError(option, text, f"a path whose folders are folders ({base} is a file)")
    if not os.access(base, os.W_OK | os.X_OK):
        raise UsageError(option, text, f"a writable location ({base} is not writable)")
    return full


# ------------------------------------------------------------------------------------------------
# Commands: every check of one command line, in the order a user reads the options
# ------------------------------------------------------------------------------------------------


def add_size_option(parser) -> None:
    """Add ``--allow-large`` (lifts the default size limits of :func:`check_size`)."""
    if parser is None:
        return
    limits = Limits()
    parser.add_argument(
        "--allow-large", action="store_true",
        help=f"run even when the estimated memory or disk exceeds {format_bytes(limits.memory)}"
             f" / {format_bytes(limits.disk)} (never beyond this machine's memory or the free "
             "space where the results go)")


def _columns(md) -> int:
    """Poincaré columns a run of ``md`` records (the recorder's, at least VAR and VAR_rate)."""
    n = sum(1 for v in md.modelVariables
            if v.name.startswith("poincare_") and v.name.endswith("[1]"))
    return max(n, 2)


def _run_values(md, lyapunov: Any) -> dict[str, Any]:
    """What the harness sets before the user's settings at every reset
    (:meth:`gearsim.fmu.GearFMU.reset`): the λ₁ method and the recorder switch."""
    vs = variables(md)
    out: dict[str, Any] = {}
    if "lyapunov" in vs and lyapunov is not None:
        out["lyapunov"] = int(lyapunov)
    if "record_poincare" in vs and "poincare_count" in vs:
        out["record_poincare"] = True
    return out


def check_block(text: Any, option: str = "--block") -> tuple[int, int] | None:
    """``ROWSxCOLS`` with whole numbers ≥ 1 (None: the default)."""
    if text is None:
        return None
    if isinstance(text, (tuple, list)):
        text = "x".join(show(v) for v in text)
    parts = str(text).lower().split("x")
    sizes = [whole(p) for p in parts] if len(parts) == 2 else [None]
    if any(s is None or s < 1 or s > INT32_MAX for s in sizes):
        raise UsageError(option, text, "ROWSxCOLS with whole numbers ≥ 1, e.g. 1x32 or 4x4")
    return sizes[0], sizes[1]


def _observe(md, observe: Any) -> None:
    if observe is not None and observe != "delta13":
        find_variable(md, observe, "--observe")


def _ends(axis: AxisSpec) -> list[Any]:
    idx = [0] if axis.n == 1 else [0, axis.n - 1]
    vals = [axis.centre(i) for i in idx]
    if axis.type in ("Integer", "Enumeration"):
        return [int(v) for v in vals]
    if axis.type == "Boolean":
        return [bool(v) for v in vals]
    return vals


def check_plane_args(args, *, fmu_path: str | os.PathLike, limits: Limits | None = None
                     ) -> dict[str, Any]:
    """Every input of ``gear plane`` (an argparse namespace of :func:`gearsim.cli.plane.register`'s
    options) checked before anything runs; returns the checked values (``settings`` typed,
    ``x``/``y`` as :class:`AxisSpec`, ``out`` as a path, …). Raises :class:`UsageError`."""
    md = read_description(fmu_path)
    raw = dict(args.settings or {})
    settings = check_settings(md, raw)
    x = check_axis(md, args.x, "--x")
    y = check_axis(md, args.y, "--y")
    if x.name == y.name:
        raise UsageError("--y", args.y, f"an axis over another variable than --x ({x.name})")
    if getattr(args, "init", "fixed") == "continuation":
        for opt, axis in (("--x", x), ("--y", y)):
            if not tunable(variables(md)[axis.name]):
                raise UsageError(f"{opt} {axis.name}", getattr(args, opt[2:]),
                                 "with --init continuation, a tunable parameter or an input "
                                 "(or use --init fixed)")
    _observe(md, getattr(args, "observe", None))
    transient = check_count("--transient", args.transient, low=0, high=INT32_MAX)
    record = check_record(args.record)
    keep = check_count("--keep-samples", args.keep_samples, low=1, high=record,
                       why="at most --record")
    kmax = check_kmax(args.kmax)
    eps1, eps2 = check_tolerances(args.eps1, args.eps2)
    workers = check_workers(args.workers, scheduler=getattr(args, "scheduler", None))
    check_scheduler(getattr(args, "scheduler", None))
    block = check_block(getattr(args, "block", None))
    out = check_destination(args.out, "basins" if getattr(args, "command", "") == "basins"
                            else "plane")
    est = estimate_plane(x.n, y.n, record=record, keep_samples=keep, columns=_columns(md),
                         workers=_cores() if workers is None else workers)
    check_size(est, limits if limits is not None else Limits.here(out),
               allow_large=bool(getattr(args, "allow_large", False)))
    base = {**_run_values(md, getattr(args, "lyapunov", None)), **settings}
    subjects = {"lyapunov": "--lyapunov"} if "lyapunov" not in settings else {}
    subjects.update({x.name: f"--x {x.name}", y.name: f"--y {y.name}"})
    for xv in _ends(x):
        for yv in _ends(y):
            try:
                check_instance(fmu_path, [{**base, x.name: xv, y.name: yv}], md=md,
                               subjects=subjects, given=raw)
            except UsageError as e:
                for opt, axis in (("--x", x), ("--y", y)):
                    if e.subject == f"{opt} {axis.name}":
                        raise UsageError(e.subject, getattr(args, opt[2:]),
                                         f"cell centre {axis.name} = {show(e.value)}: "
                                         f"{e.allowed}") from None
                raise
    return {"md": md, "settings": settings, "x": x, "y": y, "transient": transient,
            "record": record, "keep_samples": keep, "kmax": kmax, "eps1": eps1, "eps2": eps2,
            "workers": workers, "block": block, "out": out, "estimate": est}


def check_sweep_args(args, *, fmu_path: str | os.PathLike, limits: Limits | None = None,
                     swept_range: bool = True) -> dict[str, Any]:
    """Every input of ``gear sweep`` (an argparse namespace of :func:`gearsim.cli.sweep.register`'s
    options) checked before anything runs; returns the checked values (``values`` typed).
    ``swept_range=False`` leaves the range of the swept values to the run (values the FMU
    refuses then become ``failed`` points); their type is checked either way.
    Raises :class:`UsageError`."""
    md = read_description(fmu_path)
    raw = dict(args.settings or {})
    settings = check_settings(md, raw)
    find_variable(md, args.param, "--param", to_set=True)
    num = check_count("--num", args.num)
    _observe(md, getattr(args, "observe", None))
    transient = check_count("--transient", args.transient, low=0, high=INT32_MAX)
    record = check_record(args.record)
    kmax = check_kmax(args.kmax)
    eps1, eps2 = check_tolerances(args.eps1, args.eps2)
    out = check_destination(args.out, "sweep")
    legs = 2 if getattr(args, "direction", "up") == "both" else 1
    est = estimate_sweep(num, record=record, legs=legs, columns=_columns(md))
    check_size(est, limits if limits is not None else Limits.here(out),
               allow_large=bool(getattr(args, "allow_large", False)))
    values = check_sweep_values(md, args.param, args.start, args.stop, num,
                                check_range=swept_range)
    base = {**_run_values(md, getattr(args, "lyapunov", None)), **settings}
    subjects = {"lyapunov": "--lyapunov"} if "lyapunov" not in settings else {}
    ends = [("--start", values[0], args.start), ("--stop", values[-1], args.stop)]
    if not swept_range:
        check_instance(fmu_path, [base], md=md, subjects=subjects, given=raw)
    for opt, value, text in ends[: 1 if len(values) == 1 else 2] if swept_range else ():
        check_instance(fmu_path, [{**base, args.param: value}], md=md,
                       subjects={**subjects, args.param: opt}, given={**raw, args.param: text})
    return {"md": md, "settings": settings, "values": values, "transient": transient,
            "record": record, "kmax": kmax, "eps1": eps1, "eps2": eps2, "out": out,
            "estimate": est}


def check_plane(fmu: str | os.PathLike, x: Any, y: Any, *, out: Any, transient: Any = 1000,
                record: Any = 1000, settings: Mapping[str, Any] | None = None,
                init: str = "fixed", workers: Any = None, scheduler: str | None = None,
                lyapunov: Any = 2, observe: str | None = "delta13", block: Any = None,
                eps1: Any = 1e-2, eps2: Any = 1e-4, kmax: Any = 64, keep_samples: Any = 16,
                allow_large: bool = False, limits: Limits | None = None) -> dict[str, Any]:
    """The checks of :func:`check_plane_args` for the notebook API, with the keywords of
    :func:`gearsim.studies.plane.run_plane` (refusals name the options of ``gear plane``)."""
    import argparse

    args = argparse.Namespace(
        command="plane", x=x, y=y, out=out, transient=transient, record=record,
        settings=dict(settings or {}), init=init, workers=workers, scheduler=scheduler,
        lyapunov=lyapunov, observe=observe, block=block, eps1=eps1, eps2=eps2, kmax=kmax,
        keep_samples=keep_samples, allow_large=allow_large)
    return check_plane_args(args, fmu_path=fmu, limits=limits)


def _start_value_name(md, name: str, option: str, given: Any) -> str:
    """``name`` checked as a start value of ``md`` (a state's initial value, set before
    initialization: not a parameter or input) for a basin map's axes and ties."""
    var = find_variable(md, name, option, to_set=True)
    if var.causality in ("parameter", "input") or not settable(var):
        what = f"a {var.causality}" if var.causality in ("parameter", "input") else kind(var)
        raise UsageError(option, given, f"a start value of a state (e.g. delta13, "
                                        f"delta13_rate); {name} is {what} (a plane over "
                                        "parameters is gear plane)")
    if var.type != "Real":
        raise UsageError(option, given, f"a Real start value ({name} is {var.type})")
    return name


def _basin_axis_text(text: Any, default: str) -> Any:
    """A basin axis ``LO:HI:N`` without a name gets ``default`` (``NAME:LO:HI:N`` and tuples
    pass unchanged)."""
    if isinstance(text, str) and len(text.split(":")) == 3:
        return f"{default}:{text}"
    return text


def default_basin_axes(md, observe: str | None = "delta13") -> tuple[str, str]:
    """The default axes of a basin map: the observed variable and its rate (Δ13, Δ13′ for
    CombiningGear; the first recorded variable and its rate otherwise, x, x′ for
    SpurGearPair)."""
    vs = variables(md)
    name = observe if observe in vs else None
    if name is None:
        rec = [v.name[len("poincare_"):-3] for v in md.modelVariables
               if v.name.startswith("poincare_") and v.name.endswith("[1]")]
        name = next((r for r in rec if r in vs), observe or "delta13")
    return name, f"{name}_rate"


def check_basins_args(args, *, fmu_path: str | os.PathLike, limits: Limits | None = None
                      ) -> dict[str, Any]:
    """Every input of ``gear basins`` (:func:`gearsim.cli.basins.register`'s options) checked
    before anything runs: the axes (start values of states; ``LO:HI:N`` takes the default
    names, :func:`default_basin_axes`), the ties ``NAME=AXIS`` (a start value that takes an
    axis's value in every cell), ``--set`` naming neither, the matching tolerances, then every
    check of ``gear plane`` (:func:`check_plane_args`, with the destination of ``basins``) and
    the FMU's own checks at the corners with the ties applied. Raises :class:`UsageError`."""
    md = read_description(fmu_path)
    dx, dy = default_basin_axes(md, getattr(args, "observe", None))
    args.x = _basin_axis_text(args.x, dx)
    args.y = _basin_axis_text(args.y, dy)
    x = check_axis(md, args.x, "--x")
    y = check_axis(md, args.y, "--y")
    _start_value_name(md, x.name, "--x", args.x)
    _start_value_name(md, y.name, "--y", args.y)
    ties: list[tuple[str, str]] = []
    for item in getattr(args, "tie", None) or []:
        if isinstance(item, (tuple, list)):
            text = "=".join(str(v) for v in item)
            if len(item) != 2:
                raise UsageError("--tie", text, "NAME=AXIS, e.g. delta23=delta13")
            name, axis = (str(v).strip() for v in item)
        else:
            text = str(item)
            name, sep, axis = (s.strip() for s in text.partition("="))
            if not sep or not name or not axis:
                raise UsageError("--tie", text, "NAME=AXIS, e.g. delta23=delta13")
        if axis not in (x.name, y.name):
            raise UsageError("--tie", text, f"NAME=AXIS with AXIS one of the axes "
                                            f"({x.name}, {y.name})")
        _start_value_name(md, name, "--tie", text)
        if name in (x.name, y.name) or name in (n for n, _ in ties):
            raise UsageError("--tie", text, f"a variable that is not an axis and not tied "
                                            f"twice ({name} is already set)")
        ties.append((name, axis))
    raw = dict(args.settings or {})
    for name in raw:
        if name in (x.name, y.name) or name in (n for n, _ in ties):
            raise UsageError(f"--set {name}", raw[name], f"a variable that is neither an axis "
                                                        "nor tied (the grid sets it per cell)")
    match_tol = check_real("--match-tol", getattr(args, "match_tol", 0.02), high=1.0)
    cloud_tol = check_real("--cloud-tol", getattr(args, "cloud_tol", 0.1), high=1.0)
    keep = getattr(args, "keep_samples", None)
    if keep is None:  # the default: min(--record, 128)
        keep = min(check_record(args.record), 128)
    plane_args = _namespace(args, command="basins", init="fixed", keep_samples=keep)
    checked = check_plane_args(plane_args, fmu_path=fmu_path, limits=limits)
    if ties:
        base = {**_run_values(md, getattr(args, "lyapunov", None)), **checked["settings"]}
        subjects = {"lyapunov": "--lyapunov"} if "lyapunov" not in checked["settings"] else {}
        subjects.update({n: "--tie" for n, _ in ties})
        for xv in _ends(x):
            for yv in _ends(y):
                values = {x.name: xv, y.name: yv}
                values.update({n: values[a] for n, a in ties})
                check_instance(fmu_path, [{**base, **values}], md=md, subjects=subjects,
                               given=raw)
    return {**checked, "ties": tuple(ties), "match_tol": match_tol, "cloud_tol": cloud_tol}


def _namespace(args, **override: Any):
    """A copy of the namespace ``args`` with ``override`` applied."""
    import argparse

    return argparse.Namespace(**{**vars(args), **override})


def check_basins(fmu: str | os.PathLike, x: Any, y: Any, *, out: Any, transient: Any = 1000,
                 record: Any = 200, settings: Mapping[str, Any] | None = None,
                 ties: Any = (), workers: Any = None, scheduler: str | None = None,
                 lyapunov: Any = 2, observe: str | None = "delta13", block: Any = None,
                 eps1: Any = 1e-2, eps2: Any = 1e-4, kmax: Any = 64, keep_samples: Any = 128,
                 match_tol: Any = 0.02, cloud_tol: Any = 0.1, allow_large: bool = False,
                 limits: Limits | None = None) -> dict[str, Any]:
    """The checks of :func:`check_basins_args` for the notebook API, with the keywords of
    :func:`gearsim.studies.basins.run_basins` (refusals name the options of ``gear basins``)."""
    import argparse

    if isinstance(ties, Mapping):
        ties = list(ties.items())
    args = argparse.Namespace(
        command="basins", x=x, y=y, out=out, transient=transient, record=record,
        settings=dict(settings or {}), tie=list(ties or ()), workers=workers,
        scheduler=scheduler, lyapunov=lyapunov, observe=observe, block=block, eps1=eps1,
        eps2=eps2, kmax=kmax, keep_samples=keep_samples, match_tol=match_tol,
        cloud_tol=cloud_tol, allow_large=allow_large)
    return check_basins_args(args, fmu_path=fmu, limits=limits)


def check_sweep(fmu: str | os.PathLike, out: Any, *, param: str, start: Any, stop: Any,
                num: Any, direction: str = "up", transient: Any = 500, record: Any = 200,
                settings: Mapping[str, Any] | None = None, observe: str | None = "delta13",
                lyapunov: Any = 2, eps1: Any = 1e-2, eps2: Any = 1e-4, kmax: Any = 64,
                allow_large: bool = False, limits: Limits | None = None) -> dict[str, Any]:
    """The checks of :func:`check_sweep_args` with the keywords of
    :func:`gearsim.studies.sweep.sweep_to_dir` (refusals name the options of ``gear sweep``)."""
    import argparse

    args = argparse.Namespace(
        command="sweep", param=param, start=start, stop=stop, num=num, direction=direction,
        transient=transient, record=record, settings=dict(settings or {}), observe=observe,
        lyapunov=lyapunov, eps1=eps1, eps2=eps2, kmax=kmax, out=out, allow_large=allow_large)
    return check_sweep_args(args, fmu_path=fmu, limits=limits)


def check_values(md, fmu: str | os.PathLike, param: str, values: Sequence[Any],
                 settings: Mapping[str, Any], *, lyapunov: Any = 2) -> list[Any]:
    """The swept ``values`` of the notebook API's :func:`gearsim.sweep` (any sequence): each
    checked against the model description as ``param`` (an Integer or Boolean parameter takes
    whole or 0/1 values only), the smallest and largest through the FMU's own checks."""
    var = find_variable(md, param, "param", to_set=True)
    if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
        raise UsageError("values", values, "a sequence of values of " + param)
    typed = [check_value(md, var, v, f"values {param}", role="swept") for v in values]
    if not typed:
        raise UsageError("values", values, f"at least one value of {param}")
    base = {**_run_values(md, lyapunov), **settings}
    ends = [min(typed), max(typed)] if var.type != "String" else typed[:1]
    for v in dict.fromkeys(ends):
        check_instance(fmu, [{**base, param: v}], md=md, subjects={param: f"values {param}"},
                       option="")
    return typed


def _check_sweep_command(args, *, fmu_path: str | os.PathLike) -> dict[str, Any]:
    return check_sweep_args(args, fmu_path=fmu_path, swept_range=True)


def check_couple_args(args, *, fmu_path: Any = None, limits: Limits | None = None
                      ) -> dict[str, Any]:
    """Every input of ``gear couple`` checked before anything runs: the SSP file, the
    coupling times (``--stop``, ``--step``, ``--steps-per-period``, ``--check-repeat``), the
    ``--set COMPONENT.NAME=VALUE`` items, the size of the history and the output folder."""
    ssp = getattr(args, "ssp", None)
    if ssp is not None:
        path = pathlib.Path(ssp)
        if not path.is_file():
            raise UsageError("--ssp", ssp, "an existing SSP file (no such SSP file)"
                             if not path.exists() else "an SSP file, not a folder")
        import zipfile

        try:
            with zipfile.ZipFile(path) as zf:
                has_ssd = "SystemStructure.ssd" in zf.namelist()
        except (zipfile.BadZipFile, OSError) as e:
            why = "not a zip archive" if isinstance(e, zipfile.BadZipFile) else e.strerror
            raise UsageError("--ssp", ssp, f"an SSP file (this file is {why})") from None
        if not has_ssd:
            raise UsageError("--ssp", ssp, "an SSP file (this archive has no "
                                           "SystemStructure.ssd)")
    try:
        stop, step, spp = check_couple_times(args.stop, args.step, args.steps_per_period,
                                             check_repeat=getattr(args, "check_repeat", 0))
    except UsageError as e:
        # The coupling's own words (steps_per_period ≥ 1, a step that must be positive).
        if e.subject == "--steps-per-period":
            raise UsageError(e.subject, e.value, f"{e.allowed} (steps_per_period ≥ 1)") from None
        if e.subject in ("--step", "--stop") and "≤ --stop" not in e.allowed:
            raise UsageError(e.subject, e.value, f"{e.allowed} (it must be positive and "
                                                 "finite)") from None
        raise
    overrides: dict[str, str] = {}
    for item in getattr(args, "set", None) or []:
        name, sep, value = item.partition("=")
        if not sep or "." not in name or not name.split(".", 1)[1].strip():
            raise UsageError("--set", item, "COMPONENT.NAME=VALUE, e.g. gear.En=0.5")
        overrides[name.strip()] = value.strip()
    if overrides:
        check_couple_set(ssp, overrides)
    out = check_destination(args.out, "couple")
    if math.isfinite(stop):
        check_size(estimate_couple(stop, step=step, steps_per_period=spp),
                   limits if limits is not None else Limits.here(out),
                   allow_large=bool(getattr(args, "allow_large", False)))
    return {"stop": stop, "step": step, "steps_per_period": spp, "set": overrides, "out": out}


def check_couple_set(ssp: Any, overrides: Mapping[str, str]) -> None:
    """The ``--set COMPONENT.NAME=VALUE`` items of ``gear couple`` against the SSP (``None``:
    the default one): COMPONENT one of its components, NAME a settable variable of that
    component's FMU and VALUE one it accepts (:func:`gearsim.settings.check_value`). An SSP
    that cannot be read is left to the run's own message."""
    import io
    import zipfile

    from fmpy import read_model_description
    from lxml import etree

    from .paths import DEFAULT_SSP

    path = pathlib.Path(ssp) if ssp is not None else DEFAULT_SSP
    ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription"}
    try:
        with zipfile.ZipFile(path) as z:
            root = etree.fromstring(z.read("SystemStructure.ssd"))
    except (OSError, KeyError, zipfile.BadZipFile, etree.XMLSyntaxError):
        return
    components = {c.get("name"): c.get("source")
                  for c in root.findall("ssd:System/ssd:Elements/ssd:Component", ns)}
    system = types.SimpleNamespace(components=components)
    models: dict[str, Any] = {}
    typed: dict[str, dict[str, Any]] = {}
    for name, value in overrides.items():
        comp, _, var_name = name.partition(".")
        subject = f"--set {name}"
        if comp not in system.components:
            raise UsageError("--set", name, "COMPONENT.NAME with COMPONENT one of "
                                            f"{', '.join(system.components)}")
        if comp not in models:
            try:
                with zipfile.ZipFile(path) as z:
                    models[comp] = read_model_description(io.BytesIO(
                        z.read(system.components[comp])))
            except Exception:  # noqa: BLE001 - an FMU the run reports on itself
                return
        md = models[comp]
        try:
            var = find_variable(md, var_name, "--set", to_set=True)
        except UsageError as e:
            raise UsageError("--set", name, f"{e.allowed}; {comp} has no variable "
                                            f"{var_name!r}") from None
        typed.setdefault(comp, {})[var_name] = check_value(md, var, value, subject)
    # The FMUs' own checks (exclusive bounds, combinations): one throwaway instance of each
    # component given values, from a copy of its FMU in a temporary folder.
    import tempfile

    for comp, values in typed.items():
        with tempfile.TemporaryDirectory(prefix="gearsim-check-") as tmp:
            fmu = pathlib.Path(tmp) / f"{comp}.fmu"
            with zipfile.ZipFile(path) as z:
                fmu.write_bytes(z.read(system.components[comp]))  # atomic: a throwaway copy
            check_instance(fmu, [values], md=models[comp], instance_name=f"validate-{comp}",
                           subjects={n: f"--set {comp}.{n}" for n in values},
                           given={n: overrides[f"{comp}.{n}"] for n in values})


def check_ssp_args(args, *, fmu_path: Any = None, limits: Limits | None = None
                   ) -> dict[str, Any]:
    """Every input of ``gear ssp``: the output file, the run-up's times and ω (finite; ω > 0;
    ramp start ≤ ramp end ≤ stop), the ``--gear NAME=VALUE`` items against CombiningGear's
    model description when its FMU is built."""
    out = check_file_destination(args.out)
    for opt in ("omega_start", "omega_end"):
        value = getattr(args, opt, None)
        if value is not None:
            check_real("--" + opt.replace("_", "-"), value)
    for opt in ("t_ramp_start", "t_ramp_end"):
        value = getattr(args, opt, None)
        if value is not None:
            check_real("--" + opt.replace("_", "-"), value, low=0.0, low_open=False)
    if getattr(args, "stop", None) is not None:
        check_real("--stop", args.stop)
    gear: dict[str, str] = {}
    for item in getattr(args, "gear", None) or []:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError("--gear", item, "NAME=VALUE, e.g. En=0.5")
        gear[name.strip()] = value.strip()
    if gear:
        from .paths import FMU_DIR

        fmu = FMU_DIR / "CombiningGear.fmu"
        if fmu.is_file():
            check_settings(read_description(fmu), gear, option="--gear")
    return {"out": out, "gear": gear}


def check_paper_args(args, *, fmu_path: Any = None, limits: Limits | None = None
                     ) -> dict[str, Any]:
    """``gear paper``: the FMU and the output folder (the presets' own values are fixed)."""
    if getattr(args, "list", False):
        return {}
    from .fmu import resolve_fmu

    try:
        path = resolve_fmu(args.fmu)
    except FileNotFoundError as e:
        raise UsageError("--fmu", args.fmu, f"CombiningGear, SpurGearPair or an existing .fmu "
                                            f"({one_line(str(e))})") from None
    md = read_description(path, "--fmu")
    out = check_destination(args.out, "paper")
    return {"md": md, "out": out}


def check_report_args(args, *, fmu_path: Any = None, limits: Limits | None = None
                      ) -> dict[str, Any]:
    """``gear report DIR``: an existing, writable results folder."""
    text = os.fspath(args.out) if isinstance(args.out, os.PathLike) else str(args.out or "")
    if not text.strip():
        raise UsageError("DIR", text, "a results folder (not empty), e.g. out")
    path = pathlib.Path(text).expanduser()
    if not path.exists():
        raise UsageError("DIR", text, "an existing results folder (no such folder)")
    if not path.is_dir():
        raise UsageError("DIR", text, "a results folder; this is a file")
    if not os.access(path, os.W_OK | os.X_OK):
        raise UsageError("DIR", text, "a writable folder (index.html goes there)")
    return {"out": path}


def _orbit_common(args, md, fmu_path) -> dict[str, Any]:
    """What ``gear orbit`` and ``gear continue`` share: settings, --start, --period,
    --transient, --tol, --max-iter."""
    vs = variables(md)
    if "state[1]" not in vs and not ("x" in vs and "x_rate" in vs):
        raise UsageError("FMU", getattr(args, "fmu", md.modelName),
                         "an FMU whose complete oscillatory state can be set and read "
                         f"(state[i]); this {md.modelName} exposes only some of its states")
    raw = dict(args.settings or {})
    settings = check_settings(md, raw)
    start = check_settings(md, dict(getattr(args, "start", None) or {}), option="--start")
    period = check_count("--period", args.period, low=1, high=4096)
    transient = check_count("--transient", args.transient, low=0, high=INT32_MAX)
    tol = check_real("--tol", args.tol)
    max_iter = check_count("--max-iter", args.max_iter, low=1, high=10000)
    return {"settings": settings, "start": start, "period": period, "transient": transient,
            "tol": tol, "max_iter": max_iter, "raw": raw}


def check_orbit_args(args, *, fmu_path: str | os.PathLike, limits: Limits | None = None
                     ) -> dict[str, Any]:
    """Every input of ``gear orbit`` before anything runs: the settings and start values
    against the model description and through the FMU's own checks, the counts and the
    tolerance, the output folder."""
    md = read_description(fmu_path)
    c = _orbit_common(args, md, fmu_path)
    out = check_destination(args.out, "orbit")
    check_instance(fmu_path, [{**_run_values(md, 0), **c["settings"], **c["start"]}], md=md,
                   given={**c["raw"], **dict(getattr(args, "start", None) or {})})
    return {"md": md, **c, "out": out}


def check_param_range(md, text: Any, option: str = "--param") -> tuple[str, float, float]:
    """``NAME:START:END`` of ``gear continue``: a Real parameter (or input) that can be set
    before initialization, two different finite values within its range."""
    parts = str(text).split(":")
    if len(parts) != 3 or not parts[0].strip():
        raise UsageError(option, text, "NAME:START:END, e.g. omega:0.8:1.2")
    name = parts[0].strip()
    var = find_variable(md, name, option, to_set=True)
    if var.type != "Real":
        raise UsageError(option, text, f"a Real parameter ({name} is {var.type})")
    lo = check_value(md, var, parts[1], f"{option} {name} START")
    hi = check_value(md, var, parts[2], f"{option} {name} END")
    if lo == hi:
        raise UsageError(option, text, "START and END different")
    return name, float(lo), float(hi)


def check_continue_args(args, *, fmu_path: str | os.PathLike, limits: Limits | None = None
                        ) -> dict[str, Any]:
    """Every input of ``gear continue`` before anything runs: as for ``orbit``, the parameter
    range (both ends through the FMU's own checks), the step sizes (0 < --min-step ≤ --step ≤
    --max-step), --max-steps, --max-period (≥ --period), --max-time, --sweep (a sweep's folder
    with its sweep.csv) and the output folder."""
    md = read_description(fmu_path)
    c = _orbit_common(args, md, fmu_path)
    name, lo, hi = check_param_range(md, args.param_range)
    width = abs(hi - lo)
    step = check_real("--step", args.step) if args.step is not None else width / 50
    max_step = check_real("--max-step", args.max_step) if args.max_step is not None \
        else max(width / 25, step)
    min_step = check_real("--min-step", args.min_step) if args.min_step is not None \
        else min(width * 1e-6, step)
    if not min_step <= step <= max_step:
        raise UsageError("--step", args.step if args.step is not None else show(step),
                         f"between --min-step ({min_step:g}) and --max-step ({max_step:g})")
    max_steps = check_count("--max-steps", args.max_steps, low=1, high=10**7)
    max_period = check_count("--max-period", args.max_period, low=c["period"], high=4096,
                             why="at least --period")
    max_time = check_real("--max-time", args.max_time) if args.max_time is not None else None
    sweep = None
    if getattr(args, "sweep", None) is not None:
        sweep = pathlib.Path(args.sweep)
        if not (sweep / "sweep.csv").is_file():
            raise UsageError("--sweep", args.sweep, "the folder of a completed sweep "
                                                    "(./scripts/gear sweep; no sweep.csv there)")
    out = check_destination(args.out, "continue")
    base = {**_run_values(md, 0), **c["settings"], **c["start"]}
    given = {**c["raw"], **dict(getattr(args, "start", None) or {})}
    for opt, v in (("START", lo), ("END", hi)):
        check_instance(fmu_path, [{**base, name: v}], md=md,
                       subjects={name: f"--param {name} {opt}"}, given={**given, name: v})
    return {"md": md, **c, "param": name, "lo": lo, "hi": hi, "step": step,
            "max_step": max_step, "min_step": min_step, "max_steps": max_steps,
            "max_period": max_period, "max_time": max_time, "sweep": sweep, "out": out}


def check_curves_args(args, *, fmu_path: Any = None, limits: Limits | None = None
                      ) -> dict[str, Any]:
    """Every input of ``gear curves``: --from a completed continuation (its meta.json, its
    FMU still there), --param2 NAME:END or NAME:LOW:HIGH (a Real parameter of that FMU other than the
    continued one, END in its range, through the FMU's own check), --steps, --types,
    --plane (a plane's folder over the same two parameters), --max-time, the output folder."""
    import json

    src = pathlib.Path(str(args.source))
    try:
        meta = json.loads((src / "meta.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        meta = None
    if not isinstance(meta, dict) or meta.get("command") != "continue" or \
            meta.get("status") != "complete":
        raise UsageError("--from", args.source, "the folder of a completed `gear continue` "
                                                "(its meta.json)")
    md = read_description(meta.get("fmu", ""), "--from (its FMU)")
    parts = str(args.param2).split(":")
    name = parts[0].strip()
    if len(parts) not in (2, 3) or not name:
        raise UsageError("--param2", args.param2, "NAME:END or NAME:LOW:HIGH, e.g. Fa:0.3")
    var = find_variable(md, name, "--param2", to_set=True)
    if var.type != "Real" or name == meta.get("param"):
        raise UsageError("--param2", args.param2, f"a Real parameter other than the "
                                                  f"continued {meta.get('param')}")
    ends = [check_value(md, var, t, f"--param2 {name} END") for t in parts[1:]]
    steps = check_count("--steps", args.steps, low=1, high=100000)
    types = tuple(t.strip() for t in str(args.types).split(","))
    if not types or any(t not in ("PD", "fold") for t in types):
        raise UsageError("--types", args.types, "PD, fold or PD,fold")
    if getattr(args, "max_time", None) is not None:
        check_real("--max-time", args.max_time)
    plane = getattr(args, "plane", None)
    if plane is not None:
        pl = pathlib.Path(plane)
        if not (pl / "plane.nc").is_file():
            raise UsageError("--plane", plane, "the folder of a completed plane (plane.nc)")
    out = check_destination(args.out, "curves")
    for end in ends:
        check_instance(meta["fmu"], [{**meta.get("settings", {}), name: end}], md=md,
                       subjects={name: f"--param2 {name} END"})
    return {"md": md, "param2": name, "ends": ends, "steps": steps, "types": types, "out": out}


#: The commands whose command line :func:`check_command` checks, and how.
COMMAND_CHECKS: dict[str, Callable[..., dict[str, Any]]] = {
    "plane": check_plane_args,
    "basins": check_basins_args,
    "sweep": _check_sweep_command,
    "couple": check_couple_args,
    "ssp": check_ssp_args,
    "paper": check_paper_args,
    "report": check_report_args,
    "orbit": check_orbit_args,
    "continue": check_continue_args,
    "curves": check_curves_args,
}


def check_command(args, fmu_path: str | os.PathLike | None = None,
                  prog: str = "gear") -> dict[str, Any] | None:
    """The validation step of the command line: the checks of ``args.command`` (see
    :data:`COMMAND_CHECKS`), a refusal printed as one line with exit code 2 before anything
    runs. Returns the checked values (None for a command without checks here)."""
    check = COMMAND_CHECKS.get(getattr(args, "command", None))
    if check is None:
        return None
    with usage_errors(f"{prog} {args.command}"):
        return check(args, fmu_path=fmu_path)
