"""Settings of FMU variables by FMI name, shared by every command and the notebook API:
``NAME=VALUE`` texts parsed (:func:`parse_settings`), values converted to the variables' FMI
types (:func:`parse_value`) and checked against the model description before anything runs
(:func:`check_settings`, :func:`check_value`).

A refused value is a :class:`UsageError`, one line ``"subject: value: allowed"`` naming the
option or variable, the value as given and what is allowed (:mod:`gearsim.validate` turns it
into the command's exit status 2).

Pure Python: importing this module loads neither numpy nor fmpy.
"""

from __future__ import annotations

import difflib
import math
import numbers
import os
import weakref
from typing import Any, Iterable, Mapping, Sequence

__all__ = ["UsageError", "SettingsError", "show", "one_line", "parse_settings", "parse_value",
           "variables", "find_variable", "settable", "tunable", "kind", "bounds", "describe",
           "whole", "subject_of", "check_value", "check_settings", "TRUE_WORDS", "FALSE_WORDS",
           "INT32_MIN", "INT32_MAX"]

#: The range of an FMI 2.0 Integer (a C ``int``).
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

#: Boolean spellings accepted in settings (case-insensitive).
TRUE_WORDS = ("true", "1", "yes", "on")
FALSE_WORDS = ("false", "0", "no", "off")


def one_line(text: str) -> str:
    return " ".join(str(text).split()) if ("\n" in str(text) or "\r" in str(text)) else str(text)


def show(value: Any) -> str:
    """``value`` as the user typed it: a text unchanged (``""`` when empty or blank), a number
    in Python's shortest form (``nan``, ``inf``, ``0.5``; a whole float without ``.0``, as
    typed: ``-1``), a Boolean as ``true``/``false``."""
    if isinstance(value, str):
        return value if value.strip() else f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        x = float(value)
        return str(int(x)) if x.is_integer() and abs(x) < 1e16 else repr(x)
    if isinstance(value, os.PathLike):
        return show(os.fspath(value))
    return str(value)


class UsageError(ValueError):
    """A refused input: ``UsageError(subject, value, allowed)``.

    ``subject``: the option or variable (``--eps1``, ``--set m1``, ``--x``); ``value``: what was
    given (shown by :func:`show`); ``allowed``: what would be accepted. ``str()`` is one line,
    ``"subject: value: allowed"``.
    """

    def __init__(self, subject: str, value: Any, allowed: str) -> None:
        self.subject = one_line(subject)
        self.value = value
        self.allowed = one_line(allowed)
        super().__init__(str(self))

    def __str__(self) -> str:
        return f"{self.subject}: {one_line(show(self.value))}: {self.allowed}"



#: The name older callers catch: every settings refusal is a :class:`UsageError`.
SettingsError = UsageError


def parse_settings(items: Iterable[str] | None) -> dict[str, str]:
    """``["En=0.28", "xi=0.02"]`` → ``{"En": "0.28", "xi": "0.02"}`` (later items win; values
    still text, converted by :func:`check_settings`)."""
    out: dict[str, str] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise UsageError("--set", item, "NAME=VALUE")
        out[name.strip()] = value.strip()
    return out


def parse_value(text: Any, vtype: str) -> Any:
    """``text`` (a number, bool or its text) converted for a variable of FMI type ``vtype``."""
    if vtype == "Real":
        return float(text)
    if vtype in ("Integer", "Enumeration"):
        if isinstance(text, str):
            f = float(text)
            if f != int(f):
                raise ValueError(f"{text!r} is not an integer")
            return int(f)
        return int(text)
    if vtype == "Boolean":
        if isinstance(text, str):
            t = text.strip().lower()
            if t in TRUE_WORDS:
                return True
            if t in FALSE_WORDS:
                return False
            raise ValueError(f"{text!r} is not a Boolean (true/false, 1/0, yes/no, on/off)")
        return bool(text)
    if vtype == "String":
        return str(text)
    raise ValueError(f"cannot set a variable of type {vtype}")


