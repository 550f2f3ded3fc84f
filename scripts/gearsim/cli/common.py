"""Conventions shared by the subcommands (helpers for their ``register`` functions):

- the FMU argument: ``CombiningGear``, ``SpurGearPair`` (→ ``target/fmu/<name>.fmu``, built by
  ``./scripts/package`` if missing) or the path of any ``.fmu``;
- ``--set NAME=VALUE ...`` by FMI name, repeatable (``--set En=0.28 xi=0.02 --set b=0.1``); the
  values are converted with the variables' types from the model description and checked before
  anything runs (:func:`gearsim.settings.check_settings`); they are applied before
  initialization at every reset;
- ``--observe VAR`` (default ``delta13``; its rate is ``VAR_rate``).
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import tempfile
import time
import traceback
from typing import Any, Sequence

from ..settings import parse_settings
from ..validate import format_bytes
from .stops import STOP_GRACE_S, Stopped, stop_signals  # noqa: F401 - the subcommands' API

__all__ = ["add_fmu_arguments", "SetAction", "fmu_spec", "checked_settings", "stop_signals",
           "describe_os_error", "internal_error"]


class _SetAction(argparse.Action):
    """``--set NAME=VALUE ...``: accumulates into a dict (later wins)."""

    def __call__(self, parser, namespace, values, option_string=None):
        d = dict(getattr(namespace, self.dest, None) or {})
        try:
            d.update(parse_settings(values))
        except ValueError as e:
            parser.error(str(e))
        setattr(namespace, self.dest, d)


#: ``NAME=VALUE ...`` options accumulating into a dict (``--set``, ``--start``).
SetAction = _SetAction


def add_fmu_arguments(p: argparse.ArgumentParser, *, observe: bool = True) -> None:
    """The FMU positional, ``--set`` and (unless ``observe`` is false) ``--observe``
    (shared by sweep, plane, …)."""
    p.add_argument("fmu", metavar="FMU",
                   help="CombiningGear, SpurGearPair (target/fmu/<name>.fmu) or a path to a .fmu")
    p.add_argument("--set", dest="settings", nargs="+", action=_SetAction, default={},
                   metavar="NAME=VALUE",
                   help="set FMU variables by FMI name before initialization (repeatable)")
    if not observe:
        return
    p.add_argument("--observe", default="delta13", metavar="VAR",
                   help="observed variable, its rate is VAR_rate (default: delta13, or the "
                        "FMU's first recorded variable if it has no delta13, e.g. x)")


def fmu_spec(text: str):
    """The FMU file for the FMU argument (see :func:`gearsim.fmu.resolve_fmu`)."""
    from ..fmu import resolve_fmu

    return resolve_fmu(text)


def checked_settings(fmu_path, settings: dict[str, Any] | Sequence[Any],
                     extra_names: Sequence[str | None] = ()) -> dict:
    """:func:`gearsim.settings.check_settings` against the FMU's model description; a refusal
    exits with ``gear: <why>``."""
    from ..fmu import model_description
    from ..settings import check_settings

    return check_settings(model_description(fmu_path), settings, extra_names)


def describe_os_error(e: OSError, checked: dict) -> str:
    """One line for a failed file or network operation at run time: a full disk (with the
    run's estimated size), a read-only file system, missing permission, …"""
    where = e.filename or (checked.get("out") if checked else None) or "the output folder"
    est = checked.get("estimate") if checked else None
    if e.errno == errno.ENOSPC or e.errno == getattr(errno, "EDQUOT", -1):
        needed = f" (needed about {format_bytes(est.disk)})" if est is not None else ""
        return f"no space left on {where}{needed}"
    if e.errno == errno.EROFS:
        return f"{where}: read-only file system; choose another --out"
    if e.errno in (errno.EACCES, errno.EPERM):
        return f"{where}: permission denied; choose another --out"
    if e.errno == errno.EEXIST or e.errno == errno.ENOTDIR:
        return f"{where}: {e.strerror} (an existing file where a folder is needed)"
    if isinstance(e, (ConnectionError, TimeoutError)) or e.errno in (
            errno.ECONNREFUSED, errno.ETIMEDOUT, errno.EHOSTUNREACH):
        return f"connection failed: {e.strerror or e}"
    return f"{where}: {e.strerror or e}"


def internal_error(e: BaseException, argv: Sequence[str] | None) -> str:
    """Write the traceback of an unexpected error to a log file; the one-line summary with its
    path."""
    text = "".join(traceback.format_exception(type(e), e, e.__traceback__))
    first = " ".join(str(e).split())[:200] or type(e).__name__
    try:
        fd, log = tempfile.mkstemp(prefix=f"gear-error-{time.strftime('%Y%m%d-%H%M%S')}-",
                                   suffix=".log")
        with os.fdopen(fd, "w") as f:
            f.write(f"argv: {list(sys.argv if argv is None else argv)}\n\n{text}")
    except OSError:
        return f"internal error: {type(e).__name__}: {first} (no log written)"
    return f"internal error: {type(e).__name__}: {first} (traceback in {log})"
