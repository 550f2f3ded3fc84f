"""One co-simulation FMU driven through fmpy, in mesh periods.

:class:`GearFMU` loads an FMI 2.0 co-simulation FMU once (extracted once per process), holds one
``FMU2Slave`` instance and drives it in whole *mesh periods* (the FMU's calculated parameter
``mesh_period`` [s]), so that every communication point lies on the Poincaré section
φ ≡ 0 (mod 2π) of the mesh phase. It knows no physics; the conventions it relies on are the ones
CombiningGear and SpurGearPair share (README "The FMU's contract"):

- ``mesh_period`` [s]: one period of the mesh excitation at the current ω (recomputed when a
  tunable ω changes);
- the observed variable ``VAR`` (default ``delta13``) and its rate ``VAR_rate``;
- optionally a Poincaré recorder: Boolean parameter ``record_poincare``; after each ``doStep``
  the Integer output ``poincare_count`` and, for each recorded variable X, the outputs
  ``poincare_X[k]`` (k = 1..K, K = 128 for our FMUs), the last ≤ K samples of that step, oldest
  first. One ``doStep`` of N ≤ K periods and one ``getReal`` of (columns·N) values then replace N
  round trips;
- optionally an FMU-internal largest Lyapunov exponent: Integer parameter ``lyapunov`` (0 off,
  1 two trajectories, 2 variational) and outputs ``lyapunov_sum``, ``lyapunov_time``; λ₁ over a
  window is Δ``lyapunov_sum`` / Δ``lyapunov_time`` (per unit of the FMU's dimensionless time τ).

Time bookkeeping: the communication point is ``t = t₀ + n·T`` with ``n`` an integer count of
periods since ``t₀`` and ``T`` the current mesh period, recomputed from the count (never
accumulated). When a :meth:`GearFMU.set` changes ``mesh_period`` (a tunable ω), the count
restarts from the current time with the new period (``t₀ ← t``, ``n ← 0``), so samples stay on
φ ≡ 0 since the mesh phase is an integrated state that does not jump.

Errors: a refused call raises :class:`FMUError`, a subclass of ``fmpy.fmi1.FMICallException``
whose text ends with the FMU's own log message (naming the variable and its range). A diverging
``doStep`` leaves the instance in the FMI Error state; :meth:`GearFMU.reset` recovers from any
state.
"""

from __future__ import annotations

import atexit
import gc
import hashlib
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import threading
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime

from . import atomic
from .fmilog import fmi_log
from .paths import FMU_DIR, KNOWN_FMUS, PACKAGE_SCRIPT, REPO_ROOT
from .settings import parse_value

__all__ = [
    "FMUError",
    "GearFMU",
    "resolve_fmu",
    "file_sha256",
    "local_fmu",
    "model_description",
    "extracted",
    "remove_extracted",
    "remove_stale_extracted",
]

#: The observed variable unless told otherwise (CombiningGear's Δ13).
DEFAULT_OBSERVE = "delta13"

#: Periods per doStep when the FMU has no recorder (any chunk works; samples are not read).
DEFAULT_CHUNK = 128


# ------------------------------------------------------------------------------------------------
# Locating and extracting FMUs
# ------------------------------------------------------------------------------------------------


def resolve_fmu(spec: str | os.PathLike, *, build: bool = True) -> pathlib.Path:
    """The FMU file named by ``spec``.

    ``spec`` is ``CombiningGear`` or ``SpurGearPair`` (→ ``target/fmu/<name>.fmu`` of this
    repository; ``./scripts/package`` is run first when it is missing and ``build`` is true) or
    the path of any ``.fmu`` file.
    """
    text = os.fspath(spec)
    if text in KNOWN_FMUS:
        path = FMU_DIR / f"{text}.fmu"
        if not path.is_file() and build:
            print(f"gearsim: {path} missing, running ./scripts/package", file=sys.stderr)
            subprocess.run([str(PACKAGE_SCRIPT)], cwd=REPO_ROOT, check=True)
        if not path.is_file():
            raise FileNotFoundError(f"{path} not found (./scripts/package builds it)")
        return path
    path = pathlib.Path(text)
    if not path.is_file():
        raise FileNotFoundError(
            f"{text}: no such FMU file (give a path to a .fmu or one of {', '.join(KNOWN_FMUS)})"
        )
    return path.resolve()