def variables(md) -> dict[str, Any]:
    """``{name: ModelVariable}`` of a model description (made once per description and
    variable list: CombiningGear has 5 781 variables and a plane's checks ask 17 times)."""
    listed = md.modelVariables
    try:
        made = _BY_NAME.get(md)
    except TypeError:  # a description that cannot be weakly referenced
        made = None
    if made is not None and made[0] is listed and made[1] == len(listed):
        return made[2]
    table = {v.name: v for v in listed}
    try:
        _BY_NAME[md] = (listed, len(listed), table)
    except TypeError:
        pass
    return table


#: The tables :func:`variables` made, per description (dropped with it).
_BY_NAME: "weakref.WeakKeyDictionary[Any, tuple[list, int, dict[str, Any]]]" = \
    weakref.WeakKeyDictionary()


def find_variable(md, name: str, subject: str, *, to_set: bool = False):
    """The variable ``name`` of ``md``; refused with close matches when it has none (only
    settable ones when ``to_set``)."""
    vs = variables(md)
    var = vs.get(name)
    if var is None:
        pool = [n for n, v in vs.items() if settable(v)] if to_set else list(vs)
        near = difflib.get_close_matches(name, pool, n=3)
        hint = f" (did you mean {', '.join(near)}?)" if near else ""
        raise UsageError(subject, name, f"a variable of {md.modelName}{hint}")
    return var


def settable(var) -> bool:
    """True if ``var`` can be set before initialization: a (fixed or tunable) parameter, an
    input, or a variable with a start value (``initial`` exact or approx)."""
    if var.variability == "constant":
        return False
    if var.causality in ("parameter", "input"):
        return True
    if var.causality in ("calculatedParameter", "independent"):
        return False
    return var.initial in ("exact", "approx") or (var.initial is None and var.start is not None)


def tunable(var) -> bool:
    """True if ``var`` can change between communication steps (a tunable parameter or input)."""
    return var.causality == "input" or (var.causality == "parameter"
                                        and var.variability == "tunable")


def kind(var) -> str:
    if var.causality == "calculatedParameter":
        return "a calculated parameter (computed by the FMU)"
    if var.variability == "constant":
        return "a constant"
    if var.causality == "independent":
        return "the independent variable (time)"
    return f"an {var.causality} computed by the FMU (no start value)" \
        if var.causality == "output" else f"a {var.causality} variable computed by the FMU"


def bounds(md, var) -> tuple[str | None, str | None]:
    """The inclusive (min, max) texts of ``var``, from the variable or its declared type."""
    lo, hi = var.min, var.max
    dt = var.declaredType
    if dt is not None:
        lo = lo if lo is not None else getattr(dt, "min", None)
        hi = hi if hi is not None else getattr(dt, "max", None)
    return lo, hi


def range_text(lo: str | None, hi: str | None) -> str:
    if lo is not None and hi is not None:
        return f"in [{lo}, {hi}]"
    if lo is not None:
        return f"≥ {lo}"
    if hi is not None:
        return f"≤ {hi}"
    return ""


def describe(md, var) -> str:
    """What ``var`` accepts, e.g. ``an Integer in [1, 100000]``, ``a finite Real ≥ 0``,
    ``a Boolean (true/false, 1/0)``."""
    lo, hi = bounds(md, var)
    if var.type == "Real":
        rng = range_text(lo, hi)
        return f"a finite Real {rng}".rstrip()
    if var.type in ("Integer", "Enumeration"):
        lo = lo if lo is not None else str(INT32_MIN)
        hi = hi if hi is not None else str(INT32_MAX)
        return f"an {var.type} in [{lo}, {hi}]"
    if var.type == "Boolean":
        return "a Boolean (true/false, 1/0, yes/no, on/off)"
    return f"a {var.type}"


