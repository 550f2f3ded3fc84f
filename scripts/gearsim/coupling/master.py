"""A fixed-step co-simulation master for FMI 2.0 co-simulation FMUs connected output → input.

:class:`Master` instantiates one ``fmpy.fmi2.FMU2Slave`` per component of a
:class:`gearsim.coupling.drivetrain.System` (an SSP read by
:func:`gearsim.coupling.drivetrain.read_ssp`),
applies the SSP's parameter set before initialization, and advances all of them by
communication steps:

- ``method="gauss-seidel"``: the components step one after the other in the SSD's order,
  each with inputs taken from the outputs its predecessors computed for the end of the
  step (and, for later components, from the values at the start of the step);
- ``method="jacobi"``: every component steps with the outputs at the start of the step;
  the connections are applied after all have stepped (fmpy.ssp's scheme).

Between two communication points the inputs are held (zero-order hold): the master records,
for each step, the input values each component was given (:meth:`Master.applied`), so that
the work done through a port over the step is exactly input × Δ(conjugate angle).

State save and restore (fmi2GetFMUstate / fmi2SetFMUstate on every component) serve two
purposes: a step that an FMU refuses or fails, or that ``accept`` rejects, is rewound and
repeated with half the step size; and :meth:`Master.step` with ``verify_repeat=True`` repeats
an accepted step from the saved states and requires bit-identical outputs (the FMUs'
determinism, which rewinding relies on).

With Jacobi, ``start_inputs="outputs"`` (default) gives every input of the first step the
value of the output connected to it after initialization; ``"zero"`` starts them at 0, as
``fmpy.ssp.simulate_ssp`` does (its connectors start at 0.0), for a like-for-like comparison
with it.
"""

from __future__ import annotations

import dataclasses
import pathlib
import shutil
import tempfile
import zipfile
from typing import Any, Callable, Mapping

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave

from .. import atomic
from ..fmilog import fmi_log
from ..settings import parse_value

__all__ = ["Master", "StepRejected", "CouplingError"]


class CouplingError(RuntimeError):
    """The co-simulation cannot go on (an FMU failed even at the smallest step, a repeated
    step was not bit-identical, a connection names an unknown variable, ...)."""


class StepRejected(Exception):
    """Raised by an ``accept`` callback to reject a step (the master rewinds and halves h)."""


@dataclasses.dataclass
class _Unit:
    """One component: its FMU instance and the value references of its connected ports."""

    name: str
    slave: FMU2Slave
    variables: dict[str, Any]
    unzipdir: str
    inputs: list[str]            # connected input names
    input_vrs: list[int]
    outputs: list[str]           # output names read after each step
    output_vrs: list[int]

    def vr(self, name: str) -> int:
        return self.variables[name].valueReference