_SHA256: dict[tuple[str, int, int], str] = {}


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, as hex (computed once per process while the file's
    path, size and modification time stay the same)."""
    path = pathlib.Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    digest = _SHA256.get(key)
    if digest is None:
        digest = _SHA256[key] = hashlib.sha256(path.read_bytes()).hexdigest()
    return digest


def local_fmu(path: str | os.PathLike, sha256: str, blob: bytes | None) -> str:
    """The FMU with content hash ``sha256`` on this machine: ``path`` when it holds that file,
    else ``blob`` (the FMU's bytes, e.g. sent to the workers of a remote cluster) written once to
    a temporary file named by its hash. FileNotFoundError when neither is there."""
    path = pathlib.Path(path)
    if path.is_file() and file_sha256(path) == sha256:
        return str(path)
    if blob is None:
        why = "changed since the run started" if path.is_file() else "not found"
        raise FileNotFoundError(f"{path} {why} on {os.uname().nodename} (and no FMU bytes "
                                "were sent)")
    local = pathlib.Path(tempfile.gettempdir()) / f"gearsim-{sha256[:20]}.fmu"
    if not local.is_file():
        atomic.write_bytes(local, blob)
    return str(local)


_EXTRACT_LOCK = threading.Lock()
_DESCRIPTIONS: dict[tuple[str, int, int], Any] = {}


def model_description(path: str | os.PathLike):
    """fmpy's ``read_model_description`` of the FMU file ``path``, parsed and validated once
    per process (keyed by path, size and mtime, as :func:`extracted`): the command line, the
    validation step and :class:`GearFMU` share it (CombiningGear's description is 2 MB of
    XML with 5 781 variables: 0.16–0.23 s to parse here, 0.08–0.10 s from the cache of
    :func:`read_description_cached`). Callers must not change the object."""
    path = pathlib.Path(path)
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    with _EXTRACT_LOCK:
        md = _DESCRIPTIONS.get(key)
    if md is None:
        md = read_description_cached(path)
        with _EXTRACT_LOCK:
            md = _DESCRIPTIONS.setdefault(key, md)
    return md


def read_description_cached(path: str | os.PathLike):
    """fmpy's ``read_model_description`` of ``path`` (validated), or the same object as it
    was pickled after an earlier parse of the same ``modelDescription.xml`` by the same fmpy
    and Python (the key: their versions, the SHA-256 of the XML and the entry's format) in the
    user's cache folder (:func:`cache_dir`). The entry is pickled by columns
    (:mod:`gearsim.columns`): 0.054–0.062 s to load CombiningGear's on a 2 GHz Zen, against
    0.145–0.155 s as a plain pickle and 0.16–0.23 s to parse on a faster machine (0.08–0.10 s
    there as a plain pickle). A description the columns do not support is pickled plainly. A
    cache entry that does not load is parsed again and rewritten; without a usable cache
    folder every call parses."""
    import pickle
    import zipfile

    import fmpy

    from . import columns

    # The parse makes some 40 000 objects, none of them garbage: collecting meanwhile only
    # walks them again (a tenth of the parse's time).
    collecting = gc.isenabled()
    gc.disable()
    try:
        folder = cache_dir()
        entry = None
        if folder is not None:
            try:
                with zipfile.ZipFile(path) as zf:
                    xml = zf.read("modelDescription.xml")
            except (OSError, KeyError, zipfile.BadZipFile):
                xml = None  # the parse says why
            if xml is not None:
                key = hashlib.sha256(
                    f"fmpy {fmpy.__version__} python {sys.version_info[:2]} pickle "
                    f"{pickle.HIGHEST_PROTOCOL} {columns.FORMAT}\n".encode()
                    + xml).hexdigest()[:32]
                entry = folder / f"description-{key}.pickle"
                try:
                    data = entry.read_bytes()
                    try:
                        md = columns.loads(data)
                    except ValueError:  # pickled plainly (the columns refused it)
                        md = pickle.loads(data)
                    if type(md).__name__ == "ModelDescription":
                        return md
                except Exception:  # noqa: BLE001 - missing, partial or stale: parse again
                    pass
        md = read_model_description(str(path))
        if entry is not None:
            try:
                try:
                    data = columns.dumps(md)
                except TypeError:  # a value the columns do not support
                    data = pickle.dumps(md, protocol=pickle.HIGHEST_PROTOCOL)
                atomic.write_bytes(entry, data)
                _trim_cache(folder, "description-*.pickle", CACHED_DESCRIPTIONS)
            except Exception:  # noqa: BLE001 - a cache that cannot be written is not used
                pass
        return md
    finally:
        if collecting:
            gc.enable()


#: How many parsed descriptions :func:`read_description_cached` keeps (2.3 MB each for
#: CombiningGear); the least recently written go first.
CACHED_DESCRIPTIONS = 8


def cache_dir() -> pathlib.Path | None:
    """The harness's cache folder: ``$GEARSIM_CACHE``, else ``$XDG_CACHE_HOME/gearsim``, else
    ``~/.cache/gearsim`` (created, readable by its owner only); None with
    ``GEARSIM_CACHE=0`` (or off, no, false), when it cannot be created, or when it is not
    the user's own (another owner, or writable by group or others: a pickle from there is
    not loaded)."""
    raw = os.environ.get("GEARSIM_CACHE")
    if raw is not None and raw.strip().lower() in ("0", "off", "no", "false"):
        return None
    if raw and raw.strip():
        folder = pathlib.Path(raw).expanduser()
    else:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"),
                                                                ".cache")
        folder = pathlib.Path(base) / "gearsim"
    try:
        folder.mkdir(mode=0o700, parents=True, exist_ok=True)
        st = folder.stat()
    except OSError:
        return None
    if hasattr(os, "getuid") and (st.st_uid != os.getuid() or st.st_mode & 0o022):
        return None
    return folder


def _trim_cache(folder: pathlib.Path, pattern: str, keep: int) -> None:
    """Remove all but the ``keep`` most recently written files ``pattern`` of ``folder``."""
    entries = []
    for f in folder.glob(pattern):
        try:
            entries.append((f.stat().st_mtime_ns, f))
        except OSError:
            pass
    for _, f in sorted(entries, reverse=True)[keep:]:
        try:
            f.unlink()
        except OSError:
            pass


_EXTRACTED: dict[tuple[str, int, int], str] = {}


def extracted(path: pathlib.Path) -> str:
    """``path`` extracted once per process (keyed by path, size and mtime); removed at exit."""
    st = path.stat()
    key = (str(path.resolve()), st.st_size, st.st_mtime_ns)
    with _EXTRACT_LOCK:
        where = _EXTRACTED.get(key)
        if where is None or not os.path.isdir(where):
            if not _EXTRACTED:
                remove_stale_extracted()
            # Named by this process, so that a run killed before its exit handlers ran is
            # cleaned up by the next one (remove_stale_extracted).
            where = extract(str(path), unzipdir=tempfile.mkdtemp(
                prefix=f"{_EXTRACT_PREFIX}{os.getpid()}-"), include=_needed_here)
            _EXTRACTED[key] = where
            atexit.register(shutil.rmtree, where, True)
        return where


_EXTRACT_PREFIX = "gearsim-fmu-"


def _needed_here(name: str) -> bool:
    """The members of an FMU archive an instance on this platform uses: everything but the
    documentation and the binaries of other platforms (CombiningGear's win64 DLL and its
    documentation are 7.2 of its 14 MB, extracted)."""
    from fmpy import platform

    if name.startswith("documentation/"):
        return False
    parts = name.split("/")
    return not (parts[0] == "binaries" and len(parts) > 2 and parts[1] != platform)


def remove_stale_extracted() -> list[str]:
    """Remove the extracted FMUs (``gearsim-fmu-PID-*`` in the temporary folder) of processes
    that are gone, e.g. dask workers killed with their client; returns them."""
    removed = []
    base = pathlib.Path(tempfile.gettempdir())
    try:
        entries = list(base.glob(f"{_EXTRACT_PREFIX}*-*"))
    except OSError:
        return removed
    for p in entries:
        pid = p.name[len(_EXTRACT_PREFIX):].split("-", 1)[0]
        if p.is_dir() and pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(p, ignore_errors=True)
            removed.append(str(p))
    return removed


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_extracted() -> None:
    """Remove every FMU this process extracted (as at exit; for a process that must leave
    without running its exit handlers)."""
    for where in list(_EXTRACTED.values()):
        shutil.rmtree(where, ignore_errors=True)


class FMUError(FMICallException):
    """A refused or failed FMI call; ``str()`` ends with the FMU's log message (if any).

    Attributes: ``function`` (FMI function name), ``status`` (fmi2Status), ``fmu_message``
    (what the FMU logged), ``time`` [s] (communication point of the failing call, if a step).
    """

    def __init__(self, function: str, status: int, fmu_message: str = "", time: float | None = None):
        super().__init__(function, status)
        self.fmu_message = fmu_message
        self.time = time
        text = self.args[0].rstrip(".")
        if time is not None:
            text += f" at t = {time:.9g} s"
        if fmu_message:
            text += f": {fmu_message}"
        self.args = (text,)


# ------------------------------------------------------------------------------------------------
# GearFMU
# ------------------------------------------------------------------------------------------------


class GearFMU:
    """One FMU2Slave instance of a gear FMU, driven in whole mesh periods.

    ``GearFMU(path, instance_name="gear", lyapunov=0, observe="delta13")``

    - ``path``: a ``.fmu`` file, or ``CombiningGear`` / ``SpurGearPair`` (see :func:`resolve_fmu`);
    - ``lyapunov``: value of the FMU's fixed Integer parameter ``lyapunov`` set at every
      :meth:`reset` (0 off, 1 two-trajectory, 2 variational; ignored if the FMU has none);
    - ``observe``: the observed variable VAR; :meth:`poincare` returns VAR and ``VAR_rate``
      first, then the other recorded columns (:attr:`columns`). ``None``, or the default
      ``delta13`` on an FMU that has no such variable, observes the FMU's first recorded
      variable (SpurGearPair: ``x``); :attr:`observe` says which.

    Life cycle: construct (instantiates), :meth:`reset` (sets fixed parameters and start values,
    initializes at t = 0 s), then any sequence of :meth:`set`, :meth:`advance`,
    :meth:`poincare`, :meth:`lyapunov_marks`, :meth:`save_state`/:meth:`restore_state`; then
    :meth:`close` (or use it as a context manager). :meth:`reset` may be called any number of
    times, from any state (also after a failed step).
    """

    def __init__(
        self,
        path: str | os.PathLike,
        instance_name: str = "gear",
        lyapunov: int = 0,
        observe: str | None = "delta13",
        *,
        logging_on: bool = False,
        chunk: int = DEFAULT_CHUNK,
    ) -> None:
        self.path = resolve_fmu(path)
        self.instance_name = instance_name
        self.lyapunov = int(lyapunov)
        self.observe = observe
        self.chunk = max(1, int(chunk))
        self.logging_on = logging_on
        self.model_description = model_description(self.path)
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        # The Poincaré recorder: poincare_X[k] for X in recorded, k = 1..capacity.
        recorded: list[str] = []
        for v in self.model_description.modelVariables:
            if v.name.startswith("poincare_") and v.name.endswith("[1]"):
                recorded.append(v.name[len("poincare_"):-3])
        if observe is None or (observe == DEFAULT_OBSERVE and observe not in self.variables):
            # The default: delta13, or on an FMU without it its first recorded variable
            # (SpurGearPair: x).
            observe = next((c for c in recorded if not c.endswith("_rate")), None) \
                if DEFAULT_OBSERVE not in self.variables else DEFAULT_OBSERVE
            if observe is None:
                raise KeyError(f"{self.path.name} has no {DEFAULT_OBSERVE!r} and no Poincaré "
                               "recorder: say which variable to observe")
            self.observe = observe
        if observe not in self.variables:
            raise KeyError(f"{self.path.name} has no variable {observe!r} to observe")
        self.unzipdir = extracted(self.path)
        self._log = fmi_log()

        cap = 0
        if recorded:
            while f"poincare_{recorded[0]}[{cap + 1}]" in self.variables:
                cap += 1
        self.recorder_capacity = cap
        self.has_recorder = (
            bool(recorded)
            and "record_poincare" in self.variables
            and "poincare_count" in self.variables
            and observe in recorded
        )
        rate = f"{observe}_rate"
        if self.has_recorder:
            rate_name = rate if rate in recorded else None
            others = [c for c in recorded if c not in (observe, rate)]
        else:
            # One doStep and one getReal per period: the observed variable, its rate if any,
            # and the plain outputs of whatever the recorder would have recorded.
            rate_name = rate if rate in self.variables else None
            others = [c for c in recorded if c not in (observe, rate) and c in self.variables]
        #: Names of the columns :meth:`poincare` returns: the observed variable, its rate (None
        #: if the FMU has no ``VAR_rate``: that column is NaN), then the other recorded ones.
        self.columns: list[str | None] = [observe, rate_name] + others
        real = [c for c in self.columns if c is not None]
        self._real_idx = [i for i, c in enumerate(self.columns) if c is not None]
        if self.has_recorder:
            self._rec_vr = np.array(
                [[self.vr(f"poincare_{c}[{k}]") for k in range(1, cap + 1)] for c in real],
                dtype=np.int64,
            )
            self._rec_vrs_cache: dict[int, list[int]] = {}
        # Without the recorder (also when a reset sets record_poincare = false): plain outputs.
        self._col_idx = [i for i, c in enumerate(self.columns)
                         if c is not None and c in self.variables]
        self._col_vrs = [self.vr(self.columns[i]) for i in self._col_idx]
        self._has_lyap = "lyapunov_sum" in self.variables and "lyapunov_time" in self.variables
        self._lyap_vrs = (
            [self.vr("lyapunov_sum"), self.vr("lyapunov_time")] if self._has_lyap else []
        )
        self._mp_vr = self.vr("mesh_period") if "mesh_period" in self.variables else None

        self.slave: FMU2Slave | None = None
        self._recording = False
        self._state = "none"  # none | instantiated | running | error | closed
        self._t0, self._n, self._T = 0.0, 0, float("nan")
        self._instantiate()

    # -- variables ----------------------------------------------------------------------------

    def vr(self, name: str) -> int:
        """Value reference of ``name`` (KeyError naming the FMU if it has none)."""
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise KeyError(f"{self.path.name} has no variable {name!r}") from None

    def is_tunable(self, name: str) -> bool:
        """True if ``name`` may be set between doSteps (a tunable parameter or an input)."""
        v = self.variables[name]
        return v.causality == "input" or (v.causality == "parameter" and v.variability == "tunable")

    def is_settable(self, name: str) -> bool:
        """True if ``name`` may be set before initialization (parameter, input, or a start value)."""
        v = self.variables[name]
        if v.causality in ("parameter", "input"):
            return True
        return v.initial in ("exact", "approx") or v.start is not None

    def get(self, name: str) -> Any:
        """The current value of one variable."""
        v = self.variables[name]
        try:
            if v.type == "Real":
                return self.slave.getReal([v.valueReference])[0]
            if v.type in ("Integer", "Enumeration"):
                return self.slave.getInteger([v.valueReference])[0]
            if v.type == "Boolean":
                return bool(self.slave.getBoolean([v.valueReference])[0])
            if v.type == "String":
                return self.slave.getString([v.valueReference])[0]
        except FMICallException as e:
            raise self._error(e) from None
        raise TypeError(f"{name}: unsupported type {v.type}")

    def _set_raw(self, name: str, value: Any) -> None:
        if name not in self.variables:
            raise KeyError(f"{self.path.name} has no variable {name!r}")
        v = self.variables[name]
        x = parse_value(value, v.type)
        try:
            if v.type == "Real":
                self.slave.setReal([v.valueReference], [x])
            elif v.type in ("Integer", "Enumeration"):
                self.slave.setInteger([v.valueReference], [x])
            elif v.type == "Boolean":
                self.slave.setBoolean([v.valueReference], [x])
            else:
                self.slave.setString([v.valueReference], [x])
        except FMICallException as e:
            raise self._error(e) from None

    def set(self, name: str, value: Any) -> None:
        """Set one variable by its FMI name (value converted to its type).

        Between doSteps only tunable parameters and inputs are accepted (the FMU refuses the
        rest with an :class:`FMUError`). When the value changes ``mesh_period``, the period count
        restarts at the current time with the new period (module docstring)."""
        self._set_raw(name, value)
        if self._state == "running" and self._mp_vr is not None:
            T = self.slave.getReal([self._mp_vr])[0]
            if T != self._T:
                self._t0, self._n, self._T = self.time, 0, T

    # -- life cycle ---------------------------------------------------------------------------

    def _instantiate(self) -> None:
        md = self.model_description
        self.slave = FMU2Slave(
            guid=md.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=self.instance_name,
        )
        self._log.register()
        self.slave.instantiate(callbacks=self._log.callbacks, loggingOn=self.logging_on)
        self._state = "instantiated"

    def _error(self, e: FMICallException, time: float | None = None) -> FMUError:
        return FMUError(getattr(e, "function", "?"), getattr(e, "status", 3),
                        self._log.take(self.instance_name), time)

    def reset(self, settings: Mapping[str, Any] | None = None) -> None:
        """fmi2Reset (from any state), then initialize at t = 0 s with ``settings``.

        ``settings`` maps FMI names to values (numbers, bools or their text), applied before
        initialization: fixed and tunable parameters, inputs and start values. The constructor's
        ``lyapunov`` and ``record_poincare = true`` (when the recorder is used) are applied first,
        so ``settings`` can override them."""
        self._log.clear(self.instance_name)
        if self._state == "closed":
            raise RuntimeError("GearFMU is closed")
        if self._state != "instantiated":
            try:
                self.slave.reset()
            except FMICallException:
                # Should not happen (fmi2Reset is allowed in every state); start a new instance.
                try:
                    self.slave.freeInstance()
                except Exception:  # noqa: BLE001
                    pass
                self._instantiate()
        self._state = "instantiated"
        values: dict[str, Any] = {}
        if "lyapunov" in self.variables:
            values["lyapunov"] = self.lyapunov
        if self.has_recorder:
            values["record_poincare"] = True
        values.update(settings or {})
        try:
            self.slave.setupExperiment(startTime=0.0)
        except FMICallException as e:
            raise self._error(e) from None
        # The Reals in one fmi2SetReal (the FMU checks every set call on a copy of the
        # instance, so one call for a start vector of 22 states costs what one value does).
        real_vrs, real_values = [], []
        for name, value in values.items():
            var = self.variables.get(name)
            if var is not None and var.type == "Real":
                real_vrs.append(var.valueReference)
                real_values.append(parse_value(value, "Real"))
            else:
                self._set_raw(name, value)
        if real_vrs:
            try:
                self.slave.setReal(real_vrs, real_values)
            except FMICallException as e:
                raise self._error(e) from None
        self._recording = self.has_recorder and parse_value(
            values.get("record_poincare", False), "Boolean"
        )
        try:
            self.slave.enterInitializationMode()
            self.slave.exitInitializationMode()
        except FMICallException as e:
            self._state = "error"
            raise self._error(e) from None
        self._state = "running"
        self._t0, self._n = 0.0, 0
        self._T = self.slave.getReal([self._mp_vr])[0] if self._mp_vr is not None else 1.0

    @property
    def time(self) -> float:
        """The current communication point t₀ + n·T [s]."""
        return self._t0 + self._n * self._T

    def mesh_period(self) -> float:
        """One mesh period [s] at the current parameters (``mesh_period``)."""
        if self._mp_vr is None:
            raise KeyError(f"{self.path.name} has no calculated parameter mesh_period")
        return self.slave.getReal([self._mp_vr])[0]

    def _step(self, periods: int) -> None:
        """One doStep from t₀ + n·T to t₀ + (n + periods)·T."""
        if self._state != "running":
            raise RuntimeError(f"GearFMU: cannot step in state {self._state!r}; call reset()")
        t = self._t0 + self._n * self._T
        t1 = self._t0 + (self._n + periods) * self._T
        try:
            self.slave.doStep(t, t1 - t)
        except FMICallException as e:
            self._state = "error"
            raise self._error(e, t) from None
        self._n += periods

    def advance(self, periods: int) -> None:
        """Integrate ``periods`` whole mesh periods (a transient), in doSteps of at most the
        recorder's capacity (or ``chunk``) periods. Raises :class:`FMUError` if a step fails
        (the instance is then in the Error state: :meth:`reset` it)."""
        periods = int(periods)
        step = self.recorder_capacity if self._recording_on() else self.chunk
        while periods > 0:
            c = min(periods, step)
            self._step(c)
            periods -= c

    def reader(self, vrs: Sequence[int], kind: str = "Real") -> Callable[[], np.ndarray]:
        """A function that reads the variables ``vrs`` (of type ``kind``: ``"Real"`` or
        ``"Integer"``) with one fmi2GetReal / fmi2GetInteger into an array made once and
        returned by every call (copy what must outlive the next call). For the reads a run
        repeats thousands of times: fmpy's ``getReal`` builds the value references and a list
        of the values anew on every call, which on an ensemble's recorder (a thousand values
        per doStep) cost a twentieth of the run. Valid for the current instance (until
        :meth:`close` or a re-instantiation)."""
        import ctypes

        from fmpy.fmi2 import fmi2ValueReference

        slave = self.slave
        n = len(vrs)
        refs = (fmi2ValueReference * n)(*vrs)
        if kind == "Real":
            buf = np.empty(n, dtype=np.float64)
            ptr = buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
            get = slave.fmi2GetReal
        elif kind == "Integer":
            buf = np.empty(n, dtype=np.int32)
            ptr = buf.ctypes.data_as(ctypes.POINTER(ctypes.c_int))
            get = slave.fmi2GetInteger
        else:
            raise ValueError(f"reader: kind must be 'Real' or 'Integer', got {kind!r}")

        def read() -> np.ndarray:
            get(slave.component, refs, n, ptr)
            return buf

        read.slave = slave  # type: ignore[attr-defined]
        return read

    def _recording_on(self) -> bool:
        return self._recording

    def _rec_vrs(self, c: int) -> list[int]:
        vrs = self._rec_vrs_cache.get(c)
        if vrs is None:
            vrs = self._rec_vr[:, :c].ravel().tolist()
            self._rec_vrs_cache[c] = vrs
        return vrs

    def poincare(self, periods: int) -> np.ndarray:
        """Integrate ``periods`` mesh periods and return one Poincaré sample at the end of each,
        shape ``(periods, len(columns))`` (:attr:`columns`: observed variable, its rate, then
        the other recorded variables; for CombiningGear Δ13, Δ13′, Δ23, Δ23′). Uses the FMU's
        recorder (one doStep and one getReal per ≤ capacity periods) when it has one, else one
        doStep and one getReal per period."""
        periods = int(periods)
        ncol = len(self.columns)
        out = np.full((periods, ncol), np.nan)
        if self._recording_on():
            nreal, idx = len(self._real_idx), self._real_idx
            cap = self.recorder_capacity
            count_vr = [self.vr("poincare_count")]
            pos = 0
            while pos < periods:
                c = min(periods - pos, cap)
                self._step(c)
                got = self.slave.getInteger(count_vr)[0]
                if got != c:
                    raise RuntimeError(
                        f"GearFMU: the recorder took {got} samples in a doStep of {c} mesh "
                        f"periods at t = {self.time:.9g} s (expected {c})"
                    )
                vals = self.slave.getReal(self._rec_vrs(c))
                out[pos:pos + c, idx] = np.asarray(vals).reshape(nreal, c).T
                pos += c
        else:
            get_real, vrs, idx = self.slave.getReal, self._col_vrs, self._col_idx
            for i in range(periods):
                self._step(1)
                out[i, idx] = get_real(vrs)
        return out

    def lyapunov_marks(self) -> tuple[float, float]:
        """(``lyapunov_sum``, ``lyapunov_time``) now; λ₁ over a window is the ratio of their
        differences across it (per unit τ). (nan, nan) if the FMU computes no exponent."""
        if not self._has_lyap:
            return float("nan"), float("nan")
        s, t = self.slave.getReal(self._lyap_vrs)
        return s, t

    def save_state(self) -> bytes:
        """The complete FMU state, serialized (fmi2SerializeFMUstate): restorable into this or
        another instance of the same FMU, also in another process."""
        try:
            st = self.slave.getFMUstate()
            try:
                return bytes(self.slave.serializeFMUstate(st))
            finally:
                self.slave.freeFMUstate(st)
        except FMICallException as e:
            raise self._error(e) from None

    def restore_state(self, data: bytes) -> None:
        """Restore a state from :meth:`save_state` (any instance of the same FMU); the time
        and the mesh period are those of the saved state."""
        try:
            st = self.slave.deSerializeFMUstate(bytes(data))
            try:
                self.slave.setFMUstate(st)
            finally:
                self.slave.freeFMUstate(st)
        except FMICallException as e:
            raise self._error(e) from None
        self._state = "running"
        self._recording = self.has_recorder and bool(self.get("record_poincare"))
        self._t0 = self.slave.getRealStatus(fmi2LastSuccessfulTime)
        self._n = 0
        self._T = self.slave.getReal([self._mp_vr])[0] if self._mp_vr is not None else 1.0

    def close(self) -> None:
        """Terminate (errors ignored) and free the instance."""
        if self._state in ("closed", "none"):
            self._state = "closed"
            return
        try:
            if self._state == "running":
                self.slave.terminate()
        except Exception:  # noqa: BLE001
            pass
        try:
            self.slave.freeInstance()
        finally:
            self._state = "closed"

    def __enter__(self) -> "GearFMU":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"GearFMU({self.path.name!r}, instance_name={self.instance_name!r}, "
                f"lyapunov={self.lyapunov}, observe={self.observe!r}, state={self._state})")