def whole(value: Any) -> int | None:
    """``value`` as an int if it is a whole number (text or number), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        text = value.strip()
        try:
            return int(text, 10)
        except ValueError:
            pass
        try:
            f = float(text)
        except ValueError:
            return None
        return int(f) if math.isfinite(f) and f.is_integer() else None
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        f = float(value)
        return int(f) if math.isfinite(f) and f.is_integer() else None
    return None


def _boolean(value: Any) -> bool | None:
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        t = value.strip().lower()
        return True if t in TRUE_WORDS else False if t in FALSE_WORDS else None
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        f = float(value)
        return True if f == 1 else False if f == 0 else None
    if type(value).__name__ == "bool_":  # numpy's Boolean scalar
        return bool(value)
    return None


def check_value(md, var, value: Any, subject: str, *, role: str = "set") -> Any:
    """``value`` converted to the type of ``var`` and checked against the model description
    (the variable can be set before initialization, type, 32-bit range, Boolean spelling,
    finite, inclusive min/max); refused as one :class:`UsageError` naming ``subject``.

    ``role`` says what the value is for in the message (``set``, ``swept``, ``an axis``)."""
    if not settable(var):
        raise UsageError(subject, value,
                         f"{var.name} cannot be {'set' if role == 'set' else role}: it is "
                         f"{kind(var)}; settable are parameters, inputs and start values")
    lo, hi = bounds(md, var)
    allowed = describe(md, var)
    if var.type == "Real":
        if isinstance(value, bool):
            raise UsageError(subject, value, allowed)
        try:
            x = float(value.strip()) if isinstance(value, str) else float(value)
        except (TypeError, ValueError):
            raise UsageError(subject, value, allowed) from None
        if not math.isfinite(x):
            raise UsageError(subject, value, allowed)
        if (lo is not None and x < float(lo)) or (hi is not None and x > float(hi)):
            raise UsageError(subject, value, allowed)
        return x
    if var.type in ("Integer", "Enumeration"):
        i = whole(value)
        if i is None:
            raise UsageError(subject, value, f"{allowed} (a whole number)")
        if not INT32_MIN <= i <= INT32_MAX:
            raise UsageError(subject, value, f"{allowed} (an FMI Integer has 32 bits)")
        if (lo is not None and i < int(lo)) or (hi is not None and i > int(hi)):
            raise UsageError(subject, value, allowed)
        items = getattr(var.declaredType, "items", None) if var.type == "Enumeration" else None
        if items:
            values = [int(it.value) for it in items]
            if i not in values:
                names = ", ".join(f"{it.value} ({it.name})" for it in items)
                raise UsageError(subject, value, f"one of {names}")
        return i
    if var.type == "Boolean":
        b = _boolean(value)
        if b is None:
            raise UsageError(subject, value, allowed)
        return b
    if var.type == "String":
        if not isinstance(value, str):
            raise UsageError(subject, value, "a String")
        return value
    raise UsageError(subject, value, f"{var.name} has type {var.type}, which cannot be set")


def subject_of(option: str, name: str) -> str:
    """What a refusal of the variable ``name`` given through ``option`` names:
    ``"--set m1"`` (``option=""``, the notebook API: just ``"m1"``)."""
    return f"{option} {name}" if option else name


def check_settings(md, settings: Mapping[str, Any] | Sequence[Any] | None,
                   extra_names: Sequence[str | None] = (), *,
                   option: str = "--set") -> dict[str, Any]:
    """The one check of settings, used by every command, the notebook API and
    :mod:`gearsim.validate`: ``settings`` (a dict ``{name: value}``, values as text or numbers;
    or a list of ``NAME=VALUE`` texts or lists of them) checked by :func:`check_value` against
    the model description ``md`` (fmpy's ``read_model_description``) and converted to their
    variables' types; the names ``extra_names`` (e.g. the swept parameter, the observed
    variable) must exist too. Subjects read ``"<option> <name>"`` (``option=""`` for the
    notebook API: just the name). Raises :class:`UsageError`."""
    if settings is None:
        settings = {}
    if not isinstance(settings, Mapping):
        if isinstance(settings, (str, bytes)) or not isinstance(settings, Iterable):
            raise UsageError(option or "settings", settings,
                             "a mapping of variable names to values")
        flat = [x for item in settings for x in ([item] if isinstance(item, str) else item)]
        settings = parse_settings(flat)
    out: dict[str, Any] = {}
    for name, value in settings.items():
        if not isinstance(name, str) or not name.strip():
            raise UsageError(option or "settings", f"{name}={value}", "NAME=VALUE with a name")
        var = find_variable(md, name, option or "variable", to_set=True)
        out[name] = check_value(md, var, value, subject_of(option, str(name)))
    for name in extra_names:
        if name:
            find_variable(md, name, "variable")
    return out