class Master:
    """Co-simulation of the components of ``system`` (see the module docstring).

    ``Master(system, method="gauss-seidel", start_inputs="outputs", record=None)``:
    ``record`` maps component names to extra Real outputs to read after every step (besides
    those that feed a connection); :attr:`values` holds the latest value of every read output
    as ``values[(component, name)]``.
    """

    def __init__(self, system, method: str = "gauss-seidel", start_inputs: str = "outputs",
                 record: Mapping[str, list[str]] | None = None,
                 parameters: Mapping[str, Any] | None = None) -> None:
        if method not in ("gauss-seidel", "jacobi"):
            raise ValueError(f"method must be gauss-seidel or jacobi, not {method!r}")
        if start_inputs not in ("outputs", "zero"):
            raise ValueError(f"start_inputs must be outputs or zero, not {start_inputs!r}")
        if start_inputs == "zero" and method != "jacobi":
            raise ValueError("start_inputs='zero' is fmpy.ssp's Jacobi convention; Gauss-Seidel "
                             "always passes the latest outputs")
        self.system = system
        self.method = method
        self.start_inputs = start_inputs
        self._tmp = tempfile.mkdtemp(prefix="gearsim_ssp_")
        self._log = fmi_log()
        self.units: dict[str, _Unit] = {}
        self.time = 0.0
        self.steps = 0
        self.rejected = 0
        self.repeated = 0
        try:
            self._load(record or {}, dict(parameters or {}))
        except BaseException:
            self.close()
            raise

    # -- set-up ---------------------------------------------------------------------------------

    def _load(self, record: Mapping[str, list[str]], overrides: dict[str, Any]) -> None:
        sysm = self.system
        with zipfile.ZipFile(sysm.path) as z:
            for comp, source in sysm.components.items():
                dest = pathlib.Path(self._tmp) / f"{comp}.fmu"
                try:
                    atomic.write_bytes(dest, z.read(source))
                except KeyError:
                    raise CouplingError(f"{sysm.path}: component {comp}: {source} is not in "
                                        "the SSP") from None
        # Connections: end (component, input) -> start (component, output).
        self.sources: dict[tuple[str, str], tuple[str, str]] = {}
        for s, sc, e, ec in sysm.connections:
            for comp in (s, e):
                if comp not in sysm.components:
                    raise CouplingError(f"connection {s}.{sc} -> {e}.{ec}: no component {comp!r}")
            self.sources[(e, ec)] = (s, sc)
        params = {name: value for name, (_t, value) in sysm.parameters.items()}
        params.update(overrides)
        unknown = [n for n in params if n.partition(".")[0] not in sysm.components]
        if unknown:
            raise CouplingError(f"parameters for no component: {', '.join(sorted(unknown))}")
        for comp in sysm.components:
            path = pathlib.Path(self._tmp) / f"{comp}.fmu"
            md = read_model_description(str(path))
            variables = {v.name: v for v in md.modelVariables}
            unzipdir = extract(str(path))
            inputs = [ec for (e, ec) in self.sources if e == comp]
            outputs = sorted({sc for (s, sc) in self.sources.values() if s == comp}
                             | set(record.get(comp, ())))
            for n in inputs + outputs:
                if n not in variables:
                    raise CouplingError(f"{comp} ({md.modelName}) has no variable {n!r}")
                if variables[n].type != "Real":
                    raise CouplingError(f"{comp}.{n} is {variables[n].type}; only Real ports "
                                        "are supported")
            for n in outputs:
                if variables[n].causality != "output":
                    raise CouplingError(f"{comp}.{n} is not an output of {md.modelName} "
                                        f"(causality {variables[n].causality})")
            slave = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=comp)
            unit = _Unit(comp, slave, variables, unzipdir, inputs,
                         [variables[n].valueReference for n in inputs], outputs,
                         [variables[n].valueReference for n in outputs])
            self.units[comp] = unit
            self._log.register()
            slave.instantiate(callbacks=self._log.callbacks)
            self._error_logging(slave)
            slave.setupExperiment(startTime=0.0)
            prefix = comp + "."
            for pname, value in params.items():
                if pname.startswith(prefix):
                    self._set_parameter(unit, pname[len(prefix):], value)
            self._call(comp, "fmi2EnterInitializationMode", slave.enterInitializationMode)
            self._call(comp, "fmi2ExitInitializationMode", slave.exitInitializationMode)
            # An FMU may refuse its parameters by logging an error and failing later: what it
            # logged at initialization with status Error or above is a refusal.
            errors = self._log.take(comp, min_status=3)
            if errors:
                raise CouplingError(f"{comp}: initialization: {errors}")
        self.values: dict[tuple[str, str], float] = {}
        for unit in self.units.values():
            self._read(unit)
        #: Inputs applied over the last step: {(component, input): value}.
        self.last_applied: dict[tuple[str, str], float] = {}
        self.current_inputs = {
            key: (self.values[src] if self.start_inputs == "outputs" else 0.0)
            for key, src in self.sources.items()
        }
        self.last_applied = dict(self.current_inputs)

    def _set_parameter(self, unit: _Unit, name: str, value: Any) -> None:
        v = unit.variables.get(name)
        if v is None:
            raise CouplingError(f"parameter {unit.name}.{name}: {unit.name} has no variable "
                                f"{name!r}")
        x = parse_value(value, v.type)
        setter = {"Real": unit.slave.setReal, "Integer": unit.slave.setInteger,
                  "Enumeration": unit.slave.setInteger, "Boolean": unit.slave.setBoolean}.get(v.type)
        if setter is None:
            raise CouplingError(f"parameter {unit.name}.{name}: type {v.type} not supported")
        self._call(unit.name, f"set {name} = {value!r}", lambda: setter([v.valueReference], [x]))

    @staticmethod
    def _error_logging(slave: FMU2Slave) -> None:
        """Ask the FMU to log its errors: the error categories where the FMU accepts a
        category list (CombiningGear logs errors anyway, and logging every call would cost);
        all categories where it refuses one (some FMUs refuse, and log nothing unless asked;
        ours log only errors)."""
        try:
            slave.setDebugLogging(True, ["logStatusError", "logStatusFatal"])
        except FMICallException:
            try:
                slave.setDebugLogging(True, [])
            except FMICallException:
                pass

    def _call(self, comp: str, what: str, fn: Callable[[], Any]) -> Any:
        try:
            return fn()
        except FMICallException as e:
            raise CouplingError(f"{comp}: {what} failed: {e}{self._messages(comp)}") from None

    def _messages(self, comp: str | None = None) -> str:
        """': ' and what the FMU(s) logged since the last call, or ''."""
        names = [comp] if comp is not None else list(self.units)
        text = " | ".join(f"{n}: {m}" for n in names if (m := self._log.take(n)))
        return f": {text}" if text else ""

    # -- stepping -------------------------------------------------------------------------------

    def _read(self, unit: _Unit) -> None:
        for name, x in zip(unit.outputs, unit.slave.getReal(unit.output_vrs)):
            self.values[(unit.name, name)] = x

    def _advance(self, h: float) -> dict[tuple[str, str], float]:
        """One step of all components from self.time; returns the inputs applied."""
        applied: dict[tuple[str, str], float] = {}
        t = self.time
        if self.method == "jacobi":
            inputs = self.current_inputs
            for unit in self.units.values():
                vals = [inputs[(unit.name, n)] for n in unit.inputs]
                if vals:
                    unit.slave.setReal(unit.input_vrs, vals)
                applied.update(zip(((unit.name, n) for n in unit.inputs), vals))
                unit.slave.doStep(t, h)
            for unit in self.units.values():
                self._read(unit)
        else:
            for unit in self.units.values():
                vals = [self.values[self.sources[(unit.name, n)]] for n in unit.inputs]
                if vals:
                    unit.slave.setReal(unit.input_vrs, vals)
                applied.update(zip(((unit.name, n) for n in unit.inputs), vals))
                unit.slave.doStep(t, h)
                self._read(unit)
        return applied

    def save(self) -> dict[str, Any]:
        """The FMU state of every component (fmi2GetFMUstate), with the master's own."""
        states = {name: self._call(name, "fmi2GetFMUstate", u.slave.getFMUstate)
                  for name, u in self.units.items()}
        return {"fmus": states, "values": dict(self.values), "time": self.time,
                "inputs": dict(self.current_inputs), "applied": dict(self.last_applied)}

    def restore(self, saved: Mapping[str, Any]) -> None:
        """Restore what :meth:`save` returned (the states stay valid for another restore)."""
        for name, u in self.units.items():
            self._call(name, "fmi2SetFMUstate", lambda: u.slave.setFMUstate(saved["fmus"][name]))
        self.values = dict(saved["values"])
        self.time = saved["time"]
        self.current_inputs = dict(saved["inputs"])
        self.last_applied = dict(saved["applied"])

    def free(self, saved: Mapping[str, Any] | None) -> None:
        if saved is None:
            return
        for name, u in self.units.items():
            try:
                u.slave.freeFMUstate(saved["fmus"][name])
            except Exception:  # noqa: BLE001
                pass

    def step(self, h: float, *, accept: Callable[["Master", float], None] | None = None,
             rewind: bool = True, verify_repeat: bool = False, min_step: float = 0.0) -> float:
        """Advance all components by one communication step of ``h`` seconds and return the
        step taken (h, or h/2ᵏ after rejections).

        With ``rewind`` the states are saved first; a step that fails in an FMU, or that
        ``accept(master, h)`` rejects by raising :class:`StepRejected`, is rewound and tried
        again with half the step, down to ``min_step``. ``verify_repeat`` repeats the accepted
        step from the saved states and raises :class:`CouplingError` unless every output read
        is bit-identical. The new communication point is ``time + h`` (accumulated, as
        fmpy.ssp does)."""
        saved = self.save() if (rewind or verify_repeat) else None
        try:
            while True:
                try:
                    applied = self._advance(h)
                    if accept is not None:
                        accept(self, h)
                    break
                except (FMICallException, StepRejected) as e:
                    if saved is None or h / 2 < min_step or h / 2 <= 0.0:
                        raise CouplingError(f"step of {h:.6g} s at t = {self.time:.9g} s "
                                            f"failed: {e}{self._messages()}") from None
                    self._messages()  # a rewound failure's messages are not news
                    self.restore(saved)
                    self.rejected += 1
                    h /= 2
            if verify_repeat:
                first = dict(self.values)
                self.restore(saved)
                again = self._advance(h)
                self.repeated += 1
                diff = [k for k in first if first[k] != self.values[k]
                        and not (first[k] != first[k] and self.values[k] != self.values[k])]
                if diff or again != applied:
                    raise CouplingError(
                        f"the repeated step at t = {self.time:.9g} s differs: "
                        + ", ".join(f"{c}.{n}: {first[(c, n)]!r} vs {self.values[(c, n)]!r}"
                                    for c, n in diff[:4]))
        finally:
            self.free(saved)
        self.last_applied = applied
        self.current_inputs = {key: self.values[src] for key, src in self.sources.items()}
        self.time = self.time + h
        self.steps += 1
        return h

    def applied(self, component: str, name: str) -> float:
        """The value input ``name`` of ``component`` was held at over the last step (before
        any step: the value it will start with)."""
        return self.last_applied[(component, name)]

    def get(self, component: str, name: str) -> float:
        """The current value of a Real variable of ``component`` (any causality)."""
        u = self.units[component]
        return self._call(component, f"get {name}", lambda: u.slave.getReal([u.vr(name)])[0])

    # -- end ------------------------------------------------------------------------------------

    def close(self) -> None:
        """Terminate and free every instance; remove the extracted files."""
        for u in getattr(self, "units", {}).values():
            for fn in (u.slave.terminate, u.slave.freeInstance):
                try:
                    fn()
                except Exception:  # noqa: BLE001
                    pass
            shutil.rmtree(u.unzipdir, ignore_errors=True)
        self.units = {}
        shutil.rmtree(self._tmp, ignore_errors=True)

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
